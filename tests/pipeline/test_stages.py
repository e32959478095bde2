"""The stages of `h2r convert` (`h2r.stages`): the robot is looked up once and handed to every stage."""

from __future__ import annotations

import sys

import h2r.robots
import h2r.stages.retargeting  # imported before its load_robot is counted
from h2r.pipeline import ConvertConfig, convert


def test_convert_looks_the_robot_up_once(short_clip, tiny_checkpoint, tmp_path, monkeypatch):
    lookups: list[str] = []
    original = h2r.robots.load_robot

    def counting(name_or_yaml_path: str = "panda_inspire"):
        lookups.append(name_or_yaml_path)
        return original(name_or_yaml_path)

    for module in [m for name, m in sys.modules.items() if name.startswith("h2r")]:
        if getattr(module, "load_robot", None) is original:
            monkeypatch.setattr(module, "load_robot", counting)
    cfg = ConvertConfig(robot="panda_inspire", nominalize=True, model=str(tiny_checkpoint), steps=1)
    report = convert(short_clip, tmp_path / "out", cfg)
    assert report["nominalize"] is not None and report["generate"] is not None  # every stage ran
    assert lookups == ["panda_inspire"]
