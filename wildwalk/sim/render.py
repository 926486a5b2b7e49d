"""Headless offscreen rendering, made fast enough for 64×64 camera frames at every control step on a CPU.

Why not ``mujoco.Renderer``: it is the same calls, but this class keeps one scene and context per camera size,
switches off shadows, reflections and skybox once (they dominate llvmpipe's cost), reads pixels into a reused
buffer, and can re-upload textures that :func:`wildwalk.sim.arena.randomize_appearance` rewrote.
"""

from __future__ import annotations

import os

import numpy as np

import wildwalk.sim  # noqa: F401  (sets MUJOCO_GL=egl and LP_NUM_THREADS=0 unless the user chose otherwise)
import mujoco  # noqa: E402

_OFF_FLAGS = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX,
              mujoco.mjtRndFlag.mjRND_FOG, mujoco.mjtRndFlag.mjRND_HAZE)  # fmt: skip


def _gl_context_class():
    """The OpenGL context class for ``MUJOCO_GL``, chosen now rather than when mujoco was first imported (which
    may have happened before wildwalk.sim set the default, e.g. under pytest), so import order does not matter."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.gl_context import GLContext
    return GLContext


class Renderer:
    """Renders RGB uint8 images of ``model`` from named cameras, up to the model's offscreen size."""

    def __init__(self, model: mujoco.MjModel, max_geom: int = 200):
        self._model = model
        width, height = model.vis.global_.offwidth, model.vis.global_.offheight
        self._gl = _gl_context_class()(width, height)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        for flag in _OFF_FLAGS:
            self._scene.flags[flag] = 0
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # no sites
        self._option.geomgroup[:] = 0
        self._option.geomgroup[0] = self._option.geomgroup[1] = 1  # arena and robot
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._perturb = mujoco.MjvPerturb()
        self._buffers: dict[tuple[int, int], np.ndarray] = {}

    def upload_textures(self, *texture_ids: int) -> None:
        """Send textures whose data changed in ``model.tex_data`` to the GPU (or llvmpipe's memory)."""
        self._gl.make_current()
        for tex in texture_ids:
            mujoco.mjr_uploadTexture(self._model, self._context, int(tex))

    def render(self, data: mujoco.MjData, camera: str | int, width: int = 64, height: int = 64) -> np.ndarray:
        """A new (height, width, 3) uint8 image from ``camera`` at the state in ``data`` (kinematics current)."""
        cam_id = camera if isinstance(camera, int) else self._model.camera(camera).id
        self._camera.fixedcamid = cam_id
        self._gl.make_current()
        mujoco.mjv_updateScene(self._model, data, self._option, self._perturb, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, self._context)
        buf = self._buffers.get((height, width))
        if buf is None:
            buf = self._buffers[(height, width)] = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(buf, None, rect, self._context)
        return np.flipud(buf).copy()

    def close(self) -> None:
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
            self._gl.free()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001  (interpreter shutdown: GL may be gone already)
            pass
