"""h2r's retargeter vs dex-retargeting (its vector and DexPilot optimizers), in two parts.

**Solver accuracy** (``--part solver``): h2r's per-frame retargeter (Panda arm + Allegro hand together) vs
dex-retargeting's ``VectorOptimizer`` (Allegro hand alone) on the same hand-only targets: wrist → fingertip
vectors of a noisy human-like clip (81 frames at 16 fps, made from a smooth Panda + Allegro motion, 5 mm keypoint
noise, Allegro scale 1.6), in the Allegro palm frame. Printed: median CPU time per frame and the mean fingertip
residual, with the ratios h2r / dex. Results: the top-level keys of ``results/vs_dex_retargeting.json``.

**Human motion** (``--part human``): simulated human clips (``h2r humansim``, a kinematic human hand grasping
objects; not made from any robot) retargeted onto ``panda_allegro`` and ``panda_inspire``. h2r runs as ``h2r
convert`` does (``retarget_clip``: placement, automatic hand scale, trajectory mode, velocity limits); dex-retargeting
gets the same scaled fingertip targets h2r tracks (each clip's wrist → fingertip vectors at h2r's scale, moved to
the hand URDF's root link) and runs per frame, warm-started, no low-pass filter, joint limits on, velocity limits
unknown to it. Metrics per clip (docs/retargeting_human_motion.md defines them): fingertip error (mm, palm frame,
against the scaled targets), Pearson r of thumb–index pinch distance and of hand aperture between robot and human,
closing-onset lag (frames), share of hand joint steps beyond the velocity limit; dex's output is also scored
through a rate limiter at the hand's velocity limits (what the hand would execute). Results: the ``human_motion``
key; ``--diagnostics`` adds h2r without velocity limits and without intermediate targets (``human_motion_diagnostics``).

dex-retargeting lives in its own environment (it imports torch), which sees this repository's venv (torch, pin)
and source through a .pth file:

    python3 -m venv /work/venv-dex     # or benchmarks/.venv-dex (git-ignored)
    echo "$PWD/.venv/lib/python3.11/site-packages" > /work/venv-dex/lib/python3.11/site-packages/main.pth
    echo "import cmeel_pth" >> /work/venv-dex/lib/python3.11/site-packages/main.pth
    echo "$PWD" >> /work/venv-dex/lib/python3.11/site-packages/main.pth
    /work/venv-dex/bin/pip install dex-retargeting     # 0.5.0 measured
    h2r humansim -o data/retarget_human/s2201 --clips 24 --seed 2201 --size 64x112 --tasks grasp_lift pick_place
    OMP_NUM_THREADS=1 /work/venv-dex/bin/python benchmarks/vs_dex_retargeting.py --part human \
        --clips data/retarget_human/s2201

Each part rewrites only its own keys of the results file.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import torch  # noqa: E402

from h2r.formats.hand_clip import load_hand_clip  # noqa: E402
from h2r.formats.scene_truth import SceneTruth, load_scene_truth  # noqa: E402
from h2r.io import load_json, save_json  # noqa: E402
from h2r.robots import Robot, load_robot  # noqa: E402
from h2r.robots.erd import erd_path  # noqa: E402
from h2r.robots.inspire import ROOT_LINK as INSPIRE_ROOT  # noqa: E402
from h2r.robots.inspire import inspire_urdf  # noqa: E402
from h2r.stages.retargeting import (  # noqa: E402
    default_config,
    keypoints_in_first_camera,
    retarget_clip,
    retarget_spec,
    retargeter_for,
)
from retarget.hand_frame import WRIST, palm_poses  # noqa: E402
from retarget.placement import pose_from_xyz_rpy  # noqa: E402
from retarget.retargeter import Retargeter  # noqa: E402
from retarget.spec import THUMB_TIP  # noqa: E402
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion  # noqa: E402
from retarget.targets import hand_targets  # noqa: E402

torch.set_num_threads(1)
SPEED_FRACTION = 0.4  # of the velocity limits
FPS, FRAMES, NOISE_M, SEEDS = 16.0, 81, 0.005, (0, 1, 2)
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])
ALLEGRO_URDF = "allegro_hand_description/urdf/allegro_right_hand.urdf"
RESULTS = Path(__file__).parent / "results" / "vs_dex_retargeting.json"
HUMAN_ROBOTS = ("panda_allegro", "panda_inspire")
INDEX_TIP = 8
ONSET_SHARE = 0.25  # closing starts where the aperture has fallen this share of the way from its peak to its minimum
MIN_CLOSING = 0.1  # a hand closes when its aperture falls by at least this share of its peak
ONSET_SLACK = 16  # frames after the lift (human) or the human's most closed frame (robot) searched for the minimum
MOVED_M = 0.001  # an object has moved (the hand lifts it) once it is this far from where it stood
BOOTSTRAP = 2000
DEX_METHODS = {"dex vector": "vector", "dex DexPilot": "dexpilot"}
# dex's output is also scored through a rate limiter at the hand's velocity limits (what the hand would execute);
# diagnostics (--diagnostics): h2r without one of its constraints or terms
H2R_VARIANTS = {"h2r, no velocity limits": {"velocity_limits": False}, "h2r, no intermediate targets": {"intermediate": 0.0}}
RATE_LIMITED = " rate-limited"
LOWER_IS_BETTER = {"fingertip_mm": True, "pinch_r": False, "aperture_r": False, "onset_abs_lag_frames": True,
                   "velocity_violation_share": True}


def tips_in_root(model: pin.Model, q: np.ndarray, root: str, tips: tuple[str, ...]) -> np.ndarray:
    """(F, 3) fingertip positions in the ``root`` frame."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    T_root = data.oMf[model.getFrameId(root)]
    return np.array([T_root.actInv(data.oMf[model.getFrameId(f)]).translation for f in tips])


