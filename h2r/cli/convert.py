"""``h2r convert``: hand data in, robot video (and every intermediate) out."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from h2r.cli._common import SIDES, nonnegative_int, parse_size, positive_int, print_json, progress_bar
from h2r.cli.generate import add_carry_option
from h2r.cli.retarget import MODES, add_grasp_option, add_hand_scale_option, arm_lines, base_poses, pose_tuple
from h2r.conventions import DEFAULT_ROBOT

if TYPE_CHECKING:
    import numpy as np

    from h2r.pipeline import ConvertConfig


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "convert", help="convert a human hand clip into a robot manipulation video",
        description="Load INPUT (a hand clip .npz, a DexYCB camera folder, an HO-3D sequence folder, an H2O camera folder or a video), "
                    "retarget the hand to the robot, render the robot and the hand-free scene, and generate the "
                    "robot video with the world model. Writes robot_video.mp4, composite.mp4, overlay.mp4, preview.mp4, "
                    "streams/, trajectory.npz and report.json into OUT_DIR.")
    p.add_argument("input", help="hand clip .npz, DexYCB camera folder, HO-3D sequence folder, H2O camera folder or video file")
    p.add_argument("-o", "--output", help="output directory (default: out/<input name>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing non-empty output directory")
    p.add_argument("--base-pose", metavar="V,V,...", action="append",
                   help="robot base in the camera frame: x,y,z,roll,pitch,yaw or 16 numbers of a 4x4 (default: "
                        "automatic); a two-arm robot takes it twice, the right arm's base then the left arm's")
    p.add_argument("--depth", help="videos only: folder of 16-bit depth PNGs (millimetres), one per frame")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout")
    add_conversion_options(p)
    p.set_defaults(func=run)


def add_conversion_options(p: argparse.ArgumentParser) -> None:
    """The options of one conversion, shared by ``convert`` and ``convert-batch``."""
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help="robot name (see `h2r robots`) or robot .yaml file (default %(default)s)")
    p.add_argument("--mode", choices=MODES, default="trajectory", help="retargeting solver (default trajectory)")
    add_hand_scale_option(p)
    add_grasp_option(p)
    p.add_argument("--nominalize", action="store_true",
                   help="replay the retargeted joints through the robot-only MuJoCo controller before rendering")
    p.add_argument("--size", type=parse_size, help="stream size HxW (default: the input's image size)")
    p.add_argument("--no-generate", action="store_true", help="stop after the streams (no world model)")
    p.add_argument("--model", help="world-model checkpoint (default: the one shipped in checkpoints/default)")
    p.add_argument("--steps", type=positive_int, help="sampling steps (default: the model's)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="sampling seed (default 0)")
    add_carry_option(p)
    p.add_argument("--side", choices=SIDES, default="right", metavar="SIDE",
                   help="videos only: which hand (%(choices)s; default %(default)s)")
    p.add_argument("--hand", choices=("right", "left"),
                   help="of a two-hand clip, the hand a one-arm robot follows (a two-arm robot follows both)")


def conversion_config(args: argparse.Namespace, T_cam_base: np.ndarray | None = None) -> ConvertConfig:
    """The ``ConvertConfig`` that the options of ``add_conversion_options`` describe; ``T_cam_base`` (4, 4), or
    (2, 4, 4) for a two-arm robot's bases (right, left)."""
    from h2r.pipeline import ConvertConfig

    return ConvertConfig(robot=args.robot, mode=args.mode, hand_scale=args.hand_scale, grasp=args.grasp,
                         nominalize=args.nominalize, size=args.size, hand=args.hand,
                         T_cam_base=pose_tuple(T_cam_base),
                         generate=not args.no_generate, model=args.model, steps=args.steps, seed=args.seed,
                         carry=args.carry)


class _StageBars:
    """Progress bars per pipeline stage (silent when stderr is not a terminal)."""

    def __init__(self) -> None:
        self.bar = None

    def __call__(self, stage: str, n: int | None) -> None:
        if n is not None and n < 0:
            self.bar.update(-n)
            return
        self.close()
        self.bar = progress_bar(n, stage, unit="frame" if n else "it")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    from h2r.pipeline import convert

    cfg = conversion_config(args, base_poses(args.base_pose))
    out = Path(args.output or Path("out") / Path(args.input.rstrip("/")).stem)
    bars = _StageBars()
    try:
        report = convert(args.input, out, cfg, overwrite=args.overwrite, progress=bars,
                         depth_dir=args.depth, side=args.side)
    finally:
        bars.close()
    if args.json:
        print_json({"output": str(out), **report})
        return 0
    r = report["retarget"]
    print(f"{args.input}: {report['input_format']}, {report['frames']} frames at {report['fps']:g} fps -> {out}/")
    if "arm_gap_mm" in r:  # two arms
        print("\n".join(arm_lines(r)))
    else:
        print(f"  robot {report['robot']}: wrist error {r['wrist_pos_err_mm']['mean']:.1f} mm, fingertip error "
              f"{r['fingertip_err_mm']['mean']:.1f} mm (mean)")
    print(f"  grasp: {r['grasp']['why']}")
    print(f"  outputs: {', '.join(report['outputs'])}")
    print("  timings: " + ", ".join(f"{k} {v:.1f} s" for k, v in report["timings_s"].items()))
    for warning in report["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    return 0
