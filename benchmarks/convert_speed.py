"""Benchmark: `h2r convert` on the shipped example clip, streams only and with the default model.

Times the command a user runs (`h2r convert ... -o OUT`, a fresh process: imports included, on-disk robot
caches warm), and the pipeline in-process (imports and caches warm after a first untimed run) with wall
and CPU seconds per stage; writes benchmarks/results/convert_speed.json. With ``--against REV`` the
command of that git revision (checked out in a temporary worktree, same environment) is timed too,
alternating with this checkout's, and the ratio printed.

    python benchmarks/convert_speed.py [--repeats 2] [--against REV]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from h2r.pipeline import ConvertConfig, convert, default_model_path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "hand_clip.npz"
RESULTS = ROOT / "benchmarks" / "results" / "convert_speed.json"


def timed_convert(cfg: ConvertConfig) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        report = convert(EXAMPLE, Path(tmp) / "out", cfg)
        return {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu,
                "stages_s": report["timings_s"], "generate": report["generate"]}


def timed_cli(generate: bool, root: Path = ROOT) -> dict:
    """The README's command in a fresh process, run from the checkout at ``root``."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "h2r", "convert", str(EXAMPLE), "-o", str(Path(tmp) / "out"), "--json",
                   *([] if generate else ["--no-generate"])]
        wall = time.perf_counter()
        done = subprocess.run(command, check=True, capture_output=True, text=True, cwd=root,
                              env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
        return {"wall_s": time.perf_counter() - wall, "stages_s": json.loads(done.stdout)["timings_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--against", metavar="REV", help="also time the CLI of this git revision (e.g. HEAD~3)")
    args = parser.parse_args()
    variants = {"streams_only": ConvertConfig(generate=False)}
    if default_model_path() is not None:
        variants["with_default_model"] = ConvertConfig()
    timed_convert(ConvertConfig(generate=False))  # warm-up: imports, mesh caches, IPOPT problem
    rows = {name: [timed_convert(cfg) for _ in range(args.repeats)] for name, cfg in variants.items()}
    for name, cfg in list(variants.items()):
        rows[f"{name}_cli"] = [timed_cli(cfg.generate) for _ in range(args.repeats)]
    if args.against:
        with tempfile.TemporaryDirectory() as tmp:
            old = Path(tmp) / "checkout"
            subprocess.run(["git", "worktree", "add", "--detach", str(old), args.against], check=True, cwd=ROOT,
                           capture_output=True)
            try:
                for name, cfg in list(variants.items()):
                    pairs = [(timed_cli(cfg.generate, old), timed_cli(cfg.generate)) for _ in range(args.repeats)]
                    rows[f"{name}_cli_{args.against}"] = [o for o, _ in pairs]
                    rows[f"{name}_cli"] += [n for _, n in pairs]
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(old)], check=True, cwd=ROOT)
    result = {"clip": str(EXAMPLE.relative_to(ROOT)), "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
              "targets_s": {"streams_only": 15.0, "with_default_model": 60.0, "streams_only_cli": 15.0,
                            "with_default_model_cli": 60.0},
              "best_wall_s": {name: min(r["wall_s"] for r in runs) for name, runs in rows.items()}, "runs": rows}
    if args.against:
        result["speedup_vs"] = {"revision": args.against, **{
            name: result["best_wall_s"][f"{name}_cli_{args.against}"] / result["best_wall_s"][f"{name}_cli"]
            for name in variants}}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    for name, best in result["best_wall_s"].items():
        target = f" (target {result['targets_s'][name]:.0f} s)" if name in result["targets_s"] else ""
        print(f"{name}: best {best:.1f} s wall{target}")
    if args.against:
        for name in variants:
            print(f"{name}: the CLI is {result['speedup_vs'][name]:.2f}x as fast as at {args.against}")
    print(f"load average {result['load_average'][0]:.1f}; wrote {RESULTS}")


if __name__ == "__main__":
    main()
