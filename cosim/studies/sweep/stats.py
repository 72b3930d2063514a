"""The statistics of an alpha study: the optimum of a metric over the swept alphas, paired
by seed, with a bootstrap over the seeds for its uncertainty (`alpha_study`)."""
from __future__ import annotations

import math
from typing import Dict, Sequence

import numpy as np

from cosim.errors import UsageError

__all__ = ["alpha_study"]


def alpha_study(rows: Sequence[dict], metric: str = "body_acc_rms",
                scenario: str = "combined", n_boot: int = 4000, boot_seed: int = 0,
                paper_alpha: float = 0.75) -> dict:
    """The alpha that minimises ``metric`` for ``scenario``, with its uncertainty.

    The runs are paired by seed: only seeds that have a successful run at every alpha are
    used. The optimum is the argmin of the mean over seeds; its uncertainty is a bootstrap
    over seeds (resample the seeds with replacement, take the argmin of the mean curve):
    the 2.5 and 97.5 percentiles give a 95 % interval. Also: each seed's own argmin, the
    alphas whose mean is within one standard error of the minimum's (paired difference),
    and the paired difference optimum minus ``paper_alpha`` with a t interval.
    """
    from scipy import stats as _stats

    ok = [r for r in rows if r.get("status") == "ok" and r.get("scenario") == scenario
          and r.get("controller.alpha") is not None and r.get(metric) is not None]
    table: Dict[float, Dict[int, float]] = {}
    for r in ok:
        table.setdefault(float(r["controller.alpha"]), {})[int(r["seed"])] = float(r[metric])
    alphas = sorted(table)
    if len(alphas) < 2:
        raise UsageError(f"the alpha study needs at least two alphas with successful "
                         f"{scenario} runs; got {alphas}")
    seeds = sorted(set.intersection(*(set(table[a]) for a in alphas)))
    if len(seeds) < 2:
        raise UsageError("the alpha study needs at least two seeds run at every alpha")
    m = np.array([[table[a][s] for a in alphas] for s in seeds])  # seeds x alphas
    n = len(seeds)
    mean = m.mean(axis=0)
    std = m.std(axis=0, ddof=1)
    i_best = int(np.argmin(mean))
    rng = np.random.default_rng(boot_seed)
    picks = rng.integers(0, n, size=(n_boot, n))
    boot_best = np.asarray(alphas)[np.argmin(m[picks].mean(axis=1), axis=1)]
    lo, hi = np.percentile(boot_best, [2.5, 97.5])
    diff_best = m - m[:, [i_best]]  # paired: each alpha minus the optimum, per seed
    se = diff_best.std(axis=0, ddof=1) / math.sqrt(n)
    within = [a for a, d, e in zip(alphas, diff_best.mean(axis=0), se) if d <= e]
    t = float(_stats.t.ppf(0.975, n - 1))
    out = {
        "metric": metric, "scenario": scenario, "seeds": seeds, "alphas": alphas,
        "mean": mean.tolist(), "std": std.tolist(),
        "best_alpha": alphas[i_best], "best_mean": float(mean[i_best]),
        "ci95": [float(lo), float(hi)],
        "bootstrap_std": float(np.std(boot_best, ddof=1)),
        "bootstrap_share_at_best": float(np.mean(boot_best == alphas[i_best])),
        "per_seed_best": [alphas[int(j)] for j in np.argmin(m, axis=1)],
        "within_one_se": within, "n_boot": n_boot,
        "paired_diff_mean": diff_best.mean(axis=0).tolist(), "paired_diff_se": se.tolist(),
    }
    if any(abs(a - paper_alpha) < 1e-9 for a in alphas):
        j = next(k for k, a in enumerate(alphas) if abs(a - paper_alpha) < 1e-9)
        d = m[:, i_best] - m[:, j]
        half = t * float(np.std(d, ddof=1)) / math.sqrt(n)
        out["paper_alpha"] = paper_alpha
        out["paper_mean"] = float(mean[j])
        out["best_minus_paper"] = {"mean": float(np.mean(d)), "ci95": [float(np.mean(d) - half),
                                                                       float(np.mean(d) + half)],
                                   "percent": float(100.0 * np.mean(d) / mean[j])}
    return out


