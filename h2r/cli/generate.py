"""``h2r generate``: a robot video from a streams bundle with a trained world model."""

from __future__ import annotations

import argparse

from h2r.cli._common import finite_float, nonnegative_int, positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("generate", help="generate a robot video from a streams bundle with a world model",
                              description="Resize the bundle's streams to the model's size, encode the depths as "
                                          "for training, sample the world model, and write an mp4 at the "
                                          "bundle's size and fps.")
    p.add_argument("streams", metavar="STREAMS_DIR", help="streams bundle (from `h2r render`)")
    p.add_argument("--model", required=True, metavar="CKPT", help="checkpoint folder or training run folder")
    p.add_argument("-o", "--output", required=True, metavar="VIDEO.mp4", help="output video")
    p.add_argument("--steps", type=positive_int, help="sampling steps (default: the model's own)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument("--guidance", type=finite_float, default=1.0, help="classifier-free guidance scale (default 1: off)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r.errors import H2RError
    from h2r.formats.streams import load_streams
    from h2r.formats.video import even_size, write_mp4
    from h2r.images import resize_frames
    from h2r.io import check_writable
    from render.depth import encode_depth
    from worldmodel.checkpoint import load_checkpoint
    from worldmodel.sample import generate

    check_writable(args.output)
    bundle = load_streams(args.streams)
    model = load_checkpoint(args.model)
    if model.layout.uses_state:
        raise H2RError(f"{args.model}: layout 'state' needs the robot trajectory, which a streams bundle lacks; "
                       "use `h2r convert --model` instead")
    height, width = model.config.height, model.config.width
    conditions = {"static_rgb": resize_frames(bundle.static_rgb, height, width),
                  "robot_rgb": resize_frames(bundle.robot_rgb, height, width),
                  "eef_depth": encode_depth(resize_frames(bundle.eef_depth, height, width, mode="nearest")),
                  "scene_depth": encode_depth(resize_frames(bundle.scene_depth, height, width, mode="nearest"))}
    video = generate(model, conditions, steps=args.steps, seed=args.seed, guidance=args.guidance)
    H, W = even_size(*bundle.robot_rgb.shape[1:3])
    write_mp4(args.output, resize_frames(video, H, W, mode="cubic"), float(bundle.meta.get("fps", 16.0)))
    print(f"wrote {len(video)} frames at {H}x{W} to {args.output}")
    return 0
