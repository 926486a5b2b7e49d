"""RosOP3: the real ROBOTIS OP3 (or ``wildwalk emulate-op3``) behind the :class:`~wildwalk.robot.base.Robot`
interface, over ROS 1 and the ROBOTIS-OP3 software's own topics, services and modules.

What goes where (names in :mod:`wildwalk.robot.op3_ros_api`):

- in: ``/robotis/present_joint_states`` (measured joints), ``/robotis/open_cr/imu`` (gyro, accelerometer), and
  ``/usb_cam_node/image_raw`` (centre-cropped and averaged down to 64×64 RGB, :mod:`camera_image`). The
  orientation is the shared :class:`~wildwalk.robot.imu_filter.MahonyFilter` run on every IMU message — the same
  code that the simulator runs — because the OpenCR reports no yaw and the task's heading needs the gyro;
- out: joint goals on ``/robotis/set_joint_states`` with every joint in the ``none`` module (the low-latency
  path, written straight to the servos), sent as soon as the policy answers and again at a tick of the 20 Hz
  :class:`~wildwalk.realtime.loop.ControlLoop` that got none (a hold), always through the
  :class:`~wildwalk.robot.safety.SafetyLayer`;
- get-ups and walk-ready: :meth:`RosOP3.stand_up` switches the joints to ``action_module``, plays the page on
  ``/robotis/action/page_num``, waits on ``/robotis/action/is_running`` and switches back to ``none``.

``act`` is synchronous like the simulator's and keeps its timing: it sends the targets at once and returns the frame
of the next tick, the first sensor read after they went out — as :meth:`SimOP3.act
<wildwalk.robot.sim_op3.SimOP3.act>` applies its targets (after the modelled latency) and returns the frame at the
end of the period. So an (observation, action) pair logged on hardware means what it means in the simulator the
policy trained in: the frame after an action shows that action. (Queuing the targets for the next tick instead, as
this driver once did, sends them just after that tick's read: every frame then answers the command before, one
control period more delay than in simulation.) :class:`~wildwalk.task.env.OP3CourtEnv` runs on it unchanged. What
the real-time loop adds — a late policy holds, stale sensors hold and freeze the frame's clock (the task then stops
the episode), an e-stop holds — happens underneath, whether or not the caller keeps up.
"""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np

from wildwalk.errors import ConfigError
from wildwalk.realtime.estop import DEFAULT_TOPIC as ESTOP_TOPIC
from wildwalk.realtime.estop import EStop
from wildwalk.realtime.loop import ControlLoop, SensorReading
from wildwalk.realtime.stats import LoopStats
from wildwalk.robot import camera_image
from wildwalk.robot import op3_ros_api as api
from wildwalk.robot.base import CONTROL_DT, IMAGE_SIZE, IMAGE_SIZES, NUM_JOINTS, SensorFrame
from wildwalk.robot.imu_filter import ImuFilterConfig, MahonyFilter
from wildwalk.robot.motions import PAGES, KeyframePlayer
from wildwalk.robot.safety import SafetyConfig, SafetyLayer
from wildwalk.robot.transport import RosTransport, Transport, TransportError, message_class

