"""Offscreen rendering of the rig's cameras: colour (rgb8) and depth (16UC1, mm).

One OpenGL context, one scene and one framebuffer (as large as the largest camera)
serve every camera; a colour and a depth image of one camera come from a single render
pass. The OpenGL platform is ``MUJOCO_GL`` (``egl`` by default: headless, Mesa's
software rasteriser where there is no GPU); a machine without it gets
:class:`NoOpenGL` with what to install.

Sensor images are drawn without shadows, reflections or skybox (a depth camera sees
none of those, and shadows cost 8x the render time in software), and without sites,
joints or other decorations; geom groups 0-2 (the world and the robot) are visible.

MuJoCo reads depth back in reversed Z (``mjDEPTH_ZEROFAR``: 1 at the near plane, 0 at
the far one); with n, f the clipping distances, the distance along the optical axis is
z = f n / (b (f - n) + n) for a buffer value b.
"""

from __future__ import annotations

import os
import time
from typing import Any, Final

import mujoco
import numpy as np

from gateway.robot.cameras import CameraSpec

from .profile import Profile

_FLAGS_OFF: Final = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
    mujoco.mjtRndFlag.mjRND_FOG,
    mujoco.mjtRndFlag.mjRND_HAZE,
)


class NoOpenGL(RuntimeError):
    """No offscreen OpenGL: the cameras cannot render on this machine."""


def gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context of the platform ``MUJOCO_GL`` names (default egl)."""
    platform = os.environ.get("MUJOCO_GL", "egl").lower()
    try:
        if platform == "egl":
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
            from mujoco.egl import GLContext
        elif platform == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            from mujoco.osmesa import GLContext
        elif platform == "glfw":
            from mujoco.glfw import GLContext
        else:
            raise NoOpenGL(f"MUJOCO_GL={platform!r}: set MUJOCO_GL=egl (or osmesa, glfw)")
        ctx = GLContext(width, height)
        ctx.make_current()
    except NoOpenGL:
        raise
    except Exception as e:
        raise NoOpenGL(
            f"cannot open an offscreen OpenGL context with MUJOCO_GL={platform} ({e}); set "
            "MUJOCO_GL=egl with libEGL and Mesa installed (Debian: libegl1 libgl1-mesa-dri), "
            "or MUJOCO_GL=osmesa with libosmesa6"
        ) from e
    return ctx


class Renderer:
    """Renders the cameras of ``model`` (whose kinematics the caller keeps current)."""

    def __init__(self, model: mujoco.MjModel, cameras: tuple[CameraSpec, ...]) -> None:
        self.model = model
        w = int(model.vis.global_.offwidth)
        h = int(model.vis.global_.offheight)
        self._ctx = gl_context(w, h)
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        for f in _FLAGS_OFF:
            self._scene.flags[f] = False
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0
        self._opt.geomgroup[:] = 0
        self._opt.geomgroup[:3] = 1
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._ids = {
            c.name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c.name) for c in cameras
        }
        extent = float(model.stat.extent)
        self.znear = float(model.vis.map.znear) * extent
        self.zfar = float(model.vis.map.zfar) * extent
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        #: time per stage (scene, draw, read, convert); the renderer process shares it
        self.profile = Profile()

    def _bufs(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        b = self._buffers.get((width, height))
        if b is None:
            b = (np.empty((height, width, 3), np.uint8), np.empty((height, width), np.float32))
            self._buffers[(width, height)] = b
        return b

    def render(
        self,
        data: mujoco.MjData,
        name: str,
        width: int,
        height: int,
        rgb: bool = True,
        depth: bool = False,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Colour (H, W, 3) uint8 and depth along the optical axis (H, W) float32 in m,
        top row first (0 where nothing was hit); each only if asked. The arrays are
        reused by the next call of the same size: copy what you keep."""
        prof = self.profile
        t0 = time.perf_counter()
        self._ctx.make_current()
        self._cam.fixedcamid = self._ids[name]
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        t0 = prof.add("scene", t0)
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, self._mjr)
        t0 = prof.add("draw", t0)
        cbuf, dbuf = self._bufs(width, height)
        mujoco.mjr_readPixels(cbuf if rgb else None, dbuf if depth else None, rect, self._mjr)
        t0 = prof.add("read", t0)
        colour = np.flipud(cbuf) if rgb else None
        metres = None
        if depth:
            n, f = self.znear, self.zfar
            b = np.flipud(dbuf)
            with np.errstate(divide="ignore"):
                metres = (f * n) / (b * np.float32(f - n) + np.float32(n))
            metres[b <= 0.0] = 0.0  # the far plane: nothing there
        prof.add("convert", t0)
        return colour, metres

    def close(self) -> None:
        self._mjr.free()
        self._ctx.free()


def depth_mm(metres: np.ndarray, lo: float, hi: float, out: np.ndarray | None = None) -> np.ndarray:
    """16UC1 depth (ruling 20): millimetres, 0 for no return or outside [lo, hi] m."""
    mm = np.rint(metres * 1000.0)
    mm[(metres < lo) | (metres > hi)] = 0.0
    if out is None:
        out = np.empty(metres.shape, np.uint16)
    np.copyto(out, mm, casting="unsafe")
    return out


def downscale(img: np.ndarray, width: int, height: int) -> np.ndarray | None:
    """Average f x f blocks when the size divides by an integer f; None otherwise."""
    h, w = img.shape[:2]
    if w % width or h % height or w // width != h // height:
        return None
    f = w // width
    if f == 1:
        return img
    blocks = img.reshape(height, f, width, f, -1).astype(np.uint32)
    out = (blocks.sum(axis=(1, 3)) + (f * f) // 2) // (f * f)
    return out.astype(img.dtype).reshape((height, width, *img.shape[2:]))
