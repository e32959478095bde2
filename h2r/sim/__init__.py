"""The MuJoCo table-top simulator: scenes, scripted tasks, episodes, and nominalization."""

import os

# Render headless unless the user chose another MuJoCo GL backend (read when mujoco is first imported).
os.environ.setdefault("MUJOCO_GL", "egl")
