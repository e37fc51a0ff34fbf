# a range whose min is above its max
name: t
base: ../../campaigns/ci_smoke.yaml   # relative to this file
controller: aft
search: {cmaes: {population: 4, generations: 2}}
gains:
  k2: {uniform: {min: 600.0, max: 150.0}}
objective: {r_e_steady_peak.p95: 1.0}
