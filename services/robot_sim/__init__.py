"""robot_sim: ARMAR-IIIb in MuJoCo standing in for the real robot and the real human (DESIGN §5).

Importing the package selects EGL (headless) rendering unless MUJOCO_GL is already set; it must
happen before the first ``import mujoco``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
