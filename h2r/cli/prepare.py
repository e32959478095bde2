"""``h2r prepare``: cut robot episodes into world-model training clips."""

from __future__ import annotations

import argparse

from h2r.cli._common import parse_size, progress_bar
from h2r.conventions import FRAMES, HEIGHT, WIDTH
from h2r.lazy import LazyTuple

SIGNALS = LazyTuple("h2r.stages.nominalization", "SIGNALS")  # both modules import MuJoCo
STATIC_CONTEXTS = LazyTuple("h2r.stages.static_context", "STATIC_CONTEXTS")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("prepare", help="cut robot episodes into world-model training clips",
                              description="Render the robot streams of each fixed-length window of each episode "
                                          "and write one training example (.npz) per clip and camera.")
    p.add_argument("episodes", help="folder of episode .npz files (from `h2r simdata`)")
    p.add_argument("-o", "--output", required=True, help="output folder for the clips")
    p.add_argument("--frames", type=int, default=FRAMES, help="frames per clip (default %(default)s)")
    p.add_argument("--size", type=parse_size, default=(HEIGHT, WIDTH), metavar="HxW",
                   help=f"clip size (default {HEIGHT}x{WIDTH})")
    p.add_argument("--signal", choices=SIGNALS, default="nominal", metavar="SIGNAL",
                   help="robot signal to render (%(choices)s): nominal (default), raw actions or logged states")
    p.add_argument("--static", choices=STATIC_CONTEXTS, default="first_frame", metavar="CONTEXT",
                   help="a fixed camera's static context (%(choices)s): its first frame, robot included (default, the paper's) "
                        "or the scene rendered without the robot (robot_free, as hand removal gives it)")
    p.add_argument("--heldout", type=float, default=0.1, help="share of episodes held out (default 0.1)")
    p.add_argument("--carry", action=argparse.BooleanOptionalAction, default=True,
                   help="also store the decided carry (carry_rgb: the static context with what the end effector lifts "
                        "or pushes moved with it, h2r.stages.carry), which `h2r eval` gives the model as convert does "
                        "(default on; needs the scene depth)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing non-empty output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # these pull in torch: imported only when the command runs
    from h2r.prepare import PrepareConfig, prepare_clips
    from h2r.robots.bimanual import load_any_robot

    cfg = PrepareConfig(frames=args.frames, height=args.size[0], width=args.size[1], signal=args.signal,
                        heldout_fraction=args.heldout, static=args.static, carry=args.carry)
    with progress_bar(None, "prepare", unit="episode") as bar:
        def on_episode(_: str, total: int) -> None:
            bar.total = total
            bar.update(1)

        summary = prepare_clips(args.episodes, args.output, cfg, load_any_robot, on_episode=on_episode,
                                overwrite=args.overwrite)
    print(f"wrote {len(summary['clips'])} clips to {args.output}")
    for item in summary["skipped"]:
        print(f"skipped {item['episode']} ({item['frames']} frames): {item['reason']}")
    return 0
