"""Make ``examples/hand_clip.npz``: a right hand reaches for a red can on a checked table cloth, grasps it and
lifts it.

The clip is one `h2r humansim` clip (`h2r.sim.humansim`): a kinematic MuJoCo hand in a scene of the shared
randomisation, drawn from a configuration chosen so that the scene is legible (three objects, the camera half a
metre away and looking down, the hand coming from the side) at a seed and index whose target is the can. Being a
simulated clip, it also holds its scene truth (scene MJCF, object poses and segmentation), so `h2r score` can
score it. Deterministic; 240x416 (the paper's 480x832 halved), 81 frames at 16 fps, some 7 MB.

    python examples/make_hand_clip.py [-o examples/hand_clip.npz]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; read when mujoco is first imported

from h2r.formats.scene_truth import save_simulated_clip  # noqa: E402
from h2r.sim.humansim import HumanSimConfig, simulate_clip  # noqa: E402
from h2r.sim.scene import SceneConfig  # noqa: E402

SEED, INDEX = 0, 39  # the target of this draw is a red checked can, 8.2 cm wide and 11 cm tall
CONFIG = HumanSimConfig(
    height=240, width=416, n_frames=81, fps=16.0, tasks=("grasp_lift",), left_hand=0.0, moving_camera=0.0,
    camera_raise_m=0.13, actor_azimuth=(-1.5, -1.1),  # the person sits to the camera's right
    scene=SceneConfig(n_objects=(3, 3), shapes=("cylinder", "box", "sphere"), tables=("checked-cloth",),
                      half_size_m=(0.03, 0.045), textured_objects=0.5, camera_distance_m=(0.5, 0.55),
                      camera_elevation=(0.7, 0.9), camera_azimuth=(-0.8, 0.8)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("hand_clip.npz"))
    args = parser.parse_args()
    clip, truth = simulate_clip(SEED, INDEX, CONFIG)
    save_simulated_clip(args.output, clip, truth)
    print(f"wrote {args.output} ({args.output.stat().st_size / 1e6:.1f} MB, {clip.num_frames} frames, "
          f"{CONFIG.height}x{CONFIG.width}): {clip.text}")


if __name__ == "__main__":
    main()
