"""Many robots, one learner.

Inside a cluster — :mod:`wildwalk.distributed.ray_runner` (``wildwalk train --actors N``): learner, replay and
simulated robots as Ray actors. Outside it — the robot gateway, a gRPC service over TLS with a token per robot:
:mod:`.server` (learner side), :mod:`.client` (robot side: spool, uploads with backoff, weights, heartbeats),
:mod:`.robot_link` (``wildwalk actor``), :mod:`.learner_host` (``wildwalk serve``), :mod:`.auth` (TLS material and
token files), :mod:`.validation` (what an uploaded episode must look like), :mod:`.robots` (who is up: the paper's
Figure 5), :mod:`.bench` (episodes/s and MB/s into durable replay). The wire format is ``gateway/gateway.proto``.

Both paths reuse the one-machine pieces unchanged: :class:`wildwalk.actor.Actor` on the robot, and
:class:`wildwalk.training.inline.InlineRunner` (with ``local_actors=0``) as the learner — its durable episode store,
replay, rate limiter, checkpoints, metrics and resume.
"""
