"""``h2r robots``: list the registered robots (one-arm, then two-arm), or describe one (a name or a robot YAML file)."""

from __future__ import annotations

import argparse

from h2r.cli._common import print_json

COLUMNS = ("name", "arm", "hand", "dof_arm", "dof_hand_actuated", "dof_mimic", "ee_frame", "fingertips")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("robots", help="list the robots, or describe one",
                              description="Without ROBOT: a table of the registered robots. With ROBOT (a name or "
                                          "a .yaml robot file): that robot's joints, limits and frames.")
    p.add_argument("robot", nargs="?", help="a robot name or a robot .yaml file")
    p.add_argument("--json", action="store_true", help="print JSON (a list of robots, or one robot)")
    p.set_defaults(func=run)


def _table(rows: list[dict]) -> str:
    cells = [[str(r["fingertips"] if c == "fingertips" else r[c]) for c in COLUMNS] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(COLUMNS)]
    lines = [list(COLUMNS)] + cells
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip() for line in lines)


def _details(info: dict) -> str:
    lines = [f"{key}: {info[key]}" for key in ("name", "arm", "hand", "side", "ee_frame", "hand_scale")]
    lines.append("joints (lower, upper, v_max):")
    lines += [f"  {n}: {lo:.4g} {hi:.4g} {v:.4g}"
              for n, lo, hi, v in zip(info["joint_names"], info["q_lower"], info["q_upper"], info["v_max"])]
    lines.append("mimic joints:" + ("" if info["mimic"] else " none"))
    lines += [f"  {m['name']} = {m['multiplier']:g} * {m['source']} + {m['offset']:g}" for m in info["mimic"]]
    lines.append("fingertips: " + ", ".join(f"{f} (kp {k})" for f, k in
                                           zip(info["fingertip_frames"], info["fingertip_keypoints"])))
    lines.append("intermediates: " + ", ".join(f"{f} (kp {k})" for f, k in
                                              zip(info["intermediate_frames"], info["intermediate_keypoints"])))
    return "\n".join(lines)


def _bimanual_details(info: dict) -> str:
    return "\n".join([f"name: {info['name']} (two arms)",
                      *(f"{side} arm:\n  " + _details(arm).replace("\n", "\n  ") for side, arm in info["arms"].items())])


def run(args: argparse.Namespace) -> int:
    from h2r.robots import load_robot, robot_names
    from h2r.robots.bimanual import bimanual_names, is_bimanual, load_bimanual

    if args.robot:
        bimanual = is_bimanual(args.robot)
        info = (load_bimanual if bimanual else load_robot)(args.robot).summary()
        print_json(info) if args.json else print((_bimanual_details if bimanual else _details)(info))
        return 0
    rows = [load_robot(name).summary() for name in robot_names()]
    rows += [load_bimanual(name).summary() for name in bimanual_names()]
    if args.json:
        print_json(rows)
    else:
        for row in rows:
            row["fingertips"] = len(row["fingertip_frames"])
        print(_table(rows))
    return 0
