"""Joint health of each robot, from the episodes it already sends (``wildwalk health``, docs/architecture.md).

``signals`` reads commanded and measured joint positions out of stored episodes, ``servo`` fits each joint's servo
(tracking error, stiffness, damping, command delay, dead band, static error), ``assess`` compares a robot with
its own history and with the other robots and flags joints, ``run`` does it for a run directory, ``monitor`` live
in the learner, ``plot`` draws joints x time, ``probe`` collects small excitation episodes from simulated robots.
"""
