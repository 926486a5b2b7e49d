"""The simulated world: the OP3 model, the walled court, its randomised appearance, and fast headless rendering.

Importing this package sets the defaults for headless rendering: ``MUJOCO_GL=egl`` (Mesa's llvmpipe on a CPU-only
machine; :mod:`wildwalk.sim.render` honours it even if MuJoCo was imported first) unless the user chose otherwise,
and ``LP_NUM_THREADS=0`` so that llvmpipe renders on the calling thread instead of spawning one thread per core —
the 64×64 frames are too small to gain from threads, and many simulated robots run side by side.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")
if os.environ["MUJOCO_GL"] == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
