"""The ROBOTIS-OP3 ROS interface as wildwalk uses it: topic and service names, modules, message conversions.

One module for both sides of the wire — the driver (:mod:`wildwalk.robot.ros_op3`) and the emulator
(:mod:`wildwalk.emulator`) — so that they cannot disagree about a name or a field. Names follow ROBOTIS-OP3's
``op3_manager`` (ROS 1; the ROS 2 branch keeps them) and ``usb_cam_node``, as ROBOTIS's OP3 packages define them.

What differs from the real robot, and why:

- ``/robotis/action/is_running``: the real service type is ``op3_action_module_msgs/IsRunning`` (response field
  ``is_running``), which Debian does not package. :func:`is_running_service_type` uses it when it is importable
  (on the robot's own computer, with the ROBOTIS workspace sourced) and otherwise ``std_srvs/Trigger``, whose
  ``success`` field carries the same bit; :func:`response_is_running` reads either.
- Modules are chosen with the ``/robotis/enable_ctrl_module`` topic (``std_msgs/String``), not the
  ``/robotis/set_present_ctrl_modules`` service (``robotis_controller_msgs``, also not packaged); the real
  manager offers both.
- The IMU is read as ``sensor_msgs/Imu`` from ``/robotis/open_cr/imu``; its orientation (roll and pitch from the
  accelerometer, yaw 0) is ignored by the driver, which runs the shared :mod:`wildwalk.robot.imu_filter` on the
  gyro and accelerometer exactly as the simulator does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wildwalk.robot.base import JOINT_NAMES, NUM_JOINTS
from wildwalk.robot.transport import TransportError, message_class

PRESENT_JOINT_STATES = "/robotis/present_joint_states"
SET_JOINT_STATES = "/robotis/set_joint_states"  # goals for joints in the `none` module: straight to the servos
ENABLE_CTRL_MODULE = "/robotis/enable_ctrl_module"
ACTION_PAGE_NUM = "/robotis/action/page_num"
ACTION_IS_RUNNING = "/robotis/action/is_running"
IMU = "/robotis/open_cr/imu"
CAMERA = "/usb_cam_node/image_raw"

MODULE_NONE = "none"
MODULE_ACTION = "action_module"
MODULE_DIRECT = "direct_control_module"
PAGE_STOP, PAGE_BRAKE = -1, -2  # action module: finish the current step and stop / stop at once

# Emulator-only topics (no real robot has them): fault injection for tests, and the simulator's true pose.
EMULATOR_RESET = "/wildwalk/emulator/reset"  # std_msgs/String: stand | front | back
EMULATOR_PAUSE_SENSORS = "/wildwalk/emulator/pause_sensors"  # std_msgs/Float64: seconds without joint/IMU messages
EMULATOR_TRUE_POSE = "/wildwalk/emulator/true_pose"  # geometry_msgs/Pose, PRIVILEGED, for tests and evaluation


def is_running_service_type() -> type:
    try:
        return message_class("op3_action_module_msgs/IsRunning")
    except TransportError:
        return message_class("std_srvs/Trigger")


def response_is_running(response: Any) -> bool:
    return bool(response.is_running if hasattr(response, "is_running") else response.success)


def joint_state_msg(positions: np.ndarray, velocities: np.ndarray | None = None) -> Any:
    msg = message_class("sensor_msgs/JointState")()
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in positions]
    if velocities is not None:
        msg.velocity = [float(v) for v in velocities]
    return msg


_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


def joint_positions(msg: Any, into: np.ndarray) -> list[int]:
    """Write the message's positions, by joint name, into ``into`` (JOINT_NAMES order); returns the indices it
    carried. Unknown names are ignored (the real manager may also list other joints, e.g. a gripper)."""
    written = []
    for name, pos in zip(msg.name, msg.position):
        i = _INDEX.get(name)
        if i is not None:
            into[i] = pos
            written.append(i)
    return written


def vector3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


assert len(_INDEX) == NUM_JOINTS


def is_running_response(srv_type: type, running: bool) -> Any:
    """The service response saying ``running``, for whichever of the two service types is in use."""
    response = srv_type._response_class()
    if hasattr(response, "is_running"):
        response.is_running = bool(running)
    else:
        response.success = bool(running)
        response.message = "running" if running else "idle"
    return response


def imu_msg(gyro: np.ndarray, accel: np.ndarray, orientation_wxyz: np.ndarray) -> Any:
    msg = message_class("sensor_msgs/Imu")()
    msg.header.frame_id = "body_link"
    w, x, y, z = (float(v) for v in orientation_wxyz)
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = w, x, y, z
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in gyro)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (float(v) for v in accel)
    return msg


def image_msg(rgb: np.ndarray) -> Any:
    msg = message_class("sensor_msgs/Image")()
    h, w = rgb.shape[:2]
    msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step = h, w, "rgb8", 0, w * 3
    msg.header.frame_id = "camera"
    msg.data = np.ascontiguousarray(rgb, dtype=np.uint8).tobytes()
    return msg
