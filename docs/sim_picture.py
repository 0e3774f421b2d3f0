"""Render the picture of the simulated robot in docs/cli.md (by hand, not in tests).

    MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONPATH=. .venv/bin/python docs/sim_picture.py

The model is the one ``rgw sim --scene grasp --end-effector grippers`` runs, in its
start pose; MuJoCo renders it offscreen and Pillow writes the PNG.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
from PIL import Image

from backends.sim import SimBackend

OUT = Path(__file__).with_name("img") / "sim.png"


def main() -> None:
    backend = SimBackend(speed=0, scene="grasp", end_effector="grippers")
    model, data = backend.robot.model, backend.robot.data
    model.vis.global_.offwidth, model.vis.global_.offheight = 1200, 800
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [0.25, 0.0, 0.85]
    camera.distance, camera.azimuth, camera.elevation = 2.4, 215.0, -18.0
    with mujoco.Renderer(model, 520, 780) as renderer:
        renderer.update_scene(data, camera=camera)
        Image.fromarray(renderer.render()).save(OUT, optimize=True)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
