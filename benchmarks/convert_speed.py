"""Benchmark: `h2r convert` on the shipped example clip, streams only and with the default model.

Runs the pipeline in-process (imports and robot caches warm after a first untimed run), reports wall
and CPU seconds per stage, and writes benchmarks/results/convert_speed.json.

    python benchmarks/convert_speed.py [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    variants = {"streams_only": ConvertConfig(generate=False)}
    if default_model_path() is not None:
        variants["with_default_model"] = ConvertConfig()
    timed_convert(ConvertConfig(generate=False))  # warm-up: imports, mesh caches, IPOPT problem
    rows = {name: [timed_convert(cfg) for _ in range(args.repeats)] for name, cfg in variants.items()}
    result = {"clip": str(EXAMPLE.relative_to(ROOT)), "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
              "targets_s": {"streams_only": 15.0, "with_default_model": 60.0},
              "best_wall_s": {name: min(r["wall_s"] for r in runs) for name, runs in rows.items()}, "runs": rows}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    for name, best in result["best_wall_s"].items():
        print(f"{name}: best {best:.1f} s wall (target {result['targets_s'][name]:.0f} s)")
    print(f"load average {result['load_average'][0]:.1f}; wrote {RESULTS}")


if __name__ == "__main__":
    main()
