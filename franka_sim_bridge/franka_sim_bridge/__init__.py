"""MuJoCo scene builder (Panda + cabinet + elastic bands) and a simulator node that speaks the
Franka driver's topics."""
import os as _os

# MuJoCo picks its OpenGL platform when it is first imported: default to headless EGL so that
# off-screen rendering works without a display (override with MUJOCO_GL=osmesa or glfw).
_os.environ.setdefault("MUJOCO_GL", "egl")
