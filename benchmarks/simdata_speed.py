"""Throughput of ``h2r simdata`` (episodes/min) at 480x832 and 64x112, and of ``h2r prepare`` (clips/min).

Runs the commands in-process on one worker and writes ``benchmarks/results/simdata_speed.json``. Both
wall-clock and process CPU time (this process and its render threads) are reported: on a shared machine
the CPU-time rate is the comparable one.

    python benchmarks/simdata_speed.py [--episodes-large 1] [--episodes-small 4] [--frames 96]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from h2r.cli import main as h2r

RESULTS = Path(__file__).parent / "results" / "simdata_speed.json"


def _timed(argv: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one in-process ``h2r`` command."""
    wall, cpu = time.perf_counter(), time.process_time()
    if h2r(argv) != 0:
        raise SystemExit(f"h2r {' '.join(argv)} failed")
    return time.perf_counter() - wall, time.process_time() - cpu


def _count(folder: Path) -> int:
    return len(list(folder.glob("*.npz")))


def _row(command: str, size: str, items: int, wall: float, cpu: float, unit: str) -> dict:
    return {"command": command, "size": size, "items": items, "wall_s": wall, "cpu_s": cpu,
            "per_wall_min": 60 * items / wall, "per_cpu_min": 60 * items / cpu, "unit": unit}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes-large", type=int, default=1)
    parser.add_argument("--episodes-small", type=int, default=4)
    parser.add_argument("--frames", type=int, default=96, help="frames per episode (clips are 81)")
    parser.add_argument("--robot", default="panda_gripper")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size, n in (("480x832", args.episodes_large), ("64x112", args.episodes_small)):
            episodes = Path(tmp) / f"episodes_{size}"
            wall, cpu = _timed(["simdata", "-o", str(episodes), "--episodes", str(n), "--size", size,
                                "--frames", str(args.frames), "--robot", args.robot])
            rows.append(_row("simdata", size, n, wall, cpu, "episodes/min"))
            clips = Path(tmp) / f"clips_{size}"
            wall, cpu = _timed(["prepare", str(episodes), "-o", str(clips), "--frames", "81", "--size", size])
            rows.append(_row("prepare", size, _count(clips), wall, cpu, "clips/min"))
    print(f"{'command':<8} {'size':>8} {'items':>6} {'wall s':>8} {'cpu s':>8} {'per wall min':>13} "
          f"{'per cpu min':>12}  unit")
    for r in rows:
        print(f"{r['command']:<8} {r['size']:>8} {r['items']:>6} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f} "
              f"{r['per_wall_min']:>13.2f} {r['per_cpu_min']:>12.2f}  {r['unit']}")
    small = {r["command"]: r["per_cpu_min"] for r in rows if r["size"] == "64x112"}
    large = {r["command"]: r["per_cpu_min"] for r in rows if r["size"] == "480x832"}
    ratios = {cmd: small[cmd] / large[cmd] for cmd in small}
    print("CPU-time speed-up of 64x112 over 480x832: " + ", ".join(f"{k} {v:.1f}x" for k, v in ratios.items()))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"robot": args.robot, "episode_frames": args.frames, "clip_frames": 81,
                                   "workers": 1, "cpu_count": os.cpu_count(), "load_avg": os.getloadavg(), "rows": rows,
                                   "small_over_large": ratios}, indent=2) + "\n")


if __name__ == "__main__":
    main()
