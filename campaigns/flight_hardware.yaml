# yaml-language-server: $schema=campaign.schema.json
# Hardware campaign: the robustness.yaml dispersions (same keys, same draws) flown through the
# hardware of a 200 kg servicer: sampled-data flight software with latency, saturating and
# lagging thrusters and torquers with scale and misalignment errors, and noisy, biased
# relative navigation. README, "Robustness to hardware", for what it shows.
name: flight_hardware                 # output directory results/flight_hardware/
description: "robustness.yaml's 1000 scenarios through 20 Hz flight software, 60 N / 5 N m actuators and cm-level navigation"
runs: 1000                            # sampled scenarios, each flown by AFT and PD-H-infinity
seed: 1                               # with (run, parameter path) it keys every random stream
success_parameter: target_rate_norm_rad_s   # fig_success_vs_parameter against the tumble rate |w_t| [rad/s]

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
  step_s: 0.005                       # [s] RK4 step of the truth model; README "Robustness to hardware" for the step study (within 0.1% of 1.25 ms)
  final_window_s: 10.0                # [s] steady-state window at the end of the horizon

bands:                                # settling bands: the paper's AFT precision (Table 2), as in robustness.yaml
  q_e: 5.0e-3
  w_e_rad_s: 2.0e-3
  r_e_m: 0.09
  v_e_m_s: 0.05

flight_software:
  rate_hz: 20.0                       # [Hz] proximity GNC cycle; 10-20 Hz is the usual range for rendezvous flight software
  latency_s: 0.05                     # [s] one control period from measurement to actuation (navigation filter + command output)

actuators:                            # chaser body frame; the command is misaligned, scaled, saturated (per axis, then norm), then lagged
  force_limit_n: [{truncated_normal: {mean: 60.0, std: 1.8, min: 54.0, max: 66.0}}, {truncated_normal: {mean: 60.0, std: 1.8, min: 54.0, max: 66.0}}, {truncated_normal: {mean: 60.0, std: 1.8, min: 54.0, max: 66.0}}]  # [N] three 20 N thrusters per axis direction (22 N class, derated), 3% 1-sigma thrust spread
  torque_limit_nm: [{truncated_normal: {mean: 5.0, std: 0.15, min: 4.5, max: 5.5}}, {truncated_normal: {mean: 5.0, std: 0.15, min: 4.5, max: 5.5}}, {truncated_normal: {mean: 5.0, std: 0.15, min: 4.5, max: 5.5}}]  # [N m] 20 N thrusters on a ~0.25 m effective moment arm, 3% spread
  lag_s: {uniform: {min: 0.01, max: 0.03}}      # [s] valve opening and driver response, 10-30 ms
  force_scale_error: [{normal: {mean: 0.0, std: 0.02}}, {normal: {mean: 0.0, std: 0.02}}, {normal: {mean: 0.0, std: 0.02}}]    # [-] 2% 1-sigma thrust calibration error per axis
  torque_scale_error: [{normal: {mean: 0.0, std: 0.02}}, {normal: {mean: 0.0, std: 0.02}}, {normal: {mean: 0.0, std: 0.02}}]   # [-]
  force_misalignment_deg: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.3, 0.3, 0.3]}}    # [deg] thruster mounting and plume misalignment, 0.3 deg per axis
  torque_misalignment_deg: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.3, 0.3, 0.3]}}   # [deg]

navigation:                           # 1-sigma white noise per control instant plus a constant per-run bias of the same order
  relative_position_m: {noise_std: [0.015, 0.015, 0.015], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.01, 0.01, 0.01]}}}              # [m] lidar / vision pose at 10 m range: 1-2 cm
  relative_velocity_m_s: {noise_std: [0.001, 0.001, 0.001], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.0005, 0.0005, 0.0005]}}}    # [m/s] filtered relative velocity, 1 mm/s
  relative_attitude_deg: {noise_std: [0.2, 0.2, 0.2], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.1, 0.1, 0.1]}}}                    # [deg] pose estimate of a non-cooperative target, 0.1-0.3 deg
  relative_rate_rad_s: {noise_std: [1.0e-4, 1.0e-4, 1.0e-4], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [5.0e-5, 5.0e-5, 5.0e-5]}}}   # [rad/s] differentiated pose, 1e-4 rad/s
  chaser_rate_rad_s: {noise_std: [1.0e-4, 1.0e-4, 1.0e-4], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [2.0e-5, 2.0e-5, 2.0e-5]}}}     # [rad/s] gyro noise at 20 Hz and residual bias after calibration
  chaser_velocity_m_s: {noise_std: [0.001, 0.001, 0.001], bias: {normal_vector: {mean: [0.0, 0.0, 0.0], std: [0.0005, 0.0005, 0.0005]}}}      # [m/s] navigation velocity, 1 mm/s

thresholds:                           # CI gates (exit code 1 if any fails): README "Robustness to hardware" for the measured values
  - {controller: pd_hinf, metric: q_e_settle_s, stat: settled_fraction, min: 0.40}   # PD-H-inf holds the attitude band in slow tumbles (46.8% overall)
  - {controller: aft, metric: r_e_settle_s, stat: settled_fraction, min: 0.14}       # AFT reaches the docking point where the thrust allows (18.7%)
  - {controller: aft, metric: force_peak_n, stat: max, max: 114.4}                   # [N] the actuator contract: |f| <= 66 N x sqrt(3), the largest per-axis limit drawn
  - {controller: pd_hinf, metric: torque_peak_nm, stat: max, max: 9.53}              # [N m] |tau| <= 5.5 N m x sqrt(3)
