# yaml-language-server: $schema=tune.schema.json
# CMA-ES search of AFT gains over the ranges of tune_aft.yaml's grid, on the robustness
# scenarios. Every candidate of every generation flies the same scenarios (runs 0..199 of
# robustness.yaml, seed 1), so generations compare on common random numbers; the search
# starts at the paper's gains. README "Gain tuning": results and the held-out check.
name: tune_aft_cmaes
description: "CMA-ES over tune_aft.yaml's ranges of k1, k2, alpha, sigma2, at no more simulations than its grid"
base: robustness.yaml                 # distributions, seed, sim options and bands
runs: 200                             # scenarios per candidate, the same for every generation
controller: aft
search:
  cmaes:
    population: 8                     # candidates per generation (the default for 4 gains)
    budget: 10800                     # simulations of the generations: the grid's 54 x 200; 6 whole generations fit
    sigma0: 0.3                       # initial step in the ranges normalised to [0, 1]
    rescore: {top: 3, runs: 400}      # the best 3 fly 200 more scenarios; best.yaml is the best on 400
gains:                                # the grid's ranges, log-scaled where the grid doubles
  k1: {log_uniform: {min: 350.0, max: 1400.0}}
  k2: {log_uniform: {min: 150.0, max: 600.0}}
  alpha: {uniform: {min: 0.5, max: 0.7}}   # finite-time exponent, 0 < alpha < 1
  sigma2: {uniform: {min: 0.1, max: 0.3}}  # [1/s] self-adjustment rate
objective:                            # tune_aft.yaml's, minimised
  q_e_settle_s.p50: 0.1               # [s] median attitude settling time
  r_e_settle_s.p50: 0.1               # [s] median position settling time
  q_e_steady_peak.p95: 100.0          # [-] attitude precision, 95th percentile
  r_e_steady_peak.p95: 10.0           # [m] position precision, 95th percentile
  force_impulse_ns.mean: 0.0002       # [N s] propellant
constraints:                          # a candidate that breaks one is infeasible
  - {metric: q_e_settle_s, stat: settled_fraction, min: 0.85}
  - {metric: force_peak_n, stat: p95, max: 20000.0}
pareto: [r_e_steady_peak.p95, force_impulse_ns.mean]   # precision against propellant
