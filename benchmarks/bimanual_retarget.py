"""Two-arm retargeting on simulated two-hand clips: both wrists' errors, joint-limit violations, the arms' least gap
and the solve's CPU time per clip, as ``h2r convert CLIP --robot bimanual_panda_inspire`` retargets them.

Make the clips first (``h2r humansim -o DIR --clips 6 --seed 7 --tasks bimanual_lift``), then::

    python benchmarks/bimanual_retarget.py DIR [--robot bimanual_panda_inspire] [-o RESULTS.json]

Writes ``benchmarks/results/bimanual_retarget.json`` (``--tasks handover`` clips:
``bimanual_retarget_handover.json``).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from h2r.formats.hand_clip import load_hand_clip
from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.robots.bimanual import SIDES, load_bimanual

RESULTS = Path(__file__).parent / "results" / "bimanual_retarget.json"


def clip_row(name: str, report: dict) -> dict:
    """One clip's figures (per arm: max wrist errors, limit violations)."""
    return {"clip": name, "frames": report["frames"], "solve_cpu_s": report["solve_cpu_s"],
            "arm_gap_min_mm": report["arm_gap_mm"]["min"], "frames_below_min_gap": report["frames_below_min_gap"],
            "ipopt": report["ipopt"] and report["ipopt"]["status"],
            **{side: {"wrist_pos_err_max_mm": report[side]["wrist_pos_err_mm"]["max"],
                      "wrist_rot_err_max_deg": report[side]["wrist_rot_err_deg"]["max"],
                      "joint_limit_violations": report[side]["joint_limit_violations"],
                      "velocity_limit_violations": report[side]["velocity_limit_violations"],
                      "fingertip_err_mean_mm": report[side]["fingertip_err_mm"]["mean"]} for side in SIDES}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", type=Path, help="folder of two-hand clips (h2r humansim --tasks bimanual_lift)")
    parser.add_argument("--robot", default="bimanual_panda_inspire")
    parser.add_argument("-o", "--output", type=Path, default=RESULTS, help=f"results JSON (default {RESULTS})")
    args = parser.parse_args()
    pair = load_bimanual(args.robot)
    rows = []
    for path in sorted(args.clips.glob("clip_*.npz")):
        _, report = retarget_stage(load_hand_clip(path), ConvertConfig(robot=args.robot), pair)
        rows.append(clip_row(path.name, report))
        r = rows[-1]
        print(f"{path.name}: wrists {r['right']['wrist_pos_err_max_mm']:.2f} / {r['left']['wrist_pos_err_max_mm']:.2f} "
              f"mm, {r['right']['wrist_rot_err_max_deg']:.2f} / {r['left']['wrist_rot_err_max_deg']:.2f} deg (max, "
              f"right / left), arms >= {r['arm_gap_min_mm']:.0f} mm apart, {r['solve_cpu_s']:.2f} s CPU", flush=True)
    worst = {"wrist_pos_err_max_mm": max(r[s]["wrist_pos_err_max_mm"] for r in rows for s in SIDES),
             "wrist_rot_err_max_deg": max(r[s]["wrist_rot_err_max_deg"] for r in rows for s in SIDES),
             "joint_limit_violations": sum(r[s]["joint_limit_violations"] for r in rows for s in SIDES),
             "arm_gap_min_mm": min(r["arm_gap_min_mm"] for r in rows),
             "solve_cpu_s_max": max(r["solve_cpu_s"] for r in rows)}
    print("worst:", json.dumps(worst))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps({"robot": args.robot, "clips_dir": str(args.clips), "clips": rows,
                                   "worst": worst}, indent=2) + "\n")


if __name__ == "__main__":
    main()
