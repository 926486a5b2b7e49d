"""``OP3Emulator``: SimOP3 in real time behind the ROS topics, services and modules of ROBOTIS's ``op3_manager``
and ``usb_cam_node``, so the driver, the real-time actor and a whole training run can be exercised end to end
against a real ROS master without a robot.

What it serves (names in :mod:`wildwalk.robot.op3_ros_api`), every 50 ms (each step started by a goal, see "Rates"):

- publishes ``/robotis/present_joint_states`` (the simulated encoders), ``/robotis/open_cr/imu`` (gyro and
  accelerometer; orientation = roll and pitch from the accelerometer with yaw 0, as the OpenCR reports it) and
  ``/usb_cam_node/image_raw`` (the egocentric camera, rgb8);
- subscribes ``/robotis/enable_ctrl_module`` (``none`` | ``action_module``; others are reported and hold the
  joints), ``/robotis/set_joint_states`` (goals, honoured only for the ``none`` module, like the real manager) and
  ``/robotis/action/page_num`` (honoured only for ``action_module``; −1/−2 stop);
- serves ``/robotis/action/is_running``.

Where it differs from the real op3_manager (besides the service types, see :mod:`op3_ros_api`):

- **Rates**: sensors at 20 Hz (the simulator's control period), not 125 Hz. The real manager picks up a goal
  within its 8 ms cycle; the emulator's physics moves in whole 50 ms steps, so instead each step *starts when a goal
  arrives* (phase-locked to the driver's commands: a goal within half a period of when the next step is due starts
  it, and while goals flow a late one is waited for up to half a period) and the goal takes effect SimOP3's
  modelled latency later. The published state is the step's end state, so the driver's next read shows the goal
  acting exactly as :meth:`SimOP3.act` would — one ``act`` per command, the simulator's timing through ROS.
  Without goals (no driver, a page, a stalled client) steps run on the plain 50 ms clock. A free-running 50 ms
  clock would instead apply a goal anywhere from 0 to 50 ms after it arrived, depending on the two loops' phase.
  Camera frames are square (``camera_size``, default 128×128) rather than the C920's 1280×720; the driver's centre
  crop makes both the same view.
- **Goals are clipped to the policy's safe ranges** (SimOP3.act does), where the real ``none`` module writes any
  goal within the servos' own limits; the driver's safety layer clips to the same ranges first, so this only
  matters for a client that bypasses it.
- **Action pages run ahead**: SimOP3 plays a page in one call, so the physics of the whole get-up is computed at
  once and the published state jumps to its end; ``is_running`` stays true for the page's real duration and the
  sensor messages keep flowing (repeating the end state) so timing and staleness look as on the robot, but the
  intermediate motion is not published.
- **No torque on/off, no walking or head modules, no /robotis/status messages**.
- Emulator-only topics for tests: ``/wildwalk/emulator/reset`` (stand | front | back),
  ``/wildwalk/emulator/pause_sensors`` (seconds without joint/IMU messages: a stalled link) and the PRIVILEGED
  ``/wildwalk/emulator/true_pose``.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time

import numpy as np

from wildwalk.errors import ConfigError
from wildwalk.realtime.stats import LoopStats
from wildwalk.robot import op3_ros_api as api
from wildwalk.robot.base import IMAGE_SIZES, JOINT_NAMES, NUM_JOINTS, SensorFrame
from wildwalk.robot.imu_filter import quat_from_accel
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.motions import PAGES, KeyframePlayer
from wildwalk.robot.transport import RosTransport, Transport, message_class
from wildwalk.sim.locations import DEFAULT_LOCATION

STARTS = ("stand", "front", "back")
KNOWN_MODULES = (api.MODULE_NONE, api.MODULE_ACTION)


@dataclasses.dataclass(frozen=True)
class EmulatorConfig:
    location: str = DEFAULT_LOCATION
    context: str = "nominal"  # the simulated robot's context (wildwalk.sim.locations), e.g. the worn robot3
    seed: int = 0
    camera: bool = True
    camera_size: int = 128  # square rgb8 frames; the driver reduces them to the agent's image size
    camera_every: int = 1  # publish a camera frame every N ticks (20 Hz / N)
    sensor_noise: bool = True
    start: str = "stand"
    node_name: str = "op3_manager"

    def __post_init__(self) -> None:
        from wildwalk.sim.locations import LOCATIONS

        if self.location not in LOCATIONS:
            raise ConfigError("location", self.location, " | ".join(LOCATIONS))
        if self.camera_size not in IMAGE_SIZES:
            raise ConfigError("camera_size", self.camera_size, " | ".join(map(str, IMAGE_SIZES)))
        if not (isinstance(self.camera_every, int) and self.camera_every >= 1):
            raise ConfigError("camera_every", self.camera_every, "an integer >= 1")
        if self.start not in STARTS:
            raise ConfigError("start", self.start, " | ".join(STARTS))


class OP3Emulator:
    """Build with a config, then :meth:`run` until ``stop`` is set. ROS callbacks only record requests; the
    emulator's own loop applies them at the start of its next cycle, as op3_manager does in its 8 ms cycle."""

    def __init__(self, config: EmulatorConfig = EmulatorConfig(), transport: Transport | None = None):
        from wildwalk.robot.sim_op3 import SimConfig, SimOP3

        self.config = config
        self._owns_transport = transport is None
        self.transport = RosTransport(config.node_name) if transport is None else transport  # fails fast: no master
        self.sim = SimOP3(SimConfig(location=config.location, context=config.context, camera=config.camera,
                                    sensor_noise=config.sensor_noise, image_size=config.camera_size),
                          seed=config.seed)
        self.control_dt = self.sim.control_dt
        self.stats = LoopStats(self.control_dt)
        self._lock = threading.Lock()
        self._goal_arrived = threading.Condition(self._lock)  # a goal came since the last step (run() waits on it)
        self._fresh_goal = False
        self._module = api.MODULE_NONE
        self._goal = np.array(WALK_READY)
        # Module switches, pages and resets, in the order they arrived (a brake sent just before the switch back
        # to `none` must reach the action module while it is still enabled).
        self._requests: collections.deque[tuple[str, object]] = collections.deque()
        if config.start != "stand":
            self._requests.append(("reset", config.start))
        self._pause_until = 0.0
        self._running_until = 0.0
        self._frame: SensorFrame = self.sim.observe()
        self._prev_q = self._frame.joint_pos.copy()
        self.events: list[str] = []  # what happened, for the log at exit
        t = self.transport
        self._is_running_type = api.is_running_service_type()
        for topic, kind in ((api.PRESENT_JOINT_STATES, "sensor_msgs/JointState"), (api.IMU, "sensor_msgs/Imu"),
                            (api.CAMERA, "sensor_msgs/Image"), (api.EMULATOR_TRUE_POSE, "geometry_msgs/Pose")):
            if hasattr(t, "advertise"):
                t.advertise(topic, message_class(kind))
        self._handles = [
            t.subscribe(api.SET_JOINT_STATES, message_class("sensor_msgs/JointState"), self._on_goal),
            t.subscribe(api.ENABLE_CTRL_MODULE, message_class("std_msgs/String"), self._on_module),
            t.subscribe(api.ACTION_PAGE_NUM, message_class("std_msgs/Int32"), self._on_page),
            t.subscribe(api.EMULATOR_RESET, message_class("std_msgs/String"), self._on_reset),
            t.subscribe(api.EMULATOR_PAUSE_SENSORS, message_class("std_msgs/Float64"), self._on_pause),
            t.serve(api.ACTION_IS_RUNNING, self._is_running_type, self._on_is_running),
        ]

    # ----- ROS callbacks (middleware threads): record requests only ---------------------------------------------
    def _on_goal(self, msg) -> None:
        with self._lock:
            if self._module == api.MODULE_NONE:
                api.joint_positions(msg, self._goal)
                self._fresh_goal = True
                self._goal_arrived.notify_all()

    def _on_module(self, msg) -> None:
        with self._lock:
            self._requests.append(("module", str(msg.data)))

    def _on_page(self, msg) -> None:
        with self._lock:
            self._requests.append(("page", int(msg.data)))

    def _on_reset(self, msg) -> None:
        with self._lock:
            self._requests.append(("reset", str(msg.data)))

    def _on_pause(self, msg) -> None:
        with self._lock:
            self._pause_until = time.monotonic() + max(0.0, float(msg.data))
        self.events.append(f"sensors paused for {float(msg.data):.2f} s")

    def _on_is_running(self, request):
        with self._lock:
            pending = any(kind == "page" and int(value) >= 0 for kind, value in self._requests)
            running = pending or time.monotonic() < self._running_until
        return api.is_running_response(self._is_running_type, running)

    # ----- the cycle -------------------------------------------------------------------------------------------
    def run(self, stop: threading.Event, duration_s: float | None = None, on_ready=None) -> None:
        """Step until ``stop`` (or ``duration_s``): each step starts when a goal arrives, or on the 50 ms clock
        when none does (module docstring, "Rates")."""
        period = self.control_dt
        end = None if duration_s is None else time.monotonic() + duration_s
        self._publish(self._frame, index=0)
        if on_ready is not None:
            on_ready()
        due, locked, index = time.monotonic() + period, False, 0
        while not stop.is_set() and (end is None or time.monotonic() < end):
            by_goal = self._wait_for_step(due, locked, stop)
            if by_goal is None:
                continue
            woke = time.monotonic()
            index += 1
            self.stats.count("ticks")
            self.stats.count("goal_steps" if by_goal else "clock_steps")
            if by_goal:
                due = woke + period  # the phase follows the goals
            else:
                self.stats.record("jitter", max(0.0, woke - due))
                skipped = int((woke - due) // period)  # a stalled emulator skips, never bursts to catch up
                self.stats.count("skipped_ticks", skipped)
                due += (skipped + 1) * period
            locked = by_goal
            self.step(index)
            self.stats.record("tick_work", time.monotonic() - woke)

    def _wait_for_step(self, due: float, locked: bool, stop: threading.Event) -> bool | None:
        """Block until the next step may start: True when a goal starts it (one that arrived from half a period
        before ``due``; while ``locked``, waited for until half a period after), False at the clock's deadline,
        None when woken for ``stop`` (checked every 0.1 s)."""
        half = self.control_dt / 2
        deadline = due + (half if locked else 0.0)
        with self._goal_arrived:
            while not stop.is_set():
                now = time.monotonic()
                if self._fresh_goal and now >= due - half:
                    self._fresh_goal = False
                    return True
                if now >= deadline:
                    return False
                wake = due - half if self._fresh_goal else deadline
                self._goal_arrived.wait(min(max(wake - now, 0.0), 0.1))
        return None

    def step(self, index: int) -> None:
        """One 50 ms cycle: apply requests, advance the simulated robot, publish its sensors."""
        now = time.monotonic()
        with self._lock:
            paused = now < self._pause_until
        while True:
            with self._lock:
                if not self._requests:
                    break
                kind, value = self._requests[0]  # popped only once handled: is_running sees a pending page
            if kind == "module" and value != self._module:
                self._switch_module(str(value))
            elif kind == "reset":
                self._reset(str(value))
            elif kind == "page":
                if self._module == api.MODULE_ACTION:
                    self._play(int(value), now)
                else:  # as the real action module: it answers only when enabled
                    self.events.append(f"page {value} ignored: action_module is not enabled")
            with self._lock:
                self._requests.popleft()
        if now < self._running_until:
            frame = self._frame  # the page's physics already ran (see module docstring)
        else:
            with self._lock:
                goal = self._goal.copy()
            frame = self.sim.act(goal)
        self._frame = frame
        if not paused:
            self._publish(frame, index)
        else:
            self.stats.count("paused_ticks")

    def close(self) -> None:
        for h in self._handles:
            h.close()
        self._handles = []
        if self._owns_transport:
            self.transport.close()
        self.sim.close()

    # ----- internals -------------------------------------------------------------------------------------------
    def _switch_module(self, module: str) -> None:
        """The servos keep their last goal across a switch (after a page: the page's final pose)."""
        if module not in KNOWN_MODULES:
            self.events.append(f"module {module!r} is not emulated; joints hold")
        with self._lock:
            self._module = module
        self.events.append(f"module -> {module}")

    def _reset(self, how: str) -> None:
        if how == "stand":
            frame = self.sim.new_episode(teleport=True)
        elif how in ("front", "back"):
            frame = self.sim.lie_down(how)
        else:
            self.events.append(f"reset {how!r} unknown (stand | front | back)")
            return
        with self._lock:
            self._goal = np.array(WALK_READY)
            self._running_until = 0.0
        self._frame = frame
        self.events.append(f"reset -> {how}")

    def _play(self, page: int, now: float) -> None:
        if page in (api.PAGE_STOP, api.PAGE_BRAKE) or page not in PAGES:
            with self._lock:
                self._running_until = 0.0
            known = page in (api.PAGE_STOP, api.PAGE_BRAKE)
            self.events.append(f"page {page}: stop" if known else f"page {page} unknown")
            return
        duration = KeyframePlayer(PAGES[page], self._frame.joint_pos, speed=self.sim.config.stand_up_speed).duration
        with self._lock:  # running from now on, before the physics is computed (is_running must never blink)
            self._running_until = now + duration
        self._frame = self.sim.stand_up(page)
        with self._lock:
            self._goal = np.array(PAGES[page].keyframes[-1].pose)
        self.events.append(f"page {page} played ({duration:.2f} s)")

    def _publish(self, frame: SensorFrame, index: int) -> None:
        t = self.transport
        velocity = (frame.joint_pos - self._prev_q) / self.control_dt
        self._prev_q = frame.joint_pos.copy()
        t.publish(api.PRESENT_JOINT_STATES, api.joint_state_msg(frame.joint_pos, velocity))
        t.publish(api.IMU, api.imu_msg(frame.gyro, frame.accel, quat_from_accel(frame.accel)))
        if self.config.camera and frame.image is not None and index % self.config.camera_every == 0:
            t.publish(api.CAMERA, api.image_msg(frame.image))
        pos, quat = self.sim.true_pose()  # PRIVILEGED, emulator-only topic
        pose = message_class("geometry_msgs/Pose")()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in pos)
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (float(v) for v in quat)
        t.publish(api.EMULATOR_TRUE_POSE, pose)


assert len(JOINT_NAMES) == NUM_JOINTS
