"""wildwalk: a bipedal robot (ROBOTIS OP3) that learns to walk by itself.

Importing the package registers the Gymnasium environment ``wildwalk/OP3Court-v0``.
"""

__version__ = "0.1.0"

from wildwalk import sim as _sim  # noqa: E402,F401  (side effect: headless-rendering defaults, before any mujoco import)
from wildwalk import _gym_registration  # noqa: E402,F401  (side effect: gymnasium.register)
