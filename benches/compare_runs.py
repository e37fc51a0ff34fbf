#!/usr/bin/env python3
"""Compare two runs.parquet files of the same campaign, row by row.

    python3 benches/compare_runs.py A/runs.parquet B/runs.parquet

Prints whether the files are identical (every column, every bit), else the largest
relative difference of each metric column (over rows where both have a value, with the
run and controller where it occurs), the rows whose status or null pattern differ, and
whether the parameter columns agree. Used for the bit-identity and kernel-change checks
of the README ("Benchmarks, profile and step size"). Needs pyarrow.
"""
import math
import sys

import pyarrow.parquet as pq

a_table, b_table = pq.read_table(sys.argv[1]), pq.read_table(sys.argv[2])
if a_table.equals(b_table):
    print(f"identical: {a_table.num_rows} rows, {a_table.num_columns} columns")
    sys.exit(0)
a, b = a_table.to_pydict(), b_table.to_pydict()
assert a["run"] == b["run"] and a["controller"] == b["controller"], "different rows"
status = sum(x != y for x, y in zip(a["status"], b["status"]))
print(f"rows {len(a['run'])}; status differs in {status}")
params = [c for c in a if c.startswith("p_")]
print("parameters equal:", all(a[c] == b[c] for c in params))
worst = []
for c in a:
    if c.startswith("p_") or c in ("run", "controller", "status", "message"):
        continue
    best, nulls = (0.0, None), 0
    for x, y, run, ctl in zip(a[c], b[c], a["run"], a["controller"]):
        if (x is None) != (y is None):
            nulls += 1
            continue
        if x is None or not isinstance(x, float) or (math.isnan(x) and math.isnan(y)):
            continue
        d = 0.0 if x == y else abs(x - y) / max(abs(x), abs(y))
        if d > best[0]:
            best = (d, f"run {run} {ctl}")
    worst.append((best[0], c, best[1], nulls))
for d, c, where, nulls in sorted(worst, reverse=True):
    print(f"{c:24s} {d:.2e} {where or ''}{f'; null pattern differs in {nulls}' if nulls else ''}")
