#!/usr/bin/env python3
"""Settled fraction of each error, per controller, in bins of the target's tumble rate,
with Wilson 95% score intervals, recomputed from runs.parquet alone (README, "Robustness
to hardware").

    python3 benches/success_bins.py results/flight_hardware/runs.parquet [EDGES...]

EDGES are the bin edges of |w_t| [rad/s] (default 0.10 0.17 0.24 0.31 0.38 0.45). A run
that did not complete counts as not settled. Needs pyarrow.
"""
import sys

import pyarrow.parquet as pq
from bins import in_bin, tumble, wilson

path = sys.argv[1]
edges = [float(x) for x in sys.argv[2:]] or [0.10, 0.17, 0.24, 0.31, 0.38, 0.45]
rows = pq.read_table(path).to_pylist()
errors = ["q_e", "w_e", "r_e", "v_e"]


controllers = []
for r in rows:
    if r["controller"] not in controllers:
        controllers.append(r["controller"])
names = {"aft": "AFT", "pd_hinf": "PD-H∞"}
print("| |w_t| [rad/s] | runs | " + " | ".join(f"{names.get(c, c)} {e}" for c in controllers for e in errors) + " |")
print("|---|---|" + "---|" * (len(controllers) * len(errors)))
for lo, hi in zip(edges, edges[1:]):
    cells = []
    n_runs = None
    for c in controllers:
        sel = []
        for r in rows:
            if r["controller"] == c and in_bin(tumble(r), lo, hi, edges[-1]):
                sel.append(r)
        n_runs = len(sel)
        for e in errors:
            k = sum(1 for r in sel if r["status"] == "ok" and r[f"{e}_settle_s"] is not None)
            a, b = wilson(k, len(sel))
            cells.append(f"{100 * k / max(len(sel), 1):.0f}% [{100 * a:.0f}, {100 * b:.0f}]")
    print(f"| {lo:.2f}-{hi:.2f} | {n_runs} | " + " | ".join(cells) + " |")
