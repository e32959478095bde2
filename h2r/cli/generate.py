"""``h2r generate``: a robot video from a streams bundle with a trained world model."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from h2r.cli._common import finite_float, nonnegative_int, positive_int

if TYPE_CHECKING:
    from h2r.formats.streams import StreamsBundle


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("generate", help="generate a robot video from a streams bundle with a world model",
                              description="Build the model's conditions from the bundle as training and `h2r "
                                          "convert` do (the robot rendered at the model's size along the "
                                          "trajectory), sample the world model, and write an mp4 at the bundle's "
                                          "size and fps: on the streams of `h2r convert --no-generate` the video "
                                          "`h2r convert` would have made.")
    p.add_argument("streams", metavar="STREAMS_DIR", help="streams bundle (from `h2r render` or `h2r convert`)")
    p.add_argument("--model", required=True, metavar="CKPT", help="checkpoint folder or training run folder")
    p.add_argument("-o", "--output", required=True, metavar="VIDEO.mp4", help="output video")
    p.add_argument("--trajectory", metavar="TRAJ.npz",
                   help="the trajectory the streams were rendered from (default: trajectory.npz of the conversion "
                        "folder holding STREAMS_DIR, else the one `h2r render` recorded; without one the stored "
                        "robot streams are resized to the model's size)")
    p.add_argument("--clip", metavar="INPUT", help="moving cameras only: the hand data (any `h2r convert` input) "
                                                   "whose camera path the streams follow")
    p.add_argument("--steps", type=positive_int, help="sampling steps (default: the model's own)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument("--guidance", type=finite_float, default=1.0, help="classifier-free guidance scale (default 1: off)")
    add_carry_option(p)
    p.set_defaults(func=run)


def add_carry_option(p: argparse.ArgumentParser) -> None:
    """``--carry`` / ``--no-carry``, shared by ``generate``, the conversions and ``score``."""
    p.add_argument("--carry", action=argparse.BooleanOptionalAction, default=True,
                   help="give the world model the decided carry as its static context: the object the end effector "
                        "lifts moved with it by a fixed rule on the rendered streams, h2r.stages.carry (default on; "
                        "--no-carry: the scene as it was, the model alone decides what moves)")


def trajectory_path(streams_dir: str, bundle: StreamsBundle) -> Path | None:
    """The trajectory of a bundle: its conversion folder's, else the one `h2r render` recorded; None if neither."""
    from h2r import output_folder

    beside = Path(streams_dir).resolve().parent / output_folder.TRAJECTORY
    recorded = bundle.meta.get("provenance", {}).get("trajectory")
    for path in (beside, recorded and Path(recorded)):
        if path and path.is_file():
            return path
    return None


def run(args: argparse.Namespace) -> int:
    from h2r.conventions import FPS
    from h2r.formats.bimanual_trajectory import load_any_trajectory
    from h2r.formats.streams import load_streams
    from h2r.formats.video import write_mp4
    from h2r.io import check_writable
    from h2r.pipeline import display_size, load_input
    from h2r.sampler import local_sampler
    from h2r.stages.generation import generate_stage

    check_writable(args.output)
    bundle = load_streams(args.streams)
    path = Path(args.trajectory) if args.trajectory else trajectory_path(args.streams, bundle)
    trajectory = None if path is None else load_any_trajectory(path)
    clip = load_input(args.clip, frames_on_disk=True)[1] if args.clip else None
    sampler = local_sampler(args.model, args.guidance)  # loads (and checks) the checkpoint
    if trajectory is None:
        print(f"h2r generate: warning: no trajectory for {args.streams}: its stored robot streams are resized to "
              "the model's size (training renders them at it), and no object is carried; give --trajectory",
              file=sys.stderr)
    video, info = generate_stage(bundle, trajectory, clip, args.model, args.steps, args.seed, sampler,
                                 carry=args.carry and trajectory is not None)
    for warning in info["warnings"]:
        print(f"h2r generate: warning: {warning}", file=sys.stderr)
    frames = display_size(video)
    write_mp4(args.output, frames, trajectory.fps if trajectory else float(bundle.meta.get("fps", FPS)))
    print(f"wrote {len(frames)} frames at {frames.shape[1]}x{frames.shape[2]} to {args.output}")
    return 0
