"""Grasp execution in MuJoCo (issue 16): hands with collision geometry, objects, seed 002's
soft-synergy closing, the Ferrari-Canny ε quality and a shake test; seed 004's network + PI² in
synergy space (:mod:`synpipe.grasp.learning`).

MuJoCo's offscreen renderer (the grasp pictures) needs an OpenGL; EGL is tried first where the
environment names none (:mod:`synpipe.grasp.draw` falls back to matplotlib).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # read when mujoco is first imported
