# yaml-language-server: $schema=tune.schema.json
# Held-out check of the tune_aft_cmaes.yaml winner (README "Gain tuning"): the winner's gains
# (best.yaml's, in full precision) and the paper's (include_base) on the same 1000 held-out
# scenarios as tune_aft_holdout.yaml (seed: 2 below):  prox-mc tune campaigns/tune_aft_cmaes_holdout.yaml
# Same objective and constraints as tune_aft.yaml.
name: tune_aft_cmaes_holdout
description: "tune_aft_cmaes winner against the paper's AFT gains on held-out scenarios"
base: robustness.yaml
runs: 1000
controller: aft
seed: 2                               # held-out scenarios: the search used seed 1
search: grid
gains:                                # the winner of tune_aft_cmaes.yaml (seed 1, re-scored on 400 scenarios)
  k1: [1326.679894744781]
  k2: [422.7797175713954]
  alpha: [0.6474307173916178]
  sigma2: [0.16447500451724817]
include_base: true                    # also fly the paper's gains on the same scenarios
objective:
  q_e_settle_s.p50: 0.1
  r_e_settle_s.p50: 0.1
  q_e_steady_peak.p95: 100.0
  r_e_steady_peak.p95: 10.0
  force_impulse_ns.mean: 0.0002
constraints:
  - {metric: q_e_settle_s, stat: settled_fraction, min: 0.85}
  - {metric: force_peak_n, stat: p95, max: 20000.0}
pareto: [r_e_steady_peak.p95, force_impulse_ns.mean]
