"""``h2r render``: robot streams of a trajectory (one arm or two) plus the clip's static scene, as a streams bundle."""

from __future__ import annotations

import argparse

from h2r.cli._common import parse_size, progress_bar


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("render", help="render a robot trajectory and the clip's static scene (streams bundle)",
                              description="Render robot RGB, depth, end-effector depth and segmentation along a "
                                          "trajectory in the hand clip's camera, remove the hand from the scene "
                                          "(clean plate, or TSDF for a moving camera), and write a streams folder "
                                          "with meta.json and a preview.mp4. A two-arm trajectory renders both arms "
                                          "in one pass (segmentation links right/... and left/...).")
    p.add_argument("trajectory", metavar="TRAJ.npz",
                   help="robot trajectory, one arm's or two arms' (from `h2r retarget` or `h2r convert`)")
    p.add_argument("--clip", required=True, metavar="CLIP.npz", help="the hand clip the trajectory came from")
    p.add_argument("-o", "--output", required=True, metavar="STREAMS_DIR", help="output streams folder")
    p.add_argument("--size", type=parse_size, default=None, metavar="HxW",
                   help="output size (default: the clip's image size; intrinsics are scaled)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r.formats.bimanual_trajectory import load_any_trajectory
    from h2r.formats.hand_clip import load_hand_clip
    from h2r.formats.streams import check_output, save_streams
    from h2r.io import check_writable
    from h2r.stages.conditions import render_stage

    check_output(args.output, args.overwrite)
    check_writable(args.output)
    trajectory = load_any_trajectory(args.trajectory)
    clip = load_hand_clip(args.clip)
    with progress_bar(len(trajectory.q), "render", unit="frame") as bar:
        bundle = render_stage(trajectory, clip, size=args.size, on_frames=bar.update)
    bundle.meta["provenance"].update(trajectory=str(args.trajectory), clip=str(args.clip))
    save_streams(args.output, bundle, overwrite=args.overwrite)
    H, W = bundle.robot_depth.shape[1:]
    print(f"wrote {bundle.num_frames} frames at {H}x{W} to {args.output}")
    return 0
