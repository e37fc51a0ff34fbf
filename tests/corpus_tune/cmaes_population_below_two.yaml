# a CMA-ES generation needs at least two candidates to rank
name: t
base: ../../campaigns/ci_smoke.yaml   # relative to this file
controller: aft
search: {cmaes: {population: 1, generations: 2}}
gains:
  k2: {uniform: {min: 150.0, max: 600.0}}
objective: {r_e_steady_peak.p95: 1.0}
