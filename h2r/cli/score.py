"""``h2r score``: convert simulated human clips and score the results against their ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from h2r.cli._common import nonnegative_int, positive_int, progress_bar
from h2r.cli.generate import add_carry_option
from h2r.cli.retarget import add_grasp_option
from h2r.conventions import DEFAULT_ROBOT
from h2r.errors import H2RError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "score", help="score `h2r convert` against ground truth on simulated human clips",
        description="For each clip of DIR (made by `h2r humansim`): retarget and render it as `h2r convert` does, "
                    "render its ground truth (the robot doing exactly what the hand did, in the clip's scene), score "
                    "the model, static, composite, blur and overlay videos (PSNR, SSIM, moving-object and robot "
                    "PSNR) and replay the grasp in physics (one-arm robots). A two-arm robot (e.g. bimanual_panda_inspire) "
                    "scores two-hand clips (`h2r humansim --tasks bimanual_lift handover`). Writes RESULTS.json (per clip and "
                    "summary).")
    p.add_argument("folders", nargs="+", metavar="DIR", help="folder(s) of simulated human clips (.npz)")
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help="robot name (see `h2r robots`) or robot .yaml file (default %(default)s)")
    add_grasp_option(p)
    p.add_argument("--model", help="world-model checkpoint (default: checkpoints/default when present)")
    p.add_argument("--steps", type=positive_int, help="sampling steps (default: the model's)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="sampling seed (default 0, as convert)")
    add_carry_option(p)
    p.add_argument("-o", "--output", required=True, metavar="RESULTS.json", help="results file (JSON)")
    p.add_argument("--strip", metavar="PNG", help="frame strip of the clip with the most moving-object pixels")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel processes (default 1)")
    p.add_argument("--limit", type=positive_int, help="score only the first N clips")
    p.set_defaults(func=run)


def _check_output(path: str, suffix: str, option: str) -> None:
    from h2r.io import check_writable

    if Path(path).suffix.lower() != suffix or Path(path).is_dir():
        raise H2RError(f"{option} {path}: must be a {suffix} file")
    check_writable(path)


def run(args: argparse.Namespace) -> int:
    import cv2

    from h2r.io import atomic_file, save_json
    from h2r.pipeline import default_model_path
    from h2r.score import ScoreConfig, check_inputs, score

    _check_output(args.output, ".json", "-o")
    if args.strip:
        _check_output(args.strip, ".png", "--strip")
    model = args.model or default_model_path()
    cfg = ScoreConfig(robot=args.robot, grasp=args.grasp, model=None if model is None else str(model),
                      steps=args.steps, seed=args.seed, carry=args.carry)
    paths = check_inputs(args.folders, cfg, args.limit)
    with progress_bar(len(paths), "score", unit="clip") as bar:
        results, strip = score(paths, cfg, args.workers, on_clip=lambda: bar.update(1))
    results["inputs"] = {"folders": args.folders, "limit": args.limit, "clips": len(paths)}
    if args.strip:
        with atomic_file(args.strip) as tmp:
            if not cv2.imwrite(str(tmp), strip[..., ::-1]):
                raise H2RError(f"--strip {args.strip}: could not write the PNG")
    save_json(args.output, results)
    print(f"scored {len(paths)} clips for {cfg.robot} -> {args.output}" + (f", strip {args.strip}" if args.strip
                                                                           else ""))
    for method, row in results["summary"].items():
        print(f"  {method:9s} " + "  ".join(f"{k} {_text(row[k]['mean'])}" for k in ("psnr", "ssim", "object_psnr",
                                                                                    "robot_psnr")))
    replay = results["grasp_replay"]
    print(f"  grasp replay: success {_text(replay['success_rate'])} over {replay['clips']} clips "
          f"({replay['clips_without_moved_objects']} without moved objects left out; grasp terms on "
          f"{replay['grasp_terms_on_clips']} of {len(paths)} clips)")
    if replay["clips_not_replayed"]:
        print(f"  grasp replay: {replay['clips_not_replayed']} clips {'; '.join(replay['why_not_replayed'])}")
    return 0


def _text(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}" if abs(value) < 1.5 else f"{value:.2f}"
