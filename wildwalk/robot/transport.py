"""The one narrow interface between wildwalk's robot code and a ROS middleware: publish, subscribe, call, serve.

Why an interface this small: the driver (:mod:`wildwalk.robot.ros_op3`) and the emulator
(:mod:`wildwalk.emulator`) only ever publish a message on a topic, react to messages on a topic, call a service and
offer one. ROS 1 (rospy) and ROS 2 (rclpy) both do these four things and — usefully — generate message classes at
the same import paths (``sensor_msgs.msg.JointState``, ``std_msgs.msg.Int32``, ``std_srvs.srv.Trigger``) with the
same fields, so code that builds messages through :func:`message_class` and talks through a :class:`Transport`
runs on either. Only :class:`RosTransport` (ROS 1) exists today; a ``Ros2Transport`` would implement the same
protocol over one ``rclpy`` node and executor thread.

Timestamps are deliberately not part of the interface: receivers stamp messages with their own monotonic clock
on arrival (ROS 1 and ROS 2 header stamps differ in type, and the robot's wall clock is not monotonic).
"""

from __future__ import annotations

import importlib
import os
import threading
from collections.abc import Callable
from typing import Any, Protocol

from wildwalk.errors import WildwalkError


class TransportError(WildwalkError):
    """The middleware is missing or unreachable (no rospy, no ROS master, a service that never appears)."""


class Subscription(Protocol):
    def close(self) -> None: ...


class Transport(Protocol):
    """What robot code needs from a middleware. Callbacks run on the middleware's threads: keep them short."""

    def publish(self, topic: str, msg: Any, latch: bool = False) -> None: ...

    def subscribe(self, topic: str, msg_type: type, callback: Callable[[Any], None]) -> Subscription: ...

    def call(self, service: str, srv_type: type, request: Any = None, timeout_s: float = 1.0) -> Any: ...

    def serve(self, service: str, srv_type: type, handler: Callable[[Any], Any]) -> Subscription: ...

    def subscriber_count(self, topic: str) -> int: ...

    def close(self) -> None: ...


def message_class(name: str) -> type:
    """``"sensor_msgs/JointState"`` -> the generated class; ``"std_srvs/Trigger"`` finds services too."""
    package, _, cls = name.partition("/")
    for kind in ("msg", "srv"):
        try:
            module = importlib.import_module(f"{package}.{kind}")
        except ImportError:
            continue
        if hasattr(module, cls):
            return getattr(module, cls)
    raise TransportError(
        f"ROS message type {name} is not installed (Debian: python3-{package.replace('_', '-')}; "
        "then scripts/link_ros_python.sh makes the venv see it)"
    )


def ros1_available() -> bool:
    """True when rospy can be imported (Debian's python3-rospy, made visible to the venv)."""
    try:
        importlib.import_module("rospy")
    except ImportError:
        return False
    return True


class _RosSubscription:
    def __init__(self, handle: Any):
        self._handle = handle

    def close(self) -> None:
        if self._handle is not None:
            self._handle.unregister()
            self._handle = None


_node_lock = threading.Lock()
_node_name: str | None = None


def _init_node(name: str) -> str:
    """One rospy node per process (a rospy rule): the first transport names it, later ones share it."""
    global _node_name
    import rospy

    with _node_lock:
        if _node_name is None:
            if "ROS_MASTER_URI" not in os.environ:
                raise TransportError("ROS_MASTER_URI is not set: start a roscore and export its URI")
            import rosgraph

            if not rosgraph.is_master_online():
                raise TransportError(f"no ROS master at {os.environ['ROS_MASTER_URI']}")
            # disable_signals: wildwalk owns SIGINT (the CLI, pytest); rospy must not shut down behind its back.
            rospy.init_node(name, anonymous=True, disable_signals=True, log_level=rospy.WARN)
            _node_name = rospy.get_name()
        return _node_name


class RosTransport:
    """ROS 1 through rospy. Publishers are created on first use per topic and kept; ``close`` releases this
    transport's publishers, subscriptions and services (the process's node lives on for the next transport).

    Loopback only unless the environment says otherwise: rospy binds its servers to the address in ``ROS_IP`` /
    ``ROS_HOSTNAME``; set ``ROS_IP=127.0.0.1`` to keep every socket on the loopback interface.
    """

    def __init__(self, node_name: str = "wildwalk"):
        try:
            import rospy
        except ImportError as exc:
            raise TransportError(
                "rospy is not importable: install Debian's ros-core python3-rospy python3-sensor-msgs "
                "python3-std-msgs python3-std-srvs and run scripts/link_ros_python.sh"
            ) from exc
        self._rospy = rospy
        self.node_name = _init_node(node_name)
        self._lock = threading.Lock()
        self._publishers: dict[str, Any] = {}
        self._handles: list[Any] = []
        self._proxies: dict[str, Any] = {}
        self._closed = False

    def publish(self, topic: str, msg: Any, latch: bool = False) -> None:
        with self._lock:
            if self._closed:
                return
            pub = self._publishers.get(topic)
            if pub is None:
                pub = self._rospy.Publisher(topic, type(msg), queue_size=2, latch=latch, tcp_nodelay=True)
                self._publishers[topic] = pub
        pub.publish(msg)

    def advertise(self, topic: str, msg_type: type, latch: bool = False) -> None:
        """Create the publisher now, so subscribers can connect before the first message (optional)."""
        with self._lock:
            if topic not in self._publishers:
                self._publishers[topic] = self._rospy.Publisher(
                    topic, msg_type, queue_size=2, latch=latch, tcp_nodelay=True
                )

    def subscribe(self, topic: str, msg_type: type, callback: Callable[[Any], None]) -> Subscription:
        # queue_size=1 + tcp_nodelay: a controller wants the newest message, never a backlog of old ones.
        handle = self._rospy.Subscriber(topic, msg_type, callback, queue_size=1, tcp_nodelay=True, buff_size=2**24)
        with self._lock:
            self._handles.append(handle)
        return _RosSubscription(handle)

    def call(self, service: str, srv_type: type, request: Any = None, timeout_s: float = 1.0) -> Any:
        rospy = self._rospy
        with self._lock:
            proxy = self._proxies.get(service)
        try:
            if proxy is None:
                rospy.wait_for_service(service, timeout=timeout_s)
                proxy = rospy.ServiceProxy(service, srv_type)
                with self._lock:
                    self._proxies[service] = proxy
            return proxy() if request is None else proxy(request)
        except (rospy.ROSException, rospy.ServiceException, OSError) as exc:
            with self._lock:
                self._proxies.pop(service, None)  # look the service up again next time (it may have restarted)
            raise TransportError(f"service {service} failed: {exc}") from exc

    def serve(self, service: str, srv_type: type, handler: Callable[[Any], Any]) -> Subscription:
        handle = self._rospy.Service(service, srv_type, handler)
        with self._lock:
            self._handles.append(handle)

        class _Service:
            def close(self_inner) -> None:
                handle.shutdown()

        return _Service()

    def subscriber_count(self, topic: str) -> int:
        with self._lock:
            pub = self._publishers.get(topic)
        return 0 if pub is None else int(pub.get_num_connections())

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            pubs, handles = list(self._publishers.values()), list(self._handles)
            self._publishers.clear()
            self._handles.clear()
        for pub in pubs:
            pub.unregister()
        for h in handles:
            if hasattr(h, "unregister"):
                h.unregister()
            else:
                h.shutdown()
