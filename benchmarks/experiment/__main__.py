"""`python -m benchmarks.experiment`: run the experiment, write its report and JSON, ship the default model."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from . import __doc__ as PACKAGE_DOC
from .design import QUICK, REPO, RESULTS, RESULTS_V2, SCALES, VARIANTS
from .report import report
from .run import Runner, run_experiment
from .ship import ship_default


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.experiment", description=PACKAGE_DOC.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny data, a 1-block model and 10 steps per variant")
    p.add_argument("--work", type=Path, help="data and runs folder (default data/experiment, data/experiment_v2 "
                   "for --scale v2)")
    p.add_argument("--out", type=Path, help="report folder (default docs/, or WORK/report with --quick); the "
                   "JSON goes to OUT/results/, or to benchmarks/results/experiment.json for a full run into docs/")
    p.add_argument("--steps", type=int, help="training steps per variant (default 1000, 10 with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default 0)")
    p.add_argument("--scale", choices=SCALES, default="full",
                   help="full: the current data and model (default); v2: the data and tiny DiT of docs/results_v2")
    p.add_argument("--robot", help="simulated robot(s), comma-separated (default: the scale's)")
    p.add_argument("--threads", type=int, help="torch threads per training run")
    p.add_argument("--report-only", action="store_true",
                   help="write the report from the finished runs; list the missing ones as not run")
    p.add_argument("--ship-default", action="store_true",
                   help="copy the default variant's checkpoint (first seed) to checkpoints/default with a model card")
    p.add_argument("--only", nargs="+", choices=[v.name for v in VARIANTS], default=(),
                   help="run only these variants and write no report")
    p.add_argument("--verify", nargs="+", choices=[v.name for v in VARIANTS], default=(),
                   help="retrain these variants from scratch (each seed) and compare their weights with the runs'")
    args = p.parse_args()
    if args.ship_default and (args.quick or args.only or args.scale != "full"):
        p.error("--ship-default needs the full experiment (no --quick, no --only, --scale full)")
    scale = QUICK if args.quick else SCALES[args.scale]
    scale = replace(scale, **{k: v for k, v in (("steps", args.steps), ("robot", args.robot)) if v})
    args.work = args.work or REPO / "data" / ("experiment" if args.scale == "full" else f"experiment_{args.scale}")
    docs = REPO / "docs" / ("" if args.scale == "full" else f"results_{args.scale}")
    out = args.out or (args.work / "report" if args.quick else docs)
    runner = Runner(args.threads, dry=args.report_only)
    start = time.perf_counter()
    run = run_experiment(args.work, scale, args.seeds, runner, tuple(args.only), tuple(args.verify))
    if args.only:
        print(f"finished {', '.join(args.only)}; rerun without --only for the report")
        return
    text = report(run, args.seeds, scale, runner, out / "results", time.perf_counter() - start)
    (out / "results.md").write_text(text)
    json_path = (out / "results" / "experiment.json" if args.quick or args.out
                 else RESULTS if args.scale == "full" else RESULTS_V2)
    json_path.write_text(json.dumps({"scale": scale.__dict__, "seeds": args.seeds, **run}, indent=1) + "\n")
    print(text.split("## Frame strips")[0])
    print(f"wrote {out / 'results.md'} and {json_path}")
    if args.ship_default:
        print(f"default model: {ship_default(args.work, run, args.seeds[0], runner, scale)}")


if __name__ == "__main__":
    main()
