"""``wildwalk emulate-op3 --context``: the emulated robot is that context's simulated robot (e.g. the worn robot3),
so calibration and health can be exercised through the ROS driver on a robot whose faults are known."""

from __future__ import annotations

import argparse

import pytest

from wildwalk.robot.transport import ros1_available

pytestmark = pytest.mark.skipif(not ros1_available(), reason="ROS 1 message types not installed")


class _Handle:
    def close(self) -> None:
        pass


class _NoTransport:
    """Enough of the Transport protocol to build the emulator without a ROS master: nothing is sent."""

    def subscribe(self, topic, msg_type, callback):  # noqa: ARG002
        return _Handle()

    def serve(self, service, srv_type, handler):  # noqa: ARG002
        return _Handle()

    def publish(self, topic, msg, latch=False):  # noqa: ARG002
        pass

    def close(self) -> None:
        pass


def _emulator(**kw):
    from wildwalk.emulator.op3_manager import EmulatorConfig, OP3Emulator

    return OP3Emulator(EmulatorConfig(camera=False, **kw), transport=_NoTransport())


def test_the_emulated_robot_is_the_contexts_robot():
    from wildwalk.commands import emulate_op3

    parser = argparse.ArgumentParser()
    emulate_op3.add_arguments(parser)
    assert parser.parse_args([]).context == "nominal"
    assert parser.parse_args(["--context", "robot3"]).context == "robot3"
    nominal, worn = _emulator(), _emulator(context="robot3")
    try:
        kp, kp_worn = nominal.sim.model.actuator_gainprm[:, 0], worn.sim.model.actuator_gainprm[:, 0]
        assert worn.sim.config.context == "robot3"
        assert kp_worn == pytest.approx(0.9 * kp)  # robot3: kp x0.9, friction loss x1.8
        assert worn.sim.model.dof_frictionloss.sum() == pytest.approx(1.8 * nominal.sim.model.dof_frictionloss.sum())
    finally:
        nominal.close()
        worn.close()
