# a budget of no simulations holds no generation
name: t
base: ../../campaigns/ci_smoke.yaml   # relative to this file
controller: aft
search: {cmaes: {population: 4, budget: 0}}
gains:
  k2: {uniform: {min: 150.0, max: 600.0}}
objective: {r_e_steady_peak.p95: 1.0}
