"""The emergency stop: one latch that several sources can set, checked by the control loop at every tick.

Sources: :meth:`EStop.trigger` (code), a key on the operator's terminal (:meth:`EStop.listen_keyboard`), and a ROS
topic (:meth:`EStop.listen_topic`, ``std_msgs/Bool`` — ``True`` stops, ``False`` is ignored so a stuck publisher
cannot release it). It stays set until an operator calls :meth:`EStop.clear`: a stop that released itself when
the message stream ended would restart a robot nobody is watching.

What a stop does is the control loop's and the actor's business: the loop sends the last safe pose from the next
tick on (the policy's commands are dropped), a get-up in progress is braked, and the actor ends the episode and
stops.
"""

from __future__ import annotations

import os
import select
import sys
import threading
import time

from wildwalk.robot.transport import Subscription, Transport, message_class

DEFAULT_TOPIC = "/wildwalk/estop"


class EStop:
    def __init__(self) -> None:
        self._event = threading.Event()
        self._lock = threading.Lock()
        self.reason: str | None = None
        self.triggered_at: float | None = None  # monotonic
        self._subs: list[Subscription] = []
        self._stop_listening = threading.Event()

    def trigger(self, reason: str) -> None:
        with self._lock:
            if not self._event.is_set():
                self.reason, self.triggered_at = reason, time.monotonic()
                self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    @property
    def event(self) -> threading.Event:
        """The latch as an Event, e.g. the ``stop`` of :meth:`wildwalk.actor.Actor.run_episode`."""
        return self._event

    def clear(self) -> None:
        """Operator only: release the stop."""
        with self._lock:
            self._event.clear()
            self.reason = self.triggered_at = None

    def listen_topic(self, transport: Transport, topic: str = DEFAULT_TOPIC) -> None:
        bool_msg = message_class("std_msgs/Bool")

        def on_msg(msg) -> None:
            if bool(msg.data):
                self.trigger(f"topic {topic}")

        self._subs.append(transport.subscribe(topic, bool_msg, on_msg))

    def listen_keyboard(self, keys: str = "eq ", stream=None) -> bool:
        """Watch the terminal: any of ``keys`` (default e, q, space) followed by Enter stops the robot.
        Returns False (and does nothing) when stdin is not a terminal, e.g. under a service manager or pytest."""
        stream = sys.stdin if stream is None else stream
        if not hasattr(stream, "isatty") or not stream.isatty():
            return False

        def watch() -> None:
            fd = stream.fileno()
            while not self._stop_listening.is_set():
                try:
                    ready, _, _ = select.select([fd], [], [], 0.2)
                    line = os.read(fd, 64).decode(errors="replace") if ready else None
                except (OSError, ValueError):  # the terminal went away: nothing more to listen to
                    return
                if line is not None and (any(k in line for k in keys) or line.strip() == ""):
                    self.trigger("keyboard")

        threading.Thread(target=watch, name="estop-keyboard", daemon=True).start()
        return True

    def close(self) -> None:
        self._stop_listening.set()
        for sub in self._subs:
            sub.close()
        self._subs.clear()
