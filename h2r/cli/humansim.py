"""``h2r humansim``: simulated human hand clips with ground-truth scenes (for `h2r score`)."""

from __future__ import annotations

import argparse

from h2r.cli._common import nonnegative_int, parse_size, positive_float, positive_int, progress_bar
from h2r.conventions import FPS, FRAMES
from h2r.lazy import LazyTuple

TASKS = LazyTuple("h2r.sim.humansim", "TASKS")  # h2r.sim.humansim imports MuJoCo
ALL_TASKS = LazyTuple("h2r.sim.humansim", "ALL_TASKS")  # the one-hand tasks and the two-hand ones


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("humansim", help="generate simulated human hand clips with ground truth (MuJoCo)",
                              description="A kinematic human hand grasps and lifts, picks and places, pushes or "
                                          "reaches for objects in randomised table-top scenes; or two hands (a "
                                          "two-hand clip) lift a wide box by its ends (bimanual_lift), or hand a bar "
                                          "from the right hand to the left, which puts it down (handover). Each clip "
                                          "is a hand clip .npz that also holds the hand-free scene as MJCF, the object "
                                          "poses and their segmentation.")
    p.add_argument("-o", "--output", required=True, help="output folder (clip_00000.npz ... and summary.json)")
    p.add_argument("--clips", type=positive_int, required=True, help="number of clips")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="master seed (clip i depends only on seed and i)")
    p.add_argument("--size", type=parse_size, default=(240, 416), metavar="HxW", help="image size (default 240x416)")
    p.add_argument("--frames", type=positive_int, default=FRAMES, help="frames per clip (default %(default)s)")
    p.add_argument("--fps", type=positive_float, default=FPS, help="frames per second (default %(default)g)")
    p.add_argument("--tasks", nargs="+", choices=ALL_TASKS, metavar="TASK",
                   help="tasks to draw from: %(choices)s (default: the one-hand tasks; the two-hand ones, "
                        "bimanual_lift and handover, only when named)")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel processes (default 1)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing non-empty output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r.sim.humansim import HumanSimConfig, check_config, generate_clips

    cfg = HumanSimConfig(height=args.size[0], width=args.size[1], n_frames=args.frames, fps=args.fps,
                         tasks=tuple(dict.fromkeys(args.tasks or TASKS)))
    check_config(cfg)
    with progress_bar(args.clips, "humansim", unit="clip") as bar:
        summary = generate_clips(args.output, args.clips, args.seed, cfg, args.workers,
                                 on_clip=lambda _: bar.update(1), overwrite=args.overwrite)
    totals = summary["totals"]
    print(f"wrote {totals['clips']} clips to {args.output} (moving objects cover "
          f"{100 * totals['moving_object_pixel_share']:.2f} % of the pixels)")
    return 0