def solver_accuracy() -> dict:
    """Part 1: clips made from the robot's own kinematics (the solver's accuracy)."""
    from dex_retargeting.optimizer import VectorOptimizer
    from dex_retargeting.robot_wrapper import RobotWrapper

    robot = load_robot("panda_allegro")
    spec = retarget_spec(robot)
    ours = Retargeter(robot.model, spec, default_config(robot))
    hand = robot.hand_joints
    tips = spec.fingertip_frames
    nf = len(tips)
    T_root_palm = np.linalg.inv(robot.frame_pose(np.zeros(robot.nq), "palm_link")) @ robot.frame_pose(
        np.zeros(robot.nq), robot.ee_frame)
    dex_robot = RobotWrapper(str(erd_path(ALLEGRO_URDF)))
    dex = VectorOptimizer(dex_robot, list(dex_robot.dof_joint_names), ["palm_link"] * nf, list(tips),
                          np.array([[0] * nf, list(range(nf))]), scaling=1.0)
    dex_index = [dex_robot.dof_joint_names.index(n) for n in hand]  # h2r hand order -> dex order
    rows = []
    for seed in SEEDS:
        q_true = smooth_joint_motion(spec, FRAMES, FPS, seed, SPEED_FRACTION)
        keypoints = keypoints_from_robot(ours.kin, spec, q_true, T_CAM_BASE, "right", scale=spec.hand_scale)
        keypoints += np.random.default_rng(100 + seed).normal(0, NOISE_M, keypoints.shape)
        T_cam_palm, valid = palm_poses(keypoints, "right")
        targets = hand_targets(keypoints, T_cam_palm, valid, T_CAM_BASE, spec, ours.config, spec.hand_scale)
        # Targets in the Allegro root frame: the same scaled vectors, moved to dex's origin link.
        target_root = targets.vectors_palm[:, :nf] @ T_root_palm[:3, :3].T + T_root_palm[:3, 3]  # (T, F, 3)
        params = ours.objective.params(targets)
        q = q_true[0].copy()
        last_dex = q_true[0, len(spec.arm_joints):][np.argsort(dex_index)]
        ours_s, dex_s, ours_err, dex_err = [], [], [], []
        for t in range(1, FRAMES):
            start = time.process_time()
            q = ours.per_frame.step(q, params[:, t], spec.v_max / FPS, ours.config.previous,
                                    ours.config.max_iterations, ours.config.tolerance)
            ours_s.append(time.process_time() - start)
            start = time.process_time()
            last_dex = dex.retarget(target_root[t].astype(np.float32), fixed_qpos=np.array([]), last_qpos=last_dex)
            dex_s.append(time.process_time() - start)
            ours_tips = tips_in_root(robot.model, q, "palm_link", tips)
            dex_tips = tips_in_root(dex_robot.model, last_dex, "palm_link", tips)
            ours_err.append(np.linalg.norm(ours_tips - target_root[t], axis=1).mean())
            dex_err.append(np.linalg.norm(dex_tips - target_root[t], axis=1).mean())
        rows.append({"seed": seed, "h2r_ms": 1e3 * float(np.median(ours_s)), "dex_ms": 1e3 * float(np.median(dex_s)),
                     "h2r_fingertip_mm": 1e3 * float(np.mean(ours_err)),
                     "dex_fingertip_mm": 1e3 * float(np.mean(dex_err))})
    summary = {key: float(np.mean([r[key] for r in rows])) for key in rows[0] if key != "seed"}
    summary.update(speed_ratio_h2r_over_dex=summary["h2r_ms"] / summary["dex_ms"],
                   residual_ratio_h2r_over_dex=summary["h2r_fingertip_mm"] / summary["dex_fingertip_mm"],
                   h2r_solves="Panda arm (wrist pose) + Allegro hand", dex_solves="Allegro hand only",
                   frames=FRAMES, noise_m=NOISE_M, rows=rows)
    print(f"{'':28s} {'h2r (arm+hand)':>15s} {'dex (hand)':>12s} {'h2r/dex':>8s}")
    print(f"{'per-frame CPU ms (median)':28s} {summary['h2r_ms']:15.3f} {summary['dex_ms']:12.3f} "
          f"{summary['speed_ratio_h2r_over_dex']:8.2f}")
    print(f"{'fingertip residual mm':28s} {summary['h2r_fingertip_mm']:15.2f} {summary['dex_fingertip_mm']:12.2f} "
          f"{summary['residual_ratio_h2r_over_dex']:8.2f}")
    return summary


