# yaml-language-server: $schema=campaign.schema.json
# Smoke campaign for CI and the tests: few runs, every kind of dispersion, two gates.
# Same keys as paper_case1.yaml (see there for each key's meaning) plus runs, seed and thresholds.
name: ci_smoke                        # output directory results/ci_smoke/
description: "8 dispersed runs of paper case 1, every distribution form once"
runs: 8                               # sampled scenarios; each is flown by every controller
seed: 20261213                        # with (run, parameter path) it keys every random stream

chaser:
  mass_kg: {truncated_normal: {mean: 200.0, std: 10.0, min: 170.0, max: 230.0}}  # exact inverse-CDF draw, never clipped
  inertia_kgm2:                       # realisable by construction: principal second moments log-normal, axes tilted
    nominal: [[75.0, -28.1, -28.1], [-28.1, 75.0, -28.1], [-28.1, -28.1, 75.0]]  # paper J (non-diagonal)
    principal_std_pct: 5.0            # log-normal sigma of the principal second moments [%]
    axis_std_deg: 2.0                 # std of the principal-axis tilt [deg]
    scale_with_mass: true             # multiply by drawn mass / nominal mass
  position_m: {normal_vector: {mean: [10.0, 10.0, 10.0], std: [0.5, 0.5, 0.5]}}  # one stream for the whole vector
  velocity_m_s: [0.0, {normal: {mean: 0.0, std: 0.01}}, 0.0]                      # per element: numbers or distributions
  attitude_q: {about: [0.06, 0.69, 0.06, -0.72], angle_std_deg: 5.0}              # rotation vector ~ N(0, sigma^2 I) per axis, composed with q; angle RMS sqrt(3) sigma
  rate_rad_s: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.005, 0.005, 0.005]}}

target:
  mass_kg: {log_normal: {median: 300.0, sigma: 0.1}}   # median * exp(sigma z)
  inertia_kgm2:
    nominal: [[50.0, 0.0, 0.0], [0.0, 275.0, 0.0], [0.0, 0.0, 275.0]]
    principal_std_pct: 10.0
    axis_std_deg: 5.0
    scale_with_mass: false
  position_m: [3.0, 3.0, 3.0]         # fixed
  velocity_m_s: [0.0, 0.0, 0.0]
  attitude_q: {about: [0.2, 0.1, 0.3, -0.93], max_angle_deg: 30.0}   # Haar measure within 30 deg of q
  rate_rad_s: {direction: uniform_sphere, magnitude: {uniform: {min: 0.2, max: 0.4}}}  # tumble: random axis, uniform speed [rad/s]
  docking_offset_m: [0.0, 5.0, 0.0]

disturbance:
  model: state_dependent              # paper Case 1
  force:
    amplitude_n: [{uniform: {min: 0.1, max: 0.3}}, 0.5, 0.3]   # [N]
    frequency_rad_s: {choice: [0.5, 1.0, 2.0]}                  # one of the values, equally likely
    phase_rad: {uniform: {min: 0.0, max: 6.283185307179586}}
  torque:
    amplitude_nm: [0.2, 0.5, 0.3]     # [N m]
    frequency_rad_s: 1.0
    phase_rad: 0.0

controllers:
  aft: {}                             # the paper's gains and zero initial estimates
  pd_hinf: {}                         # the paper's gains

sim:
  horizon_s: 40.0                     # [s]
  step_s: 0.001                       # [s] RK4 step
  final_window_s: 10.0                # [s] steady-state window at the end

bands:                                # settling bands (the paper's AFT precision)
  q_e: 5.0e-3
  w_e_rad_s: 2.0e-3
  r_e_m: 0.09
  v_e_m_s: 0.05

thresholds:
  - {controller: aft, metric: q_e_settle_s, stat: p95, max: 30.0, confidence: 1.5}
