"""Rerun check of the simulated benchmark: evaluations remade on this machine beside the committed ones.

Remake some evaluations with the commands of docs/results_v2/results.md (the data commands, then the `h2r train` and
`h2r eval` lines of the variants to check) into WORK, then

    python benchmarks/rerun_check.py --work data/experiment

prints, for every evaluation found in both, the held-out means then and now; and for every claim of the report
whose evaluations are all present in both, the paired difference then and now with its 95% interval over
episodes and its verdict. The blurred-static controls are scored on the rerun's clips (kept in WORK/controls).
Writes benchmarks/results/experiment_rerun.json with the provenance (library versions) of the rerun's data.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from experiment.design import CLAIMS, EXTRA_SET_CLAIMS, REPO, RESULTS_V2, V2, VARIANTS, blur_claims
from experiment.run import controls_of, data_provenance
from experiment.statistics import judge

from h2r.io import save_json
from worldmodel.evaluate import BASELINES

SETS = (("original split", "", "results", "eval"), ("extra held-out episodes", "test_", "test_results", "eval_test"))


def committed_results(path: Path) -> dict:
    """``{results, test_results, controls, steps}`` of a committed experiment.json, seeds as ints."""
    data = json.loads(path.read_text())
    out = {key: {v: {int(s): r for s, r in seeds.items()} for v, seeds in data[key].items()}
           for key in ("results", "test_results")}
    scale = {k: tuple(v) if isinstance(v, list) else v for k, v in data["scale"].items()}
    return out | {"controls": data.get("controls", {}), "scale": replace(V2, **scale)}


def rerun_results(work: Path, seed: int) -> dict:
    """The same, from the evaluations found in ``work`` (controls scored now when the clips are there)."""
    out: dict = {"controls": {}}
    for _, prefix, key, folder in SETS:
        out[key] = {v.name: {seed: json.loads(f.read_text())} for v in VARIANTS
                    if (f := work / folder / f"{v.name}_s{seed}.json").is_file()}
    frames = next((r["frames"] for key in ("results", "test_results") for seeds in out[key].values()
                   for r in seeds.values()), None)  # the models' own, as the experiment scores its controls
    for _, prefix, _, _ in SETS:
        if (work / f"{prefix}clips_nominal").is_dir():
            out["controls"][prefix] = controls_of(work, prefix, frames)
    return out


def _means(evaluation: dict, method: str) -> dict:
    return {k: evaluation["methods"][method]["mean"].get(k) for k in ("psnr", "ssim", "psnr_moving")}


def compare(then: dict, now: dict, seed: int) -> dict:
    """Means and claims present in both runs, side by side (claim titles name the committed run's steps)."""
    means, claims = [], []
    blur = blur_claims(then["scale"])
    for name, prefix, key, _ in SETS:
        for variant in sorted(set(then[key]) & set(now[key])):
            a, b = then[key][variant][seed], now[key][variant][seed]
            means += [{"set": name, "variant": variant, "method": m, "then": _means(a, m), "now": _means(b, m),
                       "clips_with_motion": [a["clips_with_motion"], b["clips_with_motion"]]}
                      for m in ("model", *BASELINES)]
        rules = (EXTRA_SET_CLAIMS if key == "test_results" else CLAIMS) + blur
        pair = [run[key] | ({"control": {seed: run["controls"][prefix]}} if prefix in run["controls"] else {})
                for run in (then, now)]
        for claim in rules:
            judged = [judge(results, seed, claim) for results in pair]
            if None not in judged and all(d["clips"] for d in judged):  # both evaluated, on clips with values
                claims.append({"set": name, "claim": claim[0], "metric": claim[3], "then": judged[0],
                               "now": judged[1]})
    return {"means": means, "claims": claims}


def _diff(d: dict) -> str:
    low, high = d["episodes_ci"]
    return f"{d['mean']:+.2f} ({low:+.2f} to {high:+.2f}) {d['verdict']}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", type=Path, default=REPO / "data" / "experiment", help="the rerun's work folder")
    p.add_argument("--committed", type=Path, default=RESULTS_V2,
                   help="the committed experiment.json (default: that of docs/results_v2)")
    p.add_argument("--seed", type=int, default=0, help="training seed of the evaluations (default 0)")
    p.add_argument("-o", "--output", type=Path, default=REPO / "benchmarks" / "results" / "experiment_rerun.json")
    args = p.parse_args()
    if not args.committed.is_file():
        p.error(f"{args.committed}: no such file; give the committed experiment.json with --committed")
    result = compare(committed_results(args.committed), rerun_results(args.work, args.seed), args.seed)
    if not result["means"]:
        p.error(f"no evaluation in {args.work} matches one in {args.committed}; remake some with the commands of "
                "docs/results_v2/results.md")
    print(f"{'set':24s} {'variant':24s} {'method':10s} {'PSNR then/now':>16s} {'SSIM then/now':>14s} "
          f"{'moving PSNR then/now':>21s}")
    for row in result["means"]:
        cells = [f"{row['then'][k] or float('nan'):.{n}f}/{row['now'][k] or float('nan'):.{n}f}"
                 for k, n in (("psnr", 2), ("ssim", 3), ("psnr_moving", 2))]
        print(f"{row['set']:24s} {row['variant']:24s} {row['method']:10s} {cells[0]:>16s} {cells[1]:>14s} "
              f"{cells[2]:>21s}")
    print()
    for row in result["claims"]:
        print(f"[{row['set']}] {row['claim']}\n    then {_diff(row['then'])}\n    now  {_diff(row['now'])}")
    save_json(args.output, {"committed": str(args.committed), "seed": args.seed,
                            "rerun_data_provenance": data_provenance(args.work), **result})
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