# ------------------------------------------------------------------------------------------ human motion

def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two (T,) signals (metres); 0 when either stays within a nanometre of constant (a
    robot that never moves follows nothing)."""
    if a.std() < 1e-9 or b.std() < 1e-9:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def closing_onset(aperture: np.ndarray, peak_until: int, min_until: int) -> tuple[int, int, float] | None:
    """``(onset, t_min, drop)`` of the hand's closing: from the aperture's peak (its largest value up to frame
    ``peak_until``, the first if tied) to its minimum after it (up to ``min_until``), falling ``drop``; the onset
    is the first frame at which it has fallen ``ONSET_SHARE`` of the drop. None if it never falls."""
    t_peak = int(np.argmax(aperture[:peak_until + 1]))
    t_min = t_peak + int(np.argmin(aperture[t_peak:min_until + 1]))
    drop = float(aperture[t_peak] - aperture[t_min])
    if drop <= 0:
        return None
    return t_peak + int(np.argmax(aperture[t_peak:] <= aperture[t_peak] - ONSET_SHARE * drop)), t_min, drop


def onset_lag(robot_aperture: np.ndarray, human_aperture: np.ndarray, lift: int | None) -> tuple[bool, int | None]:
    """``(human_closes, lag)``: whether the human hand closes on the object (its aperture falls at least
    ``MIN_CLOSING`` of its peak, the peak searched up to the frame ``lift`` where an object first moves, the
    minimum up to ``ONSET_SLACK`` frames later; the whole clip without ``lift``) and then the robot's closing onset
    minus the human's, in frames (positive: the robot is late); the robot's peak is searched up to the human's most
    closed frame, its minimum up to ``ONSET_SLACK`` frames later. ``lag`` is None when the human does not close, or
    the robot does not (by the same share of its own peak)."""
    last = len(human_aperture) - 1
    human = closing_onset(human_aperture, last if lift is None else lift,
                          last if lift is None else min(last, lift + ONSET_SLACK))
    if human is None or human[2] < MIN_CLOSING * human_aperture.max():
        return False, None
    robot = closing_onset(robot_aperture, human[1], min(last, human[1] + ONSET_SLACK))
    if robot is None or robot[2] < MIN_CLOSING * robot_aperture.max():
        return True, None
    return True, robot[0] - human[0]


def first_object_motion(truth: SceneTruth) -> int | None:
    """The first frame at which an object of the clip's scene has moved ``MOVED_M`` from its frame-0 position."""
    shift = np.linalg.norm(truth.T_world_object[:, :, :3, 3] - truth.T_world_object[:1, :, :3, 3], axis=2).max(axis=1)
    moved = np.flatnonzero(shift > MOVED_M)
    return int(moved[0]) if len(moved) else None


