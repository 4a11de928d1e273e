"""Shared fixtures: headless rendering, and small worlds built once per session."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
