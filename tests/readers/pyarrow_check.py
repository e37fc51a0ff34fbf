#!/usr/bin/env python3
"""The outputs read by a reader no one here wrote (issue 17): pyarrow, on runs.parquet,
summary.parquet, paired.parquet and trace.parquet of `prox-mc sim` and `prox-mc run`,
with the calls a GNC engineer makes first: a filter pushed into the read, a compute
filter, a join, a group-by, and the units and descriptions of the field metadata.

    python3 tests/readers/pyarrow_check.py PROX_MC_BINARY

`.ci/run` installs pyarrow when it is missing and runs this after `cargo test`. Exits
non-zero on the first failure, with the reason.
"""
import os
import subprocess
import sys
import tempfile

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

binary = sys.argv[1]
repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
work = tempfile.mkdtemp()


def prox(*args, ok=(0,)):
    r = subprocess.run([binary, *args], cwd=repo, capture_output=True, text=True)
    assert r.returncode in ok, f"prox-mc {' '.join(args)}: exit {r.returncode}\n{r.stderr}"


prox("sim", "campaigns/paper_case1.yaml", "--out", f"{work}/sim", "--no-plots")
prox("run", "campaigns/ci_smoke.yaml", "--out", f"{work}/run", "--no-plots", "--quiet", ok=(0, 1))
runs_path, summary_path = f"{work}/run/runs.parquet", f"{work}/run/summary.parquet"
# ensemble traces (sim.traces): ci_smoke with a 2 s horizon, keeping every run's trace
traced = open(os.path.join(repo, "campaigns/ci_smoke.yaml")).read().replace("horizon_s: 40.0", "horizon_s: 2.0")
traced = traced.replace("final_window_s: 10.0", "final_window_s: 1.0").replace("\nsim:\n", "\nsim:\n  traces: {keep: all}\n", 1)
open(f"{work}/traced.yaml", "w").write(traced)
prox("run", f"{work}/traced.yaml", "--out", f"{work}/traced", "--no-plots", "--quiet", ok=(0, 1))
traces = pq.read_table(f"{work}/traced/traces.parquet", filters=[("controller", "=", "pd_hinf")])
assert traces.num_rows > 0 and set(traces.column("controller").to_pylist()) == {"pd_hinf"}
assert traces.group_by("run").aggregate([("t_s", "count")]).num_rows == 8

# 1. a filter pushed into the read, and a compute filter, on a string column
aft = pq.read_table(runs_path, filters=[("controller", "=", "aft")])
runs = pq.read_table(runs_path)
n_aft = sum(1 for c in runs.column("controller").to_pylist() if c == "aft")
assert aft.num_rows == n_aft > 0, (aft.num_rows, n_aft)
assert runs.filter(pc.field("controller") == "aft").num_rows == n_aft
assert runs.filter(pc.equal(runs["status"], "ok")).num_rows > 0

# 2. a join of runs with summary on a string key, a non-key string column carried along
summary = pq.read_table(summary_path)
peak = summary.filter(pc.field("metric") == "force_peak_n").select(["controller", "metric", "unit", "p50"])
joined = runs.select(["run", "controller", "status", "force_peak_n"]).join(peak, keys="controller")
assert joined.num_rows == runs.num_rows, joined.num_rows
assert set(joined.column("unit").to_pylist()) == {"N"}

# 3. a group-by on a string column
by = runs.group_by("controller").aggregate([("force_peak_n", "max"), ("run", "count")])
assert sorted(by.column("controller").to_pylist()) == ["aft", "pd_hinf"]
for c, m in zip(by.column("controller").to_pylist(), by.column("force_peak_n_max").to_pylist()):
    want = max(r["force_peak_n"] for r in runs.to_pylist() if r["controller"] == c and r["force_peak_n"] is not None)
    assert m == want, (c, m, want)

# 4. every field of every file says its unit and what it is; strings are large_string
expect_units = {
    "runs": {"force_peak_n": "N", "w_e_steady_peak": "rad/s", "r_e_steady_peak": "m", "q_e_settle_s": "s",
             "p_chaser_mass_kg": "kg", "p_chaser_inertia_kgm2_11": "kg m^2", "min_separation_m": "m"},
    "trace": {"f_1": "N", "tau_2": "N m", "w_e_1": "rad/s", "r_e_3": "m", "q_e_1": "-", "m_hat": "kg"},
    "traces": {"run": "-", "t_s": "s", "r_e_1": "m", "separation_m": "m"},
    "summary": {"count": "-", "settled_fraction": "-"},
    "paired": {"n_compared": "-"},
}
files = {"runs": runs_path, "trace": f"{work}/sim/trace.parquet", "summary": summary_path,
         "paired": f"{work}/run/paired.parquet", "traces": f"{work}/traced/traces.parquet"}
for kind, path in files.items():
    schema = pq.read_schema(path)
    for field in schema:
        meta = field.metadata or {}
        assert b"unit" in meta and meta.get(b"description"), f"{kind} {field.name}: no unit or description: {meta}"
        assert field.type != pa.string_view(), f"{kind} {field.name} is string_view"
    for name, unit in expect_units[kind].items():
        got = schema.field(name).metadata[b"unit"].decode()
        assert got == unit, f"{kind} {name}: unit {got!r}, want {unit!r}"

# 5. summary's unit column is the unit of its metric column in runs.parquet
runs_schema = pq.read_schema(runs_path)
for m, u in zip(summary.column("metric").to_pylist(), summary.column("unit").to_pylist()):
    assert runs_schema.field(m).metadata[b"unit"].decode() == u, (m, u)

# 6. pandas, when it is there, gets plain object strings it can filter on
try:
    import pandas  # noqa: F401
except ImportError:
    print("pandas not installed: its check skipped")
else:
    df = runs.to_pandas()
    assert (df[df["controller"] == "aft"]["run"].count()) == n_aft

print(f"pyarrow {pa.__version__}: filters, compute filter, join, group_by and field metadata all work on "
      f"runs, summary, paired, trace and traces.parquet")