def hand_signals(tips_palm: np.ndarray, thumb: int, index: int) -> tuple[np.ndarray, np.ndarray]:
    """``(pinch_m, aperture_m)`` (T,) of fingertips ``(T, F, 3)``: the thumb–index tip distance and the mean
    distance of the other fingertips from the thumb tip."""
    gaps = np.linalg.norm(np.delete(tips_palm, thumb, axis=1) - tips_palm[:, [thumb]], axis=2)  # (T, F - 1)
    return np.linalg.norm(tips_palm[:, index] - tips_palm[:, thumb], axis=1), gaps.mean(axis=1)


def clip_metrics(tips_palm: np.ndarray, target_palm: np.ndarray, human_pinch: np.ndarray,
                 human_aperture: np.ndarray, lift: int | None, q_hand: np.ndarray, v_max: np.ndarray, fps: float,
                 thumb: int, index: int) -> dict:
    """One method's metrics on one clip's frames: robot tips and their scaled targets ``(T, F, 3)``, the human's
    pinch and aperture ``(T,)``, the frame the object is lifted, the robot's hand joints ``(T, n)`` and their
    velocity limits ``(n,)``."""
    pinch, aperture = hand_signals(tips_palm, thumb, index)
    closes, lag = onset_lag(aperture, human_aperture, lift)
    speed = np.abs(np.diff(q_hand, axis=0)) * fps
    return {"fingertip_mm": 1e3 * float(np.linalg.norm(tips_palm - target_palm, axis=2).mean()),
            "pinch_r": pearson(pinch, human_pinch), "aperture_r": pearson(aperture, human_aperture),
            "human_closes": closes, "onset_lag_frames": lag, "onset_abs_lag_frames": None if lag is None else abs(lag),
            "velocity_violation_share": float((speed > v_max * (1 + 1e-6) + 1e-9).mean()) if len(speed) else 0.0}


