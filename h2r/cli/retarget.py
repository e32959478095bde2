"""``h2r retarget``: a hand clip to a robot joint trajectory (and its report), for one arm or two.

It runs `h2r.pipeline.retarget_stage`, the retargeting of ``h2r convert``: a two-arm robot follows both hands of a
two-hand clip in one problem and writes a two-arm trajectory (`h2r.formats.bimanual_trajectory`)."""

from __future__ import annotations

import argparse

import numpy as np

from h2r.errors import H2RError

MODES = ("trajectory", "per-frame")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("retarget", help="retarget a hand clip to a robot joint trajectory",
                              description="Solve arm + hand joints that follow the clip's wrist pose and fingers "
                                          "(CasADi/IPOPT), within joint and velocity limits. A two-arm robot (e.g. "
                                          "bimanual_panda_inspire) follows both hands of a two-hand clip in one "
                                          "problem that keeps the arms apart, and writes a two-arm trajectory.")
    p.add_argument("clip", help="hand clip .npz (keypoints, fps, camera, side)")
    p.add_argument("--robot", default="panda_inspire", help="robot name (see `h2r robots`) or robot .yaml file")
    p.add_argument("-o", "--output", required=True, help="output trajectory .npz")
    p.add_argument("--report", help="report .json (default: beside the output, TRAJ.report.json)")
    p.add_argument("--mode", choices=MODES, default="trajectory",
                   help="trajectory: whole-clip optimisation (default); per-frame: fast, warm-started frame by frame")
    p.add_argument("--base-pose", metavar="V,V,...", action="append",
                   help="robot base in the camera frame, comma-separated: x,y,z,roll,pitch,yaw (m, rad) or the 16 "
                        "numbers of a 4x4 (row-major); default: placed automatically so the wrist path is reachable "
                        "(write --base-pose=-0.1,... when the first number is negative); a two-arm robot takes it "
                        "twice, the right arm's base then the left arm's")
    add_hand_scale_option(p)
    p.add_argument("--hand", choices=("right", "left"),
                   help="of a two-hand clip, the hand a one-arm robot follows (a two-arm robot follows both)")
    add_grasp_option(p)
    p.add_argument("--preview", help="also write a .png (a grid of frames zoomed on the hand) or .mp4 preview of "
                                     "the fit (both arms' for two)")
    p.set_defaults(func=run)


def add_hand_scale_option(p: argparse.ArgumentParser) -> None:
    """``--hand-scale auto|FLOAT``, shared by ``retarget`` and the conversions."""
    p.add_argument("--hand-scale", type=hand_scale, default=None, metavar="auto|FLOAT",
                   help="robot hand size / human hand size; auto (default): fitted to the clip's measured bone "
                        "lengths so its open and closed fingertips map into the robot's reach (the robot's fixed "
                        "value when the clip does not show every finger joint)")


def add_grasp_option(p: argparse.ArgumentParser) -> None:
    """``--grasp``, shared by ``retarget``, the conversions and ``score``."""
    p.add_argument("--grasp", action="store_true",
                   help="close the fingers on the objects the hand holds, from the clip's object geometry (a simulated "
                        "human clip's scene); off by default: the terms still pull the wrist tens of mm off the hand "
                        "and take 1.5-6 s CPU per 81-frame clip; "
                        "one-arm robots only (a two-arm robot has no grasp terms yet: ignored, and the report says so)")


def hand_scale(text: str) -> float | None:
    """``auto`` -> None; else a positive finite number."""
    if text.strip().lower() == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither auto nor a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be auto or a positive number (robot / human hand size)")
    return value


def base_pose(text: str | None) -> np.ndarray | None:
    """A 4x4 pose from 6 (xyz + rpy) or 16 comma-separated numbers; None stays None."""
    from retarget.placement import pose_from_xyz_rpy

    if text is None:
        return None
    try:
        values = np.array([float(v) for v in text.replace(",", " ").split()])
    except ValueError:
        raise H2RError(f"--base-pose {text!r}: not a list of numbers") from None
    if not np.isfinite(values).all():
        raise H2RError(f"--base-pose {text!r}: every number must be finite (no nan or inf)")
    if len(values) == 6:
        return pose_from_xyz_rpy(values)
    if len(values) != 16:
        raise H2RError(f"--base-pose takes 6 numbers (x y z roll pitch yaw) or 16 (a 4x4), got {len(values)}")
    pose = values.reshape(4, 4)
    R = pose[:3, :3]
    if not np.allclose(pose[3], (0, 0, 0, 1)) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
            or np.linalg.det(R) <= 0:
        raise H2RError(f"--base-pose {text!r}: 16 numbers must be a rigid 4x4 transform (a rotation, a translation "
                       "and last row 0 0 0 1)")
    return pose


