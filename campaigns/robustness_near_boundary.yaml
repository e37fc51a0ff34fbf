# yaml-language-server: $schema=campaign.schema.json
# Robustness campaign with a gate near its boundary (README, "Gates a reviewer can sign").
# Robustness campaign: realistic dispersions of every mass, inertia, initial state, target
# tumble and disturbance around paper case 1, flown by both controllers on the same scenarios.
# Same keys as paper_case1.yaml (see there for each key's meaning) plus runs, seed and thresholds.
name: robustness_near_boundary        # output directory results/robustness_near_boundary/
description: "robustness_decided.yaml plus a gate at its boundary: the honest undecided case"
runs: {max: 1000, until: decided}     # look at the gates after every 256-run chunk; stop when all are decided
seed: 1                               # with (run, parameter path) it keys every random stream

chaser:
  mass_kg: {truncated_normal: {mean: 200.0, std: 10.0, min: 170.0, max: 230.0}}  # [kg] 5% 1-sigma, +-15% hard limits (propellant load)
  inertia_kgm2:                       # [kg m^2] around the paper's J
    nominal: [[75.0, -28.1, -28.1], [-28.1, 75.0, -28.1], [-28.1, -28.1, 75.0]]
    principal_std_pct: 5.0            # [%] log-normal spread of the principal second moments
    axis_std_deg: 2.0                 # [deg] principal-axis tilt
    scale_with_mass: true             # inertia follows the drawn mass
  position_m: {normal_vector: {mean: [10.0, 10.0, 10.0], std: [1.0, 1.0, 1.0]}}   # [m] hand-over point from far-range guidance
  velocity_m_s: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.02, 0.02, 0.02]}} # [m/s] residual drift
  attitude_q: {about: [0.06, 0.69, 0.06, -0.72], angle_std_deg: 10.0}             # rotation vector ~ N(0, (10 deg)^2 I) about the paper's q: per-axis sigma, so the angle is Maxwell with RMS sqrt(3) x 10 = 17.3 deg
  rate_rad_s: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.01, 0.01, 0.01]}}   # [rad/s] residual body rate

target:
  mass_kg: {log_normal: {median: 300.0, sigma: 0.1}}    # [kg] poorly known derelict
  inertia_kgm2:
    nominal: [[50.0, 0.0, 0.0], [0.0, 275.0, 0.0], [0.0, 0.0, 275.0]]
    principal_std_pct: 10.0           # [%]
    axis_std_deg: 5.0                 # [deg]
    scale_with_mass: true
  position_m: {normal_vector: {mean: [3.0, 3.0, 3.0], std: [0.5, 0.5, 0.5]}}      # [m]
  velocity_m_s: [{normal: {mean: 0.0, std: 0.01}}, {normal: {mean: 0.0, std: 0.01}}, {normal: {mean: 0.0, std: 0.01}}]  # [m/s] per element
  attitude_q: {uniform_so3: true}     # unknown attitude: uniform over all rotations (Haar measure)
  rate_rad_s: {direction: uniform_sphere, magnitude: {uniform: {min: 0.1, max: 0.45}}}  # [rad/s] tumble about a random axis (paper: 0.35)
  docking_offset_m: [{normal: {mean: 0.0, std: 0.01}}, {truncated_normal: {mean: 5.0, std: 0.02, min: 4.95, max: 5.05}}, {normal: {mean: 0.0, std: 0.01}}]  # [m] p_t knowledge error

disturbance:
  model: state_dependent              # paper Case 1
  force:
    amplitude_n: [{uniform: {min: 0.1, max: 0.3}}, {uniform: {min: 0.25, max: 0.75}}, {uniform: {min: 0.15, max: 0.45}}]  # [N] paper value +-50%
    frequency_rad_s: {uniform: {min: 0.5, max: 2.0}}                 # [rad/s]
    phase_rad: {uniform: {min: 0.0, max: 6.283185307179586}}         # [rad]
  torque:
    amplitude_nm: [{uniform: {min: 0.1, max: 0.3}}, {uniform: {min: 0.25, max: 0.75}}, {uniform: {min: 0.15, max: 0.45}}]  # [N m]
    frequency_rad_s: {choice: [0.5, 1.0, 2.0]}                       # [rad/s] one of three, equally likely
    phase_rad: {uniform: {min: 0.0, max: 6.283185307179586}}

controllers:
  aft: {}                             # the paper's gains, zero initial estimates
  pd_hinf: {}                         # the paper's gains

sim:
  horizon_s: 40.0                     # [s]
  step_s: 0.001                       # [s] RK4 step (the AFT limit is 2.785 ms)
  final_window_s: 10.0                # [s] steady-state window at the end of the horizon
  traces: {keep: failed, max_runs: 50}   # traces.parquet and fig_ensemble_*: the first 50 runs in which a controller failed, the band from 50 evenly spaced runs

bands:                                # settling bands: the paper's AFT precision (Table 2)
  q_e: 5.0e-3
  w_e_rad_s: 2.0e-3
  r_e_m: 0.09
  v_e_m_s: 0.05

thresholds:                           # robustness.yaml's gates, each with a one-sided 95% confidence (README, "Gates a reviewer can sign")
  - {controller: aft, metric: q_e_settle_s, stat: settled_fraction, min: 0.85, confidence: 0.95}  # attitude settles in at least 85% of runs
  - {controller: aft, metric: w_e_settle_s, stat: settled_fraction, min: 0.95, confidence: 0.95}  # rate settles in at least 95% of runs
  - {controller: aft, metric: q_e_steady_peak, stat: p99, max: 0.012, confidence: 0.95}            # [-] attitude precision, 99th percentile
  - {controller: aft, metric: r_e_steady_peak, stat: p95, max: 0.25, confidence: 0.95}             # [m] position precision, 95th percentile
  - {controller: aft, metric: force_peak_n, stat: max, max: 2.0e+4, confidence: 0.95, coverage: 0.99}  # [N] force demand within the limit in 99% of runs
  - {controller: aft, metric: r_e_settle_s, stat: settled_fraction, min: 0.78, confidence: 0.95}  # position settles in 78% of runs: robustness.yaml measures 78.4%, so no 1000 runs decide it
