"""benchmarks/experiment.py --quick end to end: data, six variants, held-out evaluation, report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_quick_experiment_writes_the_report(tmp_path):
    out = tmp_path / "report"
    subprocess.run([sys.executable, str(REPO / "benchmarks" / "experiment.py"), "--quick", "--work",
                    str(tmp_path / "work"), "--out", str(out), "--threads", "1"], check=True, cwd=REPO)
    text = (out / "results.md").read_text()
    for heading in ("paper Table 1", "paper Table 2", "Oracle-state", "Model-free baselines", "## Commands"):
        assert heading in text
    for label in ("state (AdaLN)", "mesh, raw actions", "train logged / test nominal", "composite (raw clips)"):
        assert label in text
    assert "h2r prepare" in text and "--signal logged" in text and "Machine:" in text
    strips = sorted(p.name for p in (out / "results").glob("strip_*.png"))
    assert len(strips) == 6
    data = json.loads((out / "results" / "experiment.json").read_text())
    runs = {r for r in data["train_s"]}
    assert len(runs) == 5  # logged mesh_depth trained once, tested on logged and nominal clips
    psnr = data["results"]["mesh_depth"]["0"]["methods"]["model"]["mean"]["psnr"]
    assert 0 < psnr < 100