def base_poses(texts: list[str] | None) -> np.ndarray | None:
    """``--base-pose`` given once (4, 4) or once per arm (2, 4, 4); None when not given."""
    if not texts:
        return None
    if len(texts) > 2:
        raise H2RError(f"--base-pose is given {len(texts)} times; once for a one-arm robot, twice (right, then left) "
                       "for a two-arm one")
    poses = [base_pose(text) for text in texts]
    return poses[0] if len(poses) == 1 else np.stack(poses)


def pose_tuple(T_cam_base: np.ndarray | None) -> tuple | None:
    """`base_poses`'s array as the nested tuple ``h2r.pipeline.ConvertConfig.T_cam_base`` holds."""
    return None if T_cam_base is None else _nested(T_cam_base.tolist())


def _nested(values: list) -> tuple:
    return tuple(_nested(v) if isinstance(v, list) else v for v in values)


def arm_lines(report: dict) -> list[str]:
    """A two-arm retargeting report in lines: each arm's errors and limit violations, then the arms' gap."""
    lines = []
    for side in ("right", "left"):
        arm = report[side]
        lines.append(f"  {side} arm {report['arms'][side]}: wrist error {arm['wrist_pos_err_mm']['mean']:.1f} mm "
                     f"{arm['wrist_rot_err_deg']['mean']:.1f} deg, fingertip error "
                     f"{arm['fingertip_err_mm']['mean']:.1f} mm (mean), {arm['joint_limit_violations']} limit "
                     "violations")
    lines.append(f"  arms at least {report['arm_gap_mm']['min']:.0f} mm apart; solved in {report['solve_cpu_s']:.1f} s "
                 "CPU")
    return lines


def print_report(output: str, r: dict) -> None:
    """What a retargeting report (one arm's or two arms') says, in a few lines, then its warnings."""
    if "arm_gap_mm" in r:  # two arms
        print(f"wrote {output}: {r['frames']} frames, two arms ({r['robot']}), {r['solve_time_s']:.2f} s "
              f"({r['solver']})")
        print("\n".join(arm_lines(r)))
        warnings = [*r["warnings"], *(f"{side} arm: {w}" for side in ("right", "left") for w in r[side]["warnings"])]
    else:
        scale = r["hand_scale"]
        human = "" if r["fingertip_err_hand_pct"] is None else \
            f", {r['fingertip_err_hand_pct']['mean']:.1f}% of the hand"
        print(f"wrote {output}: {r['frames']} frames, hand scale {scale['value']:.2f} ({scale['source']}), "
              f"fingertip error {r['fingertip_err_mm']['mean']:.1f} mm mean "
              f"({r['fingertip_err_human_mm']['mean']:.1f} human mm{human}), {r['solve_time_s']:.2f} s ({r['solver']})")
        warnings = r["warnings"]
    grasp = r["grasp"]
    print(f"grasp: {grasp['why']}" + (f", {grasp['held_frames']} frames held" if grasp["enabled"] else ""))
    for warning in warnings:
        print(f"warning: {warning}")


def run(args: argparse.Namespace) -> int:
    from h2r.formats.bimanual_trajectory import save_any_trajectory
    from h2r.formats.hand_clip import load_hand_clip
    from h2r.io import check_writable
    from h2r.pipeline import ConvertConfig, hands_for_robot, load_any_robot, retarget_stage

    if args.preview and not args.preview.lower().endswith((".png", ".mp4")):
        raise H2RError(f"{args.preview}: preview must be a .png or .mp4 file")
    T_cam_base = base_poses(args.base_pose)
    for output in (args.output, args.report, args.preview):
        if output:
            check_writable(output)
    clip = load_hand_clip(args.clip)
    robot = load_any_robot(args.robot)
    cfg = ConvertConfig(robot=args.robot, mode=args.mode, T_cam_base=pose_tuple(T_cam_base), hand=args.hand,
                        hand_scale=args.hand_scale, grasp=args.grasp)
    trajectory, report = retarget_stage(clip, cfg, robot, args.clip)
    save_any_trajectory(args.output, trajectory, report, args.report)
    if args.preview:
        from h2r.retarget_preview import write_preview

        write_preview(args.preview, hands_for_robot(clip, robot, args.hand), trajectory, robot, args.hand_scale,
                      report)
    print_report(args.output, report)
    return 0
