"""Offscreen images of the cell (for viewing only): MuJoCo's renderer on an EGL or OSMesa context.

The GL backend is chosen here explicitly (``mujoco.egl`` / ``mujoco.osmesa``), so it does not depend on
``MUJOCO_GL`` having been set before ``import mujoco``. EGL runs on Mesa llvmpipe without a GPU; OSMesa needs
the Debian package ``libosmesa6``. Images are encoded as PNG with zlib (no imaging dependency).
"""

from __future__ import annotations

import struct
import zlib

import mujoco
import numpy as np

from common.errors import BinpickError

__all__ = ["CellRenderer", "RenderError", "encode_png"]


class RenderError(BinpickError):
    """Offscreen rendering is unavailable (no GL backend) or failed."""


def encode_png(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[i].tobytes() for i in range(h))

    def chunk(tag: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def _gl_context(backend: str, width: int, height: int):
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            raise RenderError(f"unknown GL backend '{backend}'; valid: egl, osmesa")
        return GLContext(width, height)
    except RenderError:
        raise
    except Exception as exc:  # ImportError, EGL/OSMesa errors: all mean "no rendering here"
        raise RenderError(f"cannot create a {backend} GL context: {exc}") from exc


class CellRenderer:
    """One GL context and MuJoCo render context for one compiled model; images up to max_w x max_h."""

    def __init__(self, model: mujoco.MjModel, backend: str = "egl", max_w: int = 1920, max_h: int = 1080):
        self.model, self.max_w, self.max_h = model, max_w, max_h
        self._ctx = _gl_context(backend, max_w, max_h)
        self._ctx.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=4000)
        self._cam = mujoco.MjvCamera()
        self._opt = mujoco.MjvOption()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)

    def render(self, data: mujoco.MjData, width: int, height: int, lookat_m, distance_m: float,
               azimuth_deg: float, elevation_deg: float) -> np.ndarray:
        """An (height, width, 3) uint8 RGB image from a free camera (angles [deg], lengths [m])."""
        if width > self.max_w or height > self.max_h:
            raise RenderError(f"image {width}x{height} exceeds {self.max_w}x{self.max_h}")
        self._ctx.make_current()
        cam = self._cam
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat_m
        cam.distance, cam.azimuth, cam.elevation = distance_m, azimuth_deg, elevation_deg
        mujoco.mjv_updateScene(self.model, data, self._opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, self._con)
        rgb = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, rect, self._con)
        return np.flipud(rgb).copy()

    def close(self) -> None:
        try:
            self._con.free()
            self._ctx.free()
        except Exception:  # best effort at shutdown
            pass
