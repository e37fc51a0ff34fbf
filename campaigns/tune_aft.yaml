# yaml-language-server: $schema=tune.schema.json
# Grid search of AFT gains around the paper's set, on the robustness scenarios.
# Every candidate flies the same scenarios (runs 0..199 of robustness.yaml, seed 1), so the
# comparison is paired; the paper's gains are one grid point (k1 700, k2 300, alpha 0.6,
# sigma2 0.1) and rank among the others. The README evaluates the winner on held-out
# scenarios (seed 2, tune_aft_holdout.yaml).
name: tune_aft
description: "3 x 3 x 3 x 2 grid over k1, k2, alpha, sigma2 around the paper's AFT gains"
base: robustness.yaml                 # distributions, seed, sim options and bands
runs: 200                             # scenarios per candidate
controller: aft
search: grid
gains:                                # the other gains keep robustness.yaml's (the paper's)
  k1: [350.0, 700.0, 1400.0]
  k2: [150.0, 300.0, 600.0]
  alpha: [0.5, 0.6, 0.7]              # finite-time exponent, 0 < alpha < 1
  sigma2: [0.1, 0.3]                  # [1/s] self-adjustment rate
objective:                            # minimised; each term is about 1 at the paper's gains
  q_e_settle_s.p50: 0.1               # [s] median attitude settling time
  r_e_settle_s.p50: 0.1               # [s] median position settling time
  q_e_steady_peak.p95: 100.0          # [-] attitude precision, 95th percentile
  r_e_steady_peak.p95: 10.0           # [m] position precision, 95th percentile
  force_impulse_ns.mean: 0.0002       # [N s] propellant
constraints:                          # a candidate that breaks one is infeasible
  - {metric: q_e_settle_s, stat: settled_fraction, min: 0.85}
  - {metric: force_peak_n, stat: p95, max: 20000.0}
pareto: [r_e_steady_peak.p95, force_impulse_ns.mean]   # precision against propellant
