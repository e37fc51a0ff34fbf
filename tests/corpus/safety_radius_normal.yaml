# Paper case 1: the Table 1 scenario under the state-dependent disturbance (Figs. 3-6, Table 2).
# Units are in the key names; vectors are [x, y, z] in the named body's own frame.
name: paper_case1                     # names the output directory results/<name>/
description: "Table 1 initial state, state-dependent disturbance (paper Case 1)"

chaser:
  mass_kg: 200.0                      # true chaser mass m (hidden from the AFT controller)
  inertia_kgm2:                       # true chaser inertia J about the mass centre, chaser frame
    - [75.0, -28.1, -28.1]
    - [-28.1, 75.0, -28.1]
    - [-28.1, -28.1, 75.0]
  position_m: [10.0, 10.0, 10.0]      # r(0): inertial position of the mass centre, chaser-frame components
  velocity_m_s: [0.0, 0.0, 0.0]       # v(0): inertial velocity, chaser-frame components
  attitude_q: [0.06, 0.69, 0.06, -0.72]  # [q1, q2, q3, s](0), scalar-last, chaser to inertial; normalised on load
  rate_rad_s: [0.0, 0.0, 0.0]         # w(0): body rate, chaser frame

target:
  mass_kg: 300.0                      # m_t (the torque-free target's translation does not depend on it)
  inertia_kgm2:                       # J_t, target frame (hidden from both controllers)
    - [50.0, 0.0, 0.0]
    - [0.0, 275.0, 0.0]
    - [0.0, 0.0, 275.0]
  position_m: [3.0, 3.0, 3.0]         # r_t(0), target-frame components
  velocity_m_s: [0.0, 0.0, 0.0]       # v_t(0), target-frame components
  attitude_q: [0.2, 0.1, 0.3, -0.93]  # [q_t, s_t](0), scalar-last; normalised on load
  rate_rad_s: [0.2, 0.2, 0.2]         # w_t(0), target frame: the tumble
  docking_offset_m: [0.0, 5.0, 0.0]   # p_t: docking point relative to the target mass centre, target frame (known to the chaser)

disturbance:
  model: state_dependent              # state_dependent (Case 1: scaled by 1 + |v|^2 and 1 + |w|^2) or bounded (Case 2)
  force:                              # d_f = (1 + |v|^2) [a1 cos(w t + phi), a2 sin(w t + phi), a3 sin(w t + phi)]
    amplitude_n: [0.2, 0.5, 0.3]      # a, chaser frame [N]
    frequency_rad_s: 1.0              # w
    phase_rad: 0.0                    # phi
  torque:                             # d_tau = (1 + |w|^2) [a1 cos(w t + phi), a2 sin(...), a3 sin(...)]
    amplitude_nm: [0.2, 0.5, 0.3]     # a, chaser frame [N m]
    frequency_rad_s: 1.0              # w
    phase_rad: 0.0                    # phi

controllers:
  aft:                                # adaptive finite-time controller, eqs. (23)-(30); omitted gains take the paper's values
    gains:
      k1: 700.0                       # attitude stiffness, eq. (23)
      k2: 300.0                       # finite-time rate gain, eq. (23)
      k3: 500.0                       # finite-time velocity gain, eq. (24)
      k4: 500.0                       # linear velocity gain, eq. (24)
      rho1: 500.0                     # position stiffness, eq. (24)
      alpha: 0.6                      # finite-time exponent, 0 < alpha < 1
      sigma1: 0.03                    # chi = 1 + sigma1 - exp(-sigma2 t), 0 < sigma1 < 1
      sigma2: 0.1                     # chi rate [1/s]
      b1: 1.0                         # theta_hat law (25); b1 b2 >= 1
      b2: 1.0                         # theta_hat leakage
      delta1: 100.0                   # m_hat law (26); delta1 delta2 >= 1
      delta2: 10.0                    # m_hat leakage; delta1 delta2 = 1000/s also sets the RK4 step limit
      beta1: 0.5                      # vartheta_hat law (27); beta1 beta3 >= 1
      beta2: 10.0                     # tanh slope on w_e, eqs. (23), (27)
      beta3: 20.0                     # vartheta_hat leakage
      beta4: 0.5                      # eta_hat law (28); beta4 beta6 >= 1
      beta5: 500.0                    # tanh slope on v_e, eqs. (24), (28)
      beta6: 10.0                     # eta_hat leakage
      eps1: 1000.0                    # c1_hat leakage (29), >= 1; sets the RK4 step limit 2.785 ms
      eps2: 500.0                     # c1_hat gain (29)
      eps4: 0.5                       # eps3 = eps4 / (1 + psi1)
      eps5: 1000.0                    # c2_hat leakage (30), >= 1
      eps6: 500.0                     # c2_hat gain (30)
      eps8: 0.5                       # eps7 = eps8 / (1 + psi2)
    initial_estimates:                # the paper starts every estimate at zero
      theta_hat_kgm2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # [J11, J22, J33, J23, J13, J12] estimate
      m_hat_kg: 0.0                   # mass estimate
      vartheta_hat: 0.0               # [kg m^2] estimate of |J| |J_t^-1| |J_t|
      eta_hat: 0.0                    # [kg] estimate of m |J_t^-1| |J_t| = m cond(J_t) (corrected eq. 22)
      c1_hat: 0.0                     # torque disturbance bound estimate
      c2_hat: 0.0                     # force disturbance bound estimate
  pd_hinf:                            # PD-type H-infinity baseline of section 4
    gains:
      a2: 1.0                         # f = -(1/a2)(kp1 r_e + kd1 v_e)
      b3: 1.0                         # tau = -(1/b3)(K_qe q_e + kd2 w_e)
      kp1: 500.0                      # position gain [N/m]
      kd1: 500.0                      # velocity gain [N s/m]
      kp2: 700.0                      # K_qe = (s_e I - q_e^x) kp2 + kp3 (1 - s_e) I
      kp3: 50.0                       # see kp2
      kd2: 300.0                      # rate gain [N m s/rad]

sim:
  horizon_s: 40.0                     # simulated duration
  step_s: 0.001                       # fixed RK4 step; must divide the horizon and stay under the AFT stability limit
  final_window_s: 10.0                # window of the steady-state peak and rms, at the end of the horizon
  trace_step_s: 0.01                  # spacing of trace.parquet rows (a multiple of step_s)
  divergence:                         # sanity bounds: past any of them a run is 'diverged'
    r_e_m: 1.0e+4                      # |r_e| bound
    v_e_m_s: 1.0e+3                    # |v_e| bound
    w_e_rad_s: 50.0                   # |w_e| bound

bands:                                # settling bands (the paper's AFT precision column, used for both controllers)
  q_e: 5.0e-3                         # max_i |q_e,i|
  w_e_rad_s: 2.0e-3                   # max_i |w_e,i|
  r_e_m: 0.09                         # max_i |r_e,i|
  v_e_m_s: 0.05                       # max_i |v_e,i|

safety: {keep_out_radius_m: {normal: {mean: 4.0, std: 0.1}}}