def palm_tips(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``(T, F, 3)`` the robot's fingertips in its ee (palm) frame, for ``q (T, nq)``."""
    return np.array([tips_in_root(robot.model, qt, robot.ee_frame, robot.fingertip_frames) for qt in q])


def dex_hand(robot: Robot) -> tuple[str, str]:
    """``(URDF path, root link)`` of the robot's hand alone, as dex-retargeting loads it."""
    if robot.hand == "allegro_right":
        return str(erd_path(ALLEGRO_URDF)), "palm_link"
    if robot.hand.startswith("inspire_"):
        return str(inspire_urdf(robot.side)), INSPIRE_ROOT
    raise ValueError(f"no hand-only URDF for dex-retargeting known for {robot.name}")


def dex_retarget(robot: Robot, kind: str, target_root: np.ndarray, scale: float, q_arm: np.ndarray
                 ) -> tuple[np.ndarray, float]:
    """``(q (T, nq), CPU s)``: dex-retargeting's ``kind`` optimizer (``vector`` or ``dexpilot``) on the fingertip
    targets ``(T, F, 3)`` in the hand's root frame, given as human vectors (divided by ``scale``) with
    ``scaling_factor=scale`` so that DexPilot's pinch thresholds see the human's distances; the arm joints are
    ``q_arm (T, n_arm)`` (not retargeted)."""
    from dex_retargeting.retargeting_config import RetargetingConfig

    urdf, root = dex_hand(robot)
    keypoints = robot.fingertip_keypoints
    if keypoints != tuple(4 * (i + 1) for i in range(len(keypoints))):
        raise ValueError("DexPilot's default human indices expect the fingertips thumb, index, middle, ... in order")
    common = {"urdf_path": urdf, "target_joint_names": list(robot.hand_joints), "scaling_factor": scale,
              "low_pass_alpha": -1.0}
    if kind == "vector":
        config = RetargetingConfig(type="vector", target_origin_link_names=[root] * len(keypoints),
                                   target_task_link_names=list(robot.fingertip_frames),
                                   target_link_human_indices=np.array([[WRIST] * len(keypoints), keypoints]),
                                   **common)
    else:
        config = RetargetingConfig(type="dexpilot", wrist_link_name=root,
                                   finger_tip_link_names=list(robot.fingertip_frames), **common)
    retargeting = config.build()
    indices = retargeting.optimizer.target_link_human_indices  # (2, V) into the 21 human keypoints
    names = retargeting.optimizer.robot.dof_joint_names
    columns = [names.index(n) for n in robot.hand_joints]
    human = np.zeros((len(target_root), 21, 3))  # the dex root link's origin stands for the wrist
    human[:, list(keypoints)] = target_root / scale
    q = np.zeros((len(target_root), robot.nq))
    start = time.process_time()
    for t in range(len(target_root)):
        q[t, len(robot.arm_joints):] = retargeting.retarget(human[t, indices[1]] - human[t, indices[0]])[columns]
    seconds = time.process_time() - start
    q[:, :len(robot.arm_joints)] = q_arm
    return q, seconds


def rate_limited(q: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``q (T, n)`` followed by a rate limiter: each frame moves at most ``step (n,)`` toward its target."""
    out = q.copy()
    for t in range(1, len(q)):
        out[t] = out[t - 1] + np.clip(q[t] - out[t - 1], -step, step)
    return out


def human_motion_clip(robot: Robot, path: Path, diagnostics: bool) -> dict:
    """Every method's metrics on one simulated human clip (with ``diagnostics``, the variants too)."""
    clip = load_hand_clip(path)
    lift = first_object_motion(load_scene_truth(path, clip))
    start = time.process_time()
    _, result = retarget_clip(clip, robot.name, robot=robot)
    h2r_s = time.process_time() - start
    retargeter = retargeter_for(robot.name)
    hand = retargeter.observe(keypoints_in_first_camera(clip), clip.fps, clip.side)
    targets, _ = retargeter.targets(hand, result.T_cam_base)
    scale, F = hand.scale.value, len(robot.fingertip_frames)
    v = targets.valid
    if not v.all():
        raise ValueError(f"{path.name}: {int((~v).sum())} frames without a hand; simulated clips show it throughout")
    fingertips = list(robot.fingertip_keypoints)
    thumb, index = fingertips.index(THUMB_TIP), fingertips.index(INDEX_TIP)
    human_palm = np.einsum("tji,tfj->tfi", hand.T_cam_palm[:, :3, :3],
                           hand.keypoints[:, fingertips] - hand.keypoints[:, [WRIST]])  # unscaled
    human_pinch, human_aperture = hand_signals(human_palm, thumb, index)
    T_root_palm = np.linalg.inv(robot.frame_pose(np.zeros(robot.nq), dex_hand(robot)[1])) @ robot.frame_pose(
        np.zeros(robot.nq), robot.ee_frame)
    target_palm = targets.vectors_palm[:, :F]
    target_root = target_palm @ T_root_palm[:3, :3].T + T_root_palm[:3, 3]
    hand_slice = slice(len(robot.arm_joints), robot.nq)
    runs = {"h2r": (result.q, h2r_s)}
    for method, overrides in H2R_VARIANTS.items() if diagnostics else ():
        start = time.process_time()
        q = retarget_clip(clip, robot.name, config=default_config(robot, **overrides), robot=robot)[1].q
        runs[method] = q, time.process_time() - start
    for method, kind in DEX_METHODS.items():
        q, seconds = dex_retarget(robot, kind, target_root, scale, result.q[:, :len(robot.arm_joints)])
        runs[method] = q, seconds
    for method in DEX_METHODS:
        q = runs[method][0].copy()
        q[:, hand_slice] = rate_limited(q[:, hand_slice], robot.v_max[hand_slice] / clip.fps)
        runs[method + RATE_LIMITED] = q, runs[method][1]
    row = {"clip": path.name, "side": clip.side, "text": clip.text, "hand_scale": scale, "lift_frame": lift}
    for method, (q, seconds) in runs.items():
        row[method] = {**clip_metrics(palm_tips(robot, q), target_palm, human_pinch, human_aperture, lift,
                                      q[:, hand_slice], robot.v_max[hand_slice], clip.fps, thumb, index),
                       "cpu_ms_per_frame": 1e3 * seconds / len(q)}
    return row


def paired_interval(differences: np.ndarray) -> list[float]:
    """95 % bootstrap interval (over clips) of the mean of per-clip differences."""
    rng = np.random.default_rng(0)
    means = differences[rng.integers(0, len(differences), (BOOTSTRAP, len(differences)))].mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def summarise(rows: list[dict]) -> dict:
    """Per method, the mean of each metric over clips (the lag over clips where the human closes and the robot
    does too), and h2r minus each dex method, paired over the same clips, with a 95 % interval."""
    methods = list(rows[0])[list(rows[0]).index("h2r"):]
    out: dict = {}
    for method in methods:
        lags = [r[method]["onset_lag_frames"] for r in rows if r[method]["onset_lag_frames"] is not None]
        out[method] = {key: float(np.mean([r[method][key] for r in rows]))
                       for key in ("fingertip_mm", "pinch_r", "aperture_r", "velocity_violation_share",
                                   "cpu_ms_per_frame")}
        out[method].update(onset_lag_frames=float(np.mean(lags)) if lags else None,
                           onset_abs_lag_frames=float(np.mean(np.abs(lags))) if lags else None,
                           closings=sum(r["h2r"]["human_closes"] for r in rows),
                           closings_missed=sum(r[method]["human_closes"] and r[method]["onset_lag_frames"] is None
                                               for r in rows))
    for method in methods[1:]:
        paired = {}
        for key, lower in LOWER_IS_BETTER.items():
            both = [(r["h2r"][key], r[method][key]) for r in rows
                    if r["h2r"][key] is not None and r[method][key] is not None]
            diff = np.array([a - b for a, b in both], dtype=float)
            interval = paired_interval(diff) if len(diff) else [float("nan")] * 2
            worse = interval[0] > 0 if lower else interval[1] < 0  # h2r worse beyond the interval
            paired[key] = {"h2r_minus_dex": float(diff.mean()) if len(diff) else None, "ci95": interval,
                           "clips": len(diff), "h2r_worse": bool(worse)}
        out[f"h2r vs {method}"] = paired
    return out


def markdown_table(summary: dict, methods: list[str], against: list[str]) -> str:
    """A table of the doc: one row per metric, a column per method (means over clips), then h2r minus each of
    ``against``, paired over clips, with its 95 % interval."""
    fmt = {"fingertip_mm": ("fingertip error (mm)", "{:.2f}"), "pinch_r": ("pinch r", "{:.4f}"),
           "aperture_r": ("aperture r", "{:.4f}"), "onset_lag_frames": ("closing-onset lag (frames)", "{:+.2f}"),
           "onset_abs_lag_frames": ("closing-onset lag, absolute (frames)", "{:.2f}"),
           "velocity_violation_share": ("hand joint steps over the velocity limit", "{:.1%}"),
           "cpu_ms_per_frame": ("CPU ms per frame", "{:.1f}")}
    lines = ["| | " + " | ".join(methods) + "".join(f" | h2r − {m} [95 % CI]" for m in against) + " |",
             "|---|" + "---:|" * (len(methods) + len(against))]
    for key, (label, spec) in fmt.items():
        cells = ["–" if summary[m][key] is None else spec.format(summary[m][key]) for m in methods]
        for method in against:
            paired = summary[f"h2r vs {method}"].get(key)
            cells.append("" if paired is None or paired["h2r_minus_dex"] is None else
                         f"{paired['h2r_minus_dex']:+.3g} [{paired['ci95'][0]:+.3g}, {paired['ci95'][1]:+.3g}]")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    missed = ", ".join(f"{m} {summary[m]['closings_missed']}" for m in methods)
    lines.append(f"\n{summary['h2r']['closings']} clips where the human closes; closings missed: {missed}.")
    return "\n".join(lines)


def human_motion(clip_dir: Path, max_clips: int | None, robots: tuple[str, ...], diagnostics: bool) -> dict:
    """Part 2: the simulated human clips of ``clip_dir`` through every method, on every robot."""
    paths = sorted(clip_dir.glob("clip_*.npz"))[:max_clips]
    if not paths:
        raise SystemExit(f"no clip_*.npz in {clip_dir}; make them with `h2r humansim -o {clip_dir} ...`")
    out: dict = {"clips": str(clip_dir), "num_clips": len(paths), "robots": {}}
    for name in robots:
        robot = load_robot(name)
        rows = []
        for i, path in enumerate(paths):
            rows.append(human_motion_clip(robot, path, diagnostics))
            print(f"{name} {i + 1}/{len(paths)} {path.name}: " + ", ".join(
                f"{m} {rows[-1][m]['fingertip_mm']:.1f} mm" for m in ("h2r", *DEX_METHODS)), flush=True)
        summary = summarise(rows)
        print(f"\n{name}\n" + markdown_table(summary, ["h2r", *DEX_METHODS], list(DEX_METHODS)), flush=True)
        limited = [m + RATE_LIMITED for m in DEX_METHODS]
        print(markdown_table(summary, ["h2r", *(H2R_VARIANTS if diagnostics else ()), *limited], limited) + "\n",
              flush=True)
        out["robots"][name] = {**summary, "rows": rows}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--part", choices=("solver", "human", "all"), default="all")
    parser.add_argument("--clips", type=Path, help="a folder of `h2r humansim` clips (the human part)")
    parser.add_argument("--max-clips", type=int, help="only the first N clips")
    parser.add_argument("--robots", nargs="+", default=HUMAN_ROBOTS)
    parser.add_argument("--diagnostics", action="store_true",
                        help="human part: also h2r without velocity limits and without intermediate targets "
                             "(written to human_motion_diagnostics)")
    args = parser.parse_args()
    if args.part != "solver" and args.clips is None:
        parser.error("the human part needs --clips DIR (an `h2r humansim` output folder)")
    results = load_json(RESULTS) if RESULTS.is_file() else {}
    if args.part in ("solver", "all"):
        results = {**solver_accuracy(), **{k: v for k, v in results.items() if k.startswith("human_motion")}}
    if args.part in ("human", "all"):
        key = "human_motion_diagnostics" if args.diagnostics else "human_motion"
        results[key] = human_motion(args.clips, args.max_clips, tuple(args.robots), args.diagnostics)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    save_json(RESULTS, results)


if __name__ == "__main__":
    main()