@dataclasses.dataclass(frozen=True)
class RosOP3Config:
    """How to reach one OP3 and how patient to be with it. Times in seconds."""

    robot_id: str = "op3"
    node_name: str = "wildwalk_op3"
    camera: bool = True
    image_size: int = IMAGE_SIZE  # frames are centre-cropped and averaged down to this square size
    control_dt: float = CONTROL_DT
    stale_after_s: float = 0.2  # joint or IMU message older than this: the link or op3_manager stalled
    connect_timeout_s: float = 15.0  # first sensor messages must arrive within this
    tick_timeout_s: float = 1.0  # act()/observe() give up when the control loop produced no tick for this long
    module_switch_s: float = 0.1  # after enable_ctrl_module, before the page: op3_manager applies it next cycle
    page_start_timeout_s: float = 1.0  # is_running must turn true within this after the page was sent
    page_margin_s: float = 5.0  # beyond the page's own duration before the wait gives up
    estop_topic: str = ESTOP_TOPIC
    imu_filter: ImuFilterConfig = ImuFilterConfig()

    def __post_init__(self) -> None:
        if not self.robot_id or not isinstance(self.robot_id, str):
            raise ConfigError("robot_id", self.robot_id, "a non-empty string")
        if self.image_size not in IMAGE_SIZES:
            raise ConfigError("image_size", self.image_size, " | ".join(map(str, IMAGE_SIZES)))
        if not 0.005 <= self.control_dt <= 0.2:
            raise ConfigError("control_dt", self.control_dt, "seconds in [0.005, 0.2]")
        if not self.stale_after_s > self.control_dt:
            raise ConfigError("stale_after_s", self.stale_after_s, f"seconds > control_dt ({self.control_dt})")
        for name in ("connect_timeout_s", "tick_timeout_s", "page_start_timeout_s", "page_margin_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, getattr(self, name), "seconds > 0")
        if not self.module_switch_s >= 0:
            raise ConfigError("module_switch_s", self.module_switch_s, "seconds >= 0")


@dataclasses.dataclass(frozen=True)
class PageReport:
    """What the last stand_up saw of the action module (for logs and tests)."""

    page: int
    started: bool  # is_running was seen true
    finished: bool  # ... and then false again before the timeout
    braked: bool  # an e-stop cut it short
    duration_s: float


class _SensorCache:
    """Newest joint and IMU values with their arrival times; runs the orientation filter on each IMU message.
    Callbacks run on the middleware's threads, the control loop reads from its own: one lock."""

    def __init__(self, filter_config: ImuFilterConfig, image_size: int):
        self._lock = threading.Lock()
        self._joint = np.full(NUM_JOINTS, np.nan)
        self._joint_seen = np.zeros(NUM_JOINTS, dtype=bool)
        self._joint_time: float | None = None
        self._gyro = np.zeros(3)
        self._accel = np.zeros(3)
        self._imu_time: float | None = None
        self._filter = MahonyFilter(filter_config)
        self._image_size = image_size
        self._image_msg = None
        self._image: np.ndarray | None = None
        self.counts = {"joint_msgs": 0, "imu_msgs": 0, "image_msgs": 0, "image_errors": 0}

    def on_joints(self, msg) -> None:
        t = time.monotonic()
        with self._lock:
            self._joint_seen[api.joint_positions(msg, self._joint)] = True
            self.counts["joint_msgs"] += 1
            if self._joint_seen.all():
                self._joint_time = t

    def on_imu(self, msg) -> None:
        t = time.monotonic()
        gyro, accel = api.vector3(msg.angular_velocity), api.vector3(msg.linear_acceleration)
        with self._lock:
            if self._imu_time is None:
                self._filter.reset(accel)  # start at the roll/pitch gravity implies
            else:
                self._filter.update(gyro, accel, min(max(t - self._imu_time, 0.0), 0.1))
            self._gyro, self._accel, self._imu_time = gyro, accel, t
            self.counts["imu_msgs"] += 1

    def on_image(self, msg) -> None:
        with self._lock:
            self._image_msg = msg  # converted at the next tick: only the newest of 30 fps is worth the work
            self.counts["image_msgs"] += 1

    def read(self) -> SensorReading | None:
        with self._lock:
            if self._joint_time is None or self._imu_time is None:
                return None
            msg, self._image_msg = self._image_msg, None
            reading = dict(joint_pos=self._joint.copy(), joint_time=self._joint_time, accel=self._accel.copy(),
                           gyro=self._gyro.copy(), orientation=self._filter.q.copy(), imu_time=self._imu_time)
        if msg is not None:
            try:
                self._image = camera_image.to_agent_image(bytes(msg.data), msg.width, msg.height, msg.encoding,
                                                          msg.step, self._image_size)
            except ValueError:
                self.counts["image_errors"] += 1
        return SensorReading(image=self._image, **reading)


class RosOP3:
    """A real OP3 through ROS 1 (see module docstring). ``transport`` defaults to a :class:`RosTransport`; the
    robot owns and closes it then. ``estop`` defaults to a fresh latch listening on ``config.estop_topic``."""

    def __init__(self, config: RosOP3Config = RosOP3Config(), safety: SafetyConfig = SafetyConfig(),
                 transport: Transport | None = None, estop: EStop | None = None):
        self.config = config
        self.control_dt = config.control_dt
        self.image_size = config.image_size
        self._owns_transport = transport is None
        self.transport = RosTransport(config.node_name) if transport is None else transport
        self.estop = EStop() if estop is None else estop
        self._closed = False
        self.last_page: PageReport | None = None
        self._cache = _SensorCache(config.imu_filter, config.image_size)
        t = self.transport
        self._subs = [
            t.subscribe(api.PRESENT_JOINT_STATES, message_class("sensor_msgs/JointState"), self._cache.on_joints),
            t.subscribe(api.IMU, message_class("sensor_msgs/Imu"), self._cache.on_imu),
        ]
        if config.camera:
            self._subs.append(t.subscribe(api.CAMERA, message_class("sensor_msgs/Image"), self._cache.on_image))
        self.estop.listen_topic(t, config.estop_topic)
        self._string, self._int32 = message_class("std_msgs/String"), message_class("std_msgs/Int32")
        self._is_running_type = api.is_running_service_type()
        for topic, kind in ((api.SET_JOINT_STATES, "sensor_msgs/JointState"),
                            (api.ENABLE_CTRL_MODULE, "std_msgs/String"), (api.ACTION_PAGE_NUM, "std_msgs/Int32")):
            if hasattr(t, "advertise"):
                t.advertise(topic, message_class(kind))
        try:
            first = self._wait_for_sensors(config.connect_timeout_s)
            self._wait_for_listeners(min(config.connect_timeout_s, 5.0))
        except BaseException:
            self._release()
            raise
        self.safety = SafetyLayer(safety, initial_pose=first.joint_pos)  # first holds keep the joints where they are
        self._set_module(api.MODULE_NONE)
        self.loop = ControlLoop(config.control_dt, self._cache.read, self._send, self.safety, self.estop,
                                config.stale_after_s, LoopStats(config.control_dt))

    # ----- the Robot interface ----------------------------------------------------------------------------------
    def observe(self) -> SensorFrame:
        return self.loop.latest(self.config.tick_timeout_s)

    def act(self, joint_targets: np.ndarray) -> SensorFrame:
        """Send (20,) targets now (through the safety layer); return the next tick's frame, the first read after
        they went out (the simulator's contract: the frame after a command shows it acting)."""
        q = np.asarray(joint_targets, dtype=np.float64)
        if q.shape != (NUM_JOINTS,):
            raise ValueError(f"joint targets must have shape ({NUM_JOINTS},), got {q.shape}")
        after = self.loop.submit(q)
        return self.loop.next_frame(after, self.config.tick_timeout_s)

    def stand_up(self, page: int) -> SensorFrame:
        """Play action page ``page`` (122, 123, 9) with the robot's own action module, to its end; return the next
        frame. Refuses (holds, returns the current frame) while the e-stop is set."""
        if page not in PAGES:
            raise ConfigError("page", page, " | ".join(str(p) for p in PAGES))
        if self.estop.is_set():
            return self.observe()
        cfg = self.config
        frame = self.observe()
        expected = KeyframePlayer(PAGES[page], frame.joint_pos).duration
        self.loop.set_scripted(True)
        start = time.monotonic()
        started = finished = braked = False
        try:
            self._set_module(api.MODULE_ACTION)
            time.sleep(cfg.module_switch_s)
            self.transport.publish(api.ACTION_PAGE_NUM, self._int32(data=int(page)))
            deadline_start = start + cfg.module_switch_s + cfg.page_start_timeout_s
            deadline_end = start + cfg.module_switch_s + expected + cfg.page_margin_s
            while time.monotonic() < deadline_end:
                if self.estop.is_set():
                    self.transport.publish(api.ACTION_PAGE_NUM, self._int32(data=api.PAGE_BRAKE))
                    braked = True
                    break
                running = self._action_running()
                if running:
                    started = True
                elif running is False and (started or time.monotonic() > deadline_start):
                    finished = started
                    break
                time.sleep(cfg.control_dt)
        finally:
            self._set_module(api.MODULE_NONE)
            time.sleep(cfg.module_switch_s)
            hold = None
            try:
                frame = self.loop.next_frame(self.loop.tick_index, cfg.tick_timeout_s)
                hold = frame.joint_pos  # hold where the page left the joints, not where they were before it
            finally:
                self.loop.set_scripted(False, hold_pose=hold)
                self.last_page = PageReport(page, started, finished, braked, time.monotonic() - start)
        return frame

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.loop.stop()
        self._release()

    # ----- real-robot extras ------------------------------------------------------------------------------------
    @property
    def stats(self) -> LoopStats:
        return self.loop.stats

    @property
    def stale_reason(self) -> str | None:
        """Why the sensors are stale right now (None when fresh): the real-time actor waits on this."""
        return self.loop.stale_reason

    def health(self) -> dict[str, object]:
        return {
            "robot_id": self.config.robot_id,
            "stale": self.stale_reason,
            "estop": self.estop.reason if self.estop.is_set() else None,
            "messages": dict(self._cache.counts),
            "safety": dict(self.safety.counts),
            "loop": self.stats.summary(),
        }

    # ----- internals ---------------------------------------------------------------------------------------------
    def _send(self, targets: np.ndarray) -> None:
        self.transport.publish(api.SET_JOINT_STATES, api.joint_state_msg(targets))

    def _set_module(self, module: str) -> None:
        self.transport.publish(api.ENABLE_CTRL_MODULE, self._string(data=module))

    def _action_running(self) -> bool | None:
        """is_running from the action module; None when the service did not answer (try again)."""
        try:
            return api.response_is_running(self.transport.call(api.ACTION_IS_RUNNING, self._is_running_type,
                                                               timeout_s=self.config.control_dt * 4))
        except TransportError:
            return None

    def _wait_for_sensors(self, timeout_s: float) -> SensorReading:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            reading = self._cache.read()
            if reading is not None and (not self.config.camera or reading.image is not None):
                return reading
            time.sleep(0.02)
        counts = self._cache.counts
        raise TransportError(
            f"no complete sensor stream within {timeout_s:.0f} s (messages so far: {counts}); is op3_manager "
            f"(or `wildwalk emulate-op3`) running at ROS_MASTER_URI, publishing {api.PRESENT_JOINT_STATES}, "
            f"{api.IMU}" + (f" and {api.CAMERA}" if self.config.camera else "") + "?"
        )

    def _wait_for_listeners(self, timeout_s: float) -> None:
        """rospy drops messages published before a subscriber has connected: wait for op3_manager's."""
        if not hasattr(self.transport, "subscriber_count"):
            return
        deadline = time.monotonic() + timeout_s
        topics = (api.SET_JOINT_STATES, api.ENABLE_CTRL_MODULE, api.ACTION_PAGE_NUM)
        while time.monotonic() < deadline:
            if all(self.transport.subscriber_count(topic) > 0 for topic in topics):
                return
            time.sleep(0.02)
        raise TransportError(f"op3_manager did not subscribe to {', '.join(topics)} within {timeout_s:.0f} s")

    def _release(self) -> None:
        for sub in self._subs:
            sub.close()
        self._subs = []
        self.estop.close()
        if self._owns_transport:
            self.transport.close()
