"""``h2r convert-batch``: convert many clips (DexYCB roots, folders of clips, files), resumably."""

from __future__ import annotations

import argparse
import sys

from h2r.cli._common import positive_int, progress_bar
from h2r.cli.convert import add_conversion_options, conversion_config


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "convert-batch", help="convert many hand clips, one output folder each, with a manifest",
        description="Discover clips in INPUT... (clip .npz or video files, folders of them, DexYCB roots: one clip "
                    "per sequence and camera, HO-3D sequence folders) and convert each into OUT_DIR/<clip id>/ as "
                    "`h2r convert` does. OUT_DIR/manifest.jsonl records each clip's status, error and timings. "
                    "A rerun skips clips already converted and verified. Exit code 1 if any clip failed.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="clip file, folder of clips, DexYCB root, ...")
    p.add_argument("-o", "--output", required=True, help="output folder (one subfolder per clip)")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local process pool (default) or a Ray cluster")
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel clips (local processes or Ray CPUs; default 1)")
    add_conversion_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r.batch import discover, run_batch

    jobs = discover(args.inputs)
    cfg = conversion_config(args)
    bar = progress_bar(len(jobs), "convert-batch", unit="clip")

    def on_result(record: dict) -> None:
        bar.update(1)
        if record["status"] == "failed":
            bar.write(f"{record['clip_id']}: failed: {record['error']}", file=sys.stderr)

    try:
        summary = run_batch(jobs, args.output, cfg, engine=args.engine, workers=args.workers, address=args.address,
                            on_result=on_result, side=args.side)
    finally:
        bar.close()
    print(f"{len(jobs)} clips -> {summary.out_dir}/: {summary.done} converted, {summary.skipped} already done, "
          f"{summary.failed} failed (manifest: {summary.out_dir / 'manifest.jsonl'})")
    if summary.failed:
        print(f"h2r convert-batch: {summary.failed} of {len(jobs)} clips failed; see the manifest for the reasons",
              file=sys.stderr)
        return 1
    return 0
