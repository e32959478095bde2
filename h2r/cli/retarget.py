"""``h2r retarget``: a hand clip to a robot joint trajectory (and its report)."""

from __future__ import annotations

import argparse

import numpy as np

from h2r.errors import H2RError

MODES = ("trajectory", "per-frame")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("retarget", help="retarget a hand clip to a robot joint trajectory",
                              description="Solve arm + hand joints that follow the clip's wrist pose and fingers "
                                          "(CasADi/IPOPT), within joint and velocity limits.")
    p.add_argument("clip", help="hand clip .npz (keypoints, fps, camera, side)")
    p.add_argument("--robot", default="panda_inspire", help="robot name (see `h2r robots`) or robot .yaml file")
    p.add_argument("-o", "--output", required=True, help="output trajectory .npz")
    p.add_argument("--report", help="report .json (default: beside the output, TRAJ.report.json)")
    p.add_argument("--mode", choices=MODES, default="trajectory",
                   help="trajectory: whole-clip optimisation (default); per-frame: fast, warm-started frame by frame")
    p.add_argument("--base-pose", metavar="V,V,...",
                   help="robot base in the camera frame, comma-separated: x,y,z,roll,pitch,yaw (m, rad) or the 16 "
                        "numbers of a 4x4 (row-major); default: placed automatically so the wrist path is reachable "
                        "(write --base-pose=-0.1,... when the first number is negative)")
    add_hand_scale_option(p)
    p.add_argument("--hand", choices=("right", "left"),
                   help="of a two-hand clip, the hand a one-arm robot follows")
    add_grasp_option(p)
    p.add_argument("--preview", help="also write a .png (a grid of frames zoomed on the hand) or .mp4 preview of the fit")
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
                        "human clip's scene); off by default: the terms still pull the wrist tens of mm off the hand")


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


def hand_for_robot(clip, robot: str, hand: str | None, source: str):
    """The clip's hand that the one-arm ``robot`` follows (``--hand`` picks one of two); a one-line error for a
    clip and robot with different numbers of hands (``h2r.pipeline.hands_for_robot``), and for two arms, which
    only ``h2r convert`` retargets."""
    from h2r.pipeline import hands_for_robot, load_any_robot

    clip = hands_for_robot(clip, load_any_robot(robot), hand, source)
    if clip.is_bimanual:
        raise H2RError(f"{source}: two-arm retargeting is not in `h2r retarget` yet; use `h2r convert {source} "
                       f"--robot {robot}`, or pass --hand right or --hand left with a one-arm robot")
    return clip


def run(args: argparse.Namespace) -> int:
    from h2r.formats.hand_clip import load_hand_clip
    from h2r.formats.trajectory import save_trajectory
    from h2r.io import check_writable
    from h2r.robots import load_robot
    from h2r.stages.retargeting import default_config, grasp_truth, retarget_clip

    if args.preview and not args.preview.lower().endswith((".png", ".mp4")):
        raise H2RError(f"{args.preview}: preview must be a .png or .mp4 file")
    T_cam_base = base_pose(args.base_pose)
    for output in (args.output, args.report, args.preview):
        if output:
            check_writable(output)
    clip = hand_for_robot(load_hand_clip(args.clip), args.robot, args.hand, args.clip)
    truth, why_off = grasp_truth(args.clip, clip, args.grasp)
    robot = load_robot(args.robot)
    config = None if args.hand_scale is None else default_config(robot, hand_scale=args.hand_scale)
    trajectory, result = retarget_clip(clip, args.robot, mode=args.mode, T_cam_base=T_cam_base, config=config,
                                       truth=truth, robot=robot, why_off=why_off)
    save_trajectory(args.output, trajectory, result.report, args.report)
    if args.preview:
        from h2r.retarget_preview import write_preview

        write_preview(args.preview, clip, trajectory, robot, hand_scale=args.hand_scale, result=result)
    r = result.report
    scale = r["hand_scale"]
    human = "" if r["fingertip_err_hand_pct"] is None else f", {r['fingertip_err_hand_pct']['mean']:.1f}% of the hand"
    print(f"wrote {args.output}: {r['frames']} frames, hand scale {scale['value']:.2f} ({scale['source']}), fingertip "
          f"error {r['fingertip_err_mm']['mean']:.1f} mm mean ({r['fingertip_err_human_mm']['mean']:.1f} human mm"
          f"{human}), {r['solve_time_s']:.2f} s ({r['solver']})")
    grasp = r["grasp"]
    print(f"grasp: {grasp['why']}" + (f", {grasp['held_frames']} frames held" if grasp["enabled"] else ""))
    for warning in r["warnings"]:
        print(f"warning: {warning}")
    return 0
