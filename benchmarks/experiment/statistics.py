"""Statistics of the report: means over seeds, paired per-clip differences with bootstrap intervals over clips
and over episodes, and a claim's verdict."""

from __future__ import annotations

import numpy as np

from h2r.prepare import episode_of


def stat(values: list[float | None]) -> str:
    """'mean ± sd' over seeds (sd only with several), '–' when missing."""
    vals = [v for v in values if v is not None]
    if not vals:
        return "–"
    return f"{np.mean(vals):.3f}" + (f" ± {np.std(vals, ddof=1):.3f}" if len(vals) > 1 else "")


def paired_difference(a: dict, b: dict, key: str, draws: int = 2000) -> dict:
    """Mean over clips of a[key] - b[key] (per-clip metrics of two methods on the same clips), with 95% bootstrap
    intervals (fixed resampling seed) that resample clips and, since clips of one episode share its motion,
    whole episodes; plus the numbers of clips and episodes with both values."""
    names = [n for n in a if n in b and a[n].get(key) is not None and b[n].get(key) is not None]
    diff = np.array([a[n][key] - b[n][key] for n in names])
    episodes, index = np.unique([episode_of(n) for n in names], return_inverse=True)
    out = {"mean": float("nan"), "clips_ci": (float("nan"),) * 2, "episodes_ci": (float("nan"),) * 2,
           "clips": len(diff), "episodes": len(episodes)}
    if not len(diff):
        return out
    rng = np.random.default_rng(0)
    clip_means = diff[rng.integers(0, len(diff), (draws, len(diff)))].mean(axis=1)
    sums, counts = np.bincount(index, diff), np.bincount(index)
    picks = rng.integers(0, len(episodes), (draws, len(episodes)))
    episode_means = sums[picks].sum(axis=1) / counts[picks].sum(axis=1)
    return out | {"mean": float(diff.mean()),
                  "clips_ci": tuple(float(q) for q in np.quantile(clip_means, (0.025, 0.975))),
                  "episodes_ci": tuple(float(q) for q in np.quantile(episode_means, (0.025, 0.975)))}


def judge(results: dict, seed: int, claim: tuple) -> dict | None:
    """A claim's paired difference (``paired_difference``) with its ``verdict``, judged on the interval over
    episodes: "yes", "no" or "not resolved"; None when one of its evaluations is missing."""
    _, (va, ma), (vb, mb), key, margin = claim
    if seed not in results.get(va, {}) or seed not in results.get(vb, {}):
        return None
    d = paired_difference(results[va][seed]["methods"][ma]["clips"], results[vb][seed]["methods"][mb]["clips"], key)
    low, high = d["episodes_ci"]
    return d | {"verdict": "yes" if low > margin else "no" if high < margin else "not resolved"}


