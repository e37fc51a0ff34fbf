#!/usr/bin/env python3
"""How often each controller enters the keep-out sphere and violates the approach
corridor, per bin of the target's tumble rate, with Wilson 95% score intervals,
recomputed from runs.parquet alone (README, "Safety of the approach").

    python3 benches/safety_bins.py results/robustness/runs.parquet [EDGES...]

EDGES are the bin edges of |w_t| [rad/s] (default 0.10 0.17 0.24 0.31 0.38 0.45); the
last row is every run. A run that did not complete counts as a violation (it is not shown
safe). Also prints the closest approach's p05 and p50 per controller (type-7 quantiles, as
summary.parquet) and the median largest closing speed of the runs that entered. Needs pyarrow.
"""
import sys

import pyarrow.parquet as pq
from bins import in_bin, tumble, wilson

path = sys.argv[1]
edges = [float(x) for x in sys.argv[2:]] or [0.10, 0.17, 0.24, 0.31, 0.38, 0.45]
rows = pq.read_table(path).to_pylist()


def quantile(v, p):
    """The type-7 quantile of sorted v (numpy's default, summary.parquet's rule)."""
    h = (len(v) - 1) * p
    lo = int(h)
    return v[lo] + (h - lo) * (v[min(lo + 1, len(v) - 1)] - v[lo])


def cell(sel, metric):
    k = sum(1 for r in sel if r["status"] != "ok" or r[metric] > 0.0)
    a, b = wilson(k, len(sel))
    return f"{100 * k / max(len(sel), 1):.1f}% [{100 * a:.1f}, {100 * b:.1f}]"


controllers = []
for r in rows:
    if r["controller"] not in controllers:
        controllers.append(r["controller"])
names = {"aft": "AFT", "pd_hinf": "PD-H∞"}
metrics = [("keep_out_time_s", "inside keep-out"), ("corridor_violation_time_s", "corridor violated")]
print("| |w_t| [rad/s] | runs | " + " | ".join(f"{names.get(c, c)} {m[1]}" for c in controllers for m in metrics) + " |")
print("|---|---|" + "---|" * (len(controllers) * len(metrics)))
bins = list(zip(edges, edges[1:])) + [(None, None)]
for lo, hi in bins:
    cells, n_runs = [], None
    for c in controllers:
        sel = []
        for r in rows:
            if r["controller"] != c:
                continue
            w = tumble(r)
            if lo is None or in_bin(w, lo, hi, edges[-1]):
                sel.append(r)
        n_runs = len(sel)
        cells += [cell(sel, m[0]) for m in metrics]
    label = "all" if lo is None else f"{lo:.2f}-{hi:.2f}"
    print(f"| {label} | {n_runs} | " + " | ".join(cells) + " |")
print()
for c in controllers:
    sep = sorted(r["min_separation_m"] for r in rows if r["controller"] == c and r["status"] == "ok")
    q = lambda p: quantile(sep, p)
    inside = [r for r in rows if r["controller"] == c and r["status"] == "ok" and r["keep_out_time_s"] > 0]
    closing = sorted(r["max_closing_speed_m_s"] for r in inside)
    extra = f", largest closing speed inside: p50 {quantile(closing, 0.5):.3f} m/s over {len(closing)} runs" if closing else ""
    print(f"{names.get(c, c)}: closest approach p05 {q(0.05):.3f} m, p50 {q(0.5):.3f} m, min {sep[0]:.3f} m over {len(sep)} completed runs{extra}")
