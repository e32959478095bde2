"""The human-to-robot benchmark: simulated human clips with ground truth, converted and scored per robot.

    python benchmarks/human_to_robot.py [--work DIR] [--clips 20] [--size 128x224] [--robots a,b,c]
                                        [--model CKPT] [--quick]

Stages, each an `h2r` command (printed, recorded in the report, skipped when its output exists):
`h2r humansim` once per held-out seed (HELDOUT_SEEDS: used for nothing else, never trained on) ->
`h2r score` of all their clips per robot. Writes `docs/human_to_robot.md` (the tables, the commands, the
machine), `docs/human_to_robot/strip_<robot>.png` and `benchmarks/results/human_to_robot.json`.
`--quick`: 2 clips per seed at 48x80, 17 frames (a smoke test; writes into the work folder only).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

from h2r.io import save_json

REPO = Path(__file__).resolve().parent.parent
HELDOUT_SEEDS = (9101, 9102)  # humansim seeds of the held-out human clips: used for nothing else
ROBOTS = ("panda_inspire", "panda_allegro", "panda_gripper")
METHODS = ("model", "static", "composite", "blur", "overlay")
METRICS = (("psnr", "PSNR"), ("ssim", "SSIM"), ("object_psnr", "object PSNR"), ("robot_psnr", "robot PSNR"))


def h2r(args: list[str], output: Path, commands: list[str]) -> None:
    """Run ``h2r args`` unless ``output`` exists; record the command (paths relative to the repository)."""
    command = ("h2r " + shlex.join(args)).replace(f"{REPO}/", "")
    commands.append(command)
    if output.exists():
        print(f"done, skipped: {command}", flush=True)
        return
    print(command, flush=True)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    subprocess.run([sys.executable, "-m", "h2r", *args], check=True, env=env, cwd=REPO)


def cell(entry: dict | None, digits: int = 2) -> str:
    """A score entry ``{"mean", "ci95"}`` as text: the mean and its 95 % interval."""
    if not entry or entry.get("mean") is None:
        return "–"
    mean, interval = entry["mean"], entry.get("ci95")
    text = f"{mean:.{digits}f}"
    return text + (f" [{interval[0]:.{digits}f}, {interval[1]:.{digits}f}]" if interval and None not in interval
                   else "")


def digits_of(metric: str) -> int:
    return 3 if metric == "ssim" else 2


def robot_section(robot: str, result: dict, strip: Path, docs: Path) -> list[str]:
    summary = result["summary"]
    model = result.get("model")
    used = f"Model: `{model.replace(f'{REPO}/', '')}`." if model else "No model: baselines only."
    lines = [f"## {robot}", "", used, "", "| method | " + " | ".join(label for _, label in METRICS) + " | clips |",
             "|---|" + "---|" * (len(METRICS) + 1)]
    for method in METHODS:
        if method not in summary:
            continue
        row = summary[method]
        name = f"blur ({result['blur_px']:g} px)" if method == "blur" and "blur_px" in result else method
        lines.append(f"| {name} | " + " | ".join(cell(row.get(key), digits_of(key)) for key, _ in METRICS)
                     + f" | {row['clips']} |")
    replay = result["grasp_replay"]
    err = replay.get("object_final_err_m") or {}
    rate = replay.get("success_rate")
    lines += ["", f"Grasp replay (the trajectory in MuJoCo physics, objects free): success rate "
              f"{'–' if rate is None else f'{rate:.2f}'} over {replay['clips']} clips in which the hand moves an object"
              + (f"; moved objects end {err['mean'] * 100:.1f} cm (mean), {err['p95'] * 100:.1f} cm (p95) from where "
                 "the hand left them." if err.get("mean") is not None else "."), ""]
    differences = result.get("differences") or {}
    if differences:
        lines += ["Model minus each baseline (paired, per clip; mean and 95 % interval over clips):", "",
                  "| model minus | " + " | ".join(label for _, label in METRICS) + " |",
                  "|---|" + "---|" * len(METRICS)]
        for base in METHODS[1:]:
            lines.append(f"| {base} | " + " | ".join(cell(differences.get(f"model - {base}: {key}"), digits_of(key))
                                                    for key, _ in METRICS) + " |")
        lines.append("")
    if strip.exists():
        lines += [f"![{robot} strip]({strip.relative_to(docs).as_posix()})", ""]
    return lines


def report(results: dict[str, dict], commands: list[str], clips: int, size: str, wall_s: float, docs: Path,
           strips: dict[str, Path]) -> str:
    any_result = next(iter(results.values()))
    lines = [
        "# Human to robot: `h2r convert` against the robot doing exactly what the hand did", "",
        (f"Held-out simulated human clips: `h2r humansim` seeds {', '.join(map(str, HELDOUT_SEEDS))} ({clips} clips "
        f"each, {size}), used for nothing else. For each clip and robot, `h2r score` converts the clip as "
        "`h2r convert` does and renders its ground truth: the clip's scene in MuJoCo with the objects where the "
        "hand moved them and the robot at the retargeted trajectory in the hand's place, seen by the clip's camera. "
        "Methods: `model` the shipped world model (`checkpoints/default`) sampled as `convert` samples it; "
        "`static` the hand-free static context repeated; `composite` the rendered robot over it; `blur` the static "
        "frame blurred by the radius that scores best; `overlay` the editing approach of Phantom / Masquerade (hand "
        "removed frame by frame, objects as they move in the human video, the robot drawn over). `object PSNR` is "
        "over the pixels of the objects that move (ground-truth masks at frame t united with frame 0, robot "
        "excluded); `robot PSNR` over the ground-truth robot pixels. Means over clips; 95 % intervals resample "
         "clips."), "",
        (f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}; "
         f"whole run {wall_s / 60:.0f} min."), "",
    ]
    provenance = any_result.get("provenance") or {}
    if provenance:
        lines += [f"Code: {provenance.get('code', '?')}.", ""]
    for robot, result in results.items():
        lines += robot_section(robot, result, strips[robot], docs)
    lines += ["## Commands", "", "```bash", *commands, "```", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=REPO / "data" / "human_to_robot")
    parser.add_argument("--clips", type=int, default=20, help="clips per held-out seed")
    parser.add_argument("--size", default="128x224")
    parser.add_argument("--frames", type=int, default=81)
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--model", default=None, help="checkpoint (default: the shipped one)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if args.quick:
        args.clips, args.size, args.frames = 2, "48x80", 17
    work = args.work / ("quick" if args.quick else "full")
    docs = work / "docs" if args.quick else REPO / "docs"
    strip_dir = docs / "human_to_robot"
    strip_dir.mkdir(parents=True, exist_ok=True)
    start, commands = time.perf_counter(), []
    clip_dirs = []
    for seed in HELDOUT_SEEDS:
        clip_dir = work / f"heldout_s{seed}"
        h2r(["humansim", "-o", str(clip_dir), "--clips", str(args.clips), "--seed", str(seed), "--size", args.size,
             "--frames", str(args.frames), "--workers", str(args.workers)], clip_dir / "summary.json", commands)
        clip_dirs.append(str(clip_dir))
    results, strips = {}, {}
    for robot in args.robots.split(","):  # the report is rewritten after each robot, so a long run shows progress
        out, strips[robot] = work / f"score_{robot}.json", strip_dir / f"strip_{robot}.png"
        model = ["--model", args.model] if args.model else []
        h2r(["score", *clip_dirs, "--robot", robot, *model, "-o", str(out), "--strip", str(strips[robot]),
             "--workers", str(args.workers)], out, commands)
        results[robot] = json.loads(out.read_text())
        text = report(results, commands, args.clips, args.size, time.perf_counter() - start, docs, strips)
        (docs / "human_to_robot.md").write_text(text)
        if not args.quick:
            save_json(REPO / "benchmarks" / "results" / "human_to_robot.json",
                      {"seeds": HELDOUT_SEEDS, "size": args.size, "frames": args.frames, "commands": commands,
                       "results": {r: {k: v for k, v in res.items() if k != "clips"} for r, res in results.items()}})
        print(f"wrote {docs / 'human_to_robot.md'} ({', '.join(results)})", flush=True)


if __name__ == "__main__":
    main()
