"""Off-screen rendering of the simulated scene to PNG (MuJoCo's EGL or OSMesa back end).

Needs an OpenGL platform: set ``MUJOCO_GL=egl`` (Debian packages libegl1, libgl1-mesa-dri) or
``MUJOCO_GL=osmesa`` (libosmesa6). Without one, :func:`render_png` returns ``(False, reason)``.
"""
from __future__ import annotations

import os

import mujoco
import numpy as np


def _camera(azimuth=-40.0, elevation=-22.0, distance=2.1, lookat=(0.35, 0.0, 0.5)):
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation, cam.distance = azimuth, elevation, distance
    cam.lookat[:] = lookat
    return cam


def render_frame(sim, width=640, height=480, **camera) -> np.ndarray:
    os.environ.setdefault("MUJOCO_GL", "egl")
    renderer = mujoco.Renderer(sim.model, height, width)
    try:
        renderer.update_scene(sim.data, camera=_camera(**camera))
        return renderer.render().copy()
    finally:
        renderer.close()


class FrameWriter:
    """Writes a PNG of the simulation every ``period`` simulated seconds into ``directory``
    (``frame_<ms>.png``). One renderer, created in the thread that renders. If off-screen
    rendering is unavailable, ``error`` says why and no more frames are attempted."""

    def __init__(self, directory, period, width=480, height=360, **camera):
        from pathlib import Path

        self.dir = Path(directory)
        self.period, self.size, self.camera = float(period), (height, width), _camera(**camera)
        self.next_t = 0.0
        self.renderer = None
        self.error = ""
        self.written = 0

    def maybe_write(self, sim) -> None:
        if self.error or sim.time + 1e-9 < self.next_t:
            return
        self.next_t += self.period * max(1, int((sim.time - self.next_t) / self.period) + 1)
        try:
            from PIL import Image

            if self.renderer is None:
                os.environ.setdefault("MUJOCO_GL", "egl")
                self.dir.mkdir(parents=True, exist_ok=True)
                self.renderer = mujoco.Renderer(sim.model, *self.size)
            self.renderer.update_scene(sim.data, camera=self.camera)
            Image.fromarray(self.renderer.render()).save(self.dir / f"frame_{int(round(sim.time * 1000)):07d}.png")
            self.written += 1
        except Exception as e:  # noqa: BLE001 - no OpenGL platform here
            self.error = f"off-screen rendering unavailable ({e}); set MUJOCO_GL=egl or osmesa"

    def close(self):
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def render_png(sim, path, **kw) -> tuple[bool, str]:
    try:
        img = render_frame(sim, **kw)
    except Exception as e:  # noqa: BLE001 - no OpenGL platform here
        return False, f"off-screen rendering unavailable ({e}); set MUJOCO_GL=egl or osmesa"
    from PIL import Image

    Image.fromarray(img).save(path)
    return True, f"rendered the scene to {path}"
