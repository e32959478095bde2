"""``h2r simdata``: generate simulated table-top robot episodes."""

from __future__ import annotations

import argparse

from h2r.cli._common import parse_size, progress_bar
from h2r.conventions import FPS

DEFAULT_ROBOT = "panda_gripper"
LIFTED_M = 0.05


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("simdata", help="generate simulated table-top robot episodes (MuJoCo)",
                              description="Scripted push / pick-and-place / reach / failed-grasp episodes with a "
                                          "fixed and a moving camera, robot-free scene renders and logged states.")
    p.add_argument("-o", "--output", required=True, help="output folder (one .npz + .mp4 per episode)")
    p.add_argument("--episodes", type=int, required=True, help="number of episodes")
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help=f"robot name or YAML, or several separated by commas: episode i uses the (i mod n)-th "
                        f"(default {DEFAULT_ROBOT}); a two-arm robot (bimanual_panda_inspire) makes two-arm "
                        f"episodes, each arm with its own task and object")
    p.add_argument("--seed", type=int, default=0, help="master seed (episode i depends only on seed and i)")
    p.add_argument("--size", type=parse_size, default=(64, 112), metavar="HxW", help="image size (default 64x112)")
    p.add_argument("--frames", type=int, default=96, help="frames per episode (default 96)")
    p.add_argument("--fps", type=float, default=FPS, help="frames per second (default %(default)g)")
    p.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    p.add_argument("--no-grasp-weld", action="store_true",
                   help="grasps hold by contact friction alone (default: a weld holds an object once the thumb and "
                        "another finger touch it, recorded per frame as grasp_weld)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing non-empty output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r.sim.dataset import generate_dataset
    from h2r.sim.episode import EpisodeConfig

    cfg = EpisodeConfig(fps=args.fps, n_frames=args.frames, height=args.size[0], width=args.size[1],
                        grasp_weld=not args.no_grasp_weld)
    with progress_bar(args.episodes, "simdata", unit="episode") as bar:
        episodes = generate_dataset(args.output, args.episodes, args.robot, args.seed, cfg, args.workers,
                                    on_episode=lambda _: bar.update(1), overwrite=args.overwrite)
    contact = sum(e["contact_frames"] > 0 for e in episodes)
    lifted = sum(e["lift_m"] >= LIFTED_M for e in episodes)
    print(f"wrote {len(episodes)} episodes ({contact} with contact, {lifted} lifting an object >= "
          f"{LIFTED_M * 100:g} cm) to {args.output}")
    return 0
