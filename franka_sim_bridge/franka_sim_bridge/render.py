"""Off-screen rendering of the simulated scene to PNG (MuJoCo's EGL or OSMesa back end).

Needs an OpenGL platform: set ``MUJOCO_GL=egl`` (Debian packages libegl1, libgl1-mesa-dri) or
``MUJOCO_GL=osmesa`` (libosmesa6). Without one, :func:`render_png` returns ``(False, reason)``.
"""
from __future__ import annotations

import os

import mujoco
import numpy as np


def render_frame(sim, width=640, height=480, azimuth=35.0, elevation=-25.0, distance=1.9,
                 lookat=(0.45, 0.0, 0.55)) -> np.ndarray:
    os.environ.setdefault("MUJOCO_GL", "egl")
    renderer = mujoco.Renderer(sim.model, height, width)
    try:
        cam = mujoco.MjvCamera()
        cam.azimuth, cam.elevation, cam.distance = azimuth, elevation, distance
        cam.lookat[:] = lookat
        renderer.update_scene(sim.data, camera=cam)
        return renderer.render().copy()
    finally:
        renderer.close()


def render_png(sim, path, **kw) -> tuple[bool, str]:
    try:
        img = render_frame(sim, **kw)
    except Exception as e:  # noqa: BLE001 - no OpenGL platform here
        return False, f"off-screen rendering unavailable ({e}); set MUJOCO_GL=egl or osmesa"
    from PIL import Image

    Image.fromarray(img).save(path)
    return True, f"rendered the scene to {path}"
