"""Registers wildwalk's environments with Gymnasium (import side effect of ``import wildwalk``)."""

import gymnasium

if "wildwalk/OP3Court-v0" not in gymnasium.registry:
    gymnasium.register(
        id="wildwalk/OP3Court-v0",
        entry_point="wildwalk.task.env:OP3CourtEnv",
    )
