//! One drawn scenario as a fixed campaign file (`prox-mc replay --as-yaml`): the resolved
//! campaign with every dispersed value replaced by the value run N drew, so that
//! `prox-mc sim` flies run N to the same bits.
//!
//! Every value is written in Rust's shortest round-trip form, which the reader parses
//! back to the same double. The inertia is written as its tensor (the drawn tensor is
//! symmetric, and `Inertia::new` of a symmetric tensor is the same computation on the
//! same numbers); an attitude as its drawn unit quaternion, which loading keeps bit for
//! bit (`Checker::quaternion`). Navigation noise is drawn inside the flight from streams
//! keyed by the run, so the file sets `navigation.noise_run` to N. The campaign seed is
//! kept for the same reason.

use super::raw::*;
use crate::scenario::Scenario;
use nalgebra::Vector3;

fn fixed(x: f64) -> RawScalar {
    RawScalar::Fixed(x)
}

fn vec3(v: &Vector3<f64>) -> RawVec3 {
    RawVec3::Elements([fixed(v[0]), fixed(v[1]), fixed(v[2])])
}

fn body(
    mass: &mut RawScalar,
    inertia: &mut RawInertia,
    vectors: [&mut RawVec3; 3],
    attitude: &mut RawAttitude,
    mp: &crate::dynamics::MassProperties,
    x: &crate::dynamics::BodyState,
) {
    *mass = fixed(mp.mass_kg);
    let j = mp.inertia.matrix();
    *inertia = RawInertia::Fixed([0, 1, 2].map(|r| [j[(r, 0)], j[(r, 1)], j[(r, 2)]]));
    let [position, velocity, rate] = vectors;
    (*position, *velocity, *rate) = (vec3(&x.r_b), vec3(&x.v_b), vec3(&x.w_b));
    let q = &x.q_bi.coords;
    *attitude = RawAttitude::Fixed([q[0], q[1], q[2], q[3]]);
}

/// The fixed campaign of run `run` of `resolved`, whose drawn scenario is `sc`: one run,
/// the same seed, controllers, sim options, bands and gates, every dispersed value fixed.
pub fn fixed_campaign(resolved: &RawCampaign, sc: &Scenario, run: u64) -> RawCampaign {
    let mut c = resolved.clone();
    c.description = Some(format!(
        "run {run} of {} (seed {}), every drawn value fixed by prox-mc replay --as-yaml",
        resolved.name, resolved.seed
    ));
    c.name = format!("{}_run{run}", resolved.name);
    c.runs = super::raw::RawRuns::Fixed(1);
    let ch = &mut c.chaser;
    body(
        &mut ch.mass_kg,
        &mut ch.inertia_kgm2,
        [&mut ch.position_m, &mut ch.velocity_m_s, &mut ch.rate_rad_s],
        &mut ch.attitude_q,
        &sc.chaser,
        &sc.chaser0,
    );
    let tg = &mut c.target;
    body(
        &mut tg.mass_kg,
        &mut tg.inertia_kgm2,
        [&mut tg.position_m, &mut tg.velocity_m_s, &mut tg.rate_rad_s],
        &mut tg.attitude_q,
        &sc.target,
        &sc.target0,
    );
    tg.docking_offset_m = vec3(&sc.docking_offset_t_m);
    let d = &sc.disturbance;
    c.disturbance.force.amplitude_n = vec3(&d.force.amplitude);
    c.disturbance.force.frequency_rad_s = fixed(d.force.frequency_rad_s);
    c.disturbance.force.phase_rad = fixed(d.force.phase_rad);
    c.disturbance.torque.amplitude_nm = vec3(&d.torque.amplitude);
    c.disturbance.torque.frequency_rad_s = fixed(d.torque.frequency_rad_s);
    c.disturbance.torque.phase_rad = fixed(d.torque.phase_rad);

    let hw = &sc.hardware;
    if let (Some(raw), Some(f)) = (&mut c.flight_software, &hw.flight_software) {
        raw.rate_hz = fixed(f.rate_hz);
        raw.latency_s = fixed(f.latency_s);
    }
    if let (Some(raw), Some(a)) = (&mut c.actuators, &hw.actuators) {
        raw.force_limit_n = vec3(&a.force_limit_n);
        raw.torque_limit_nm = vec3(&a.torque_limit_nm);
        raw.force_norm_limit_n = a.force_norm_limit_n.is_finite().then(|| fixed(a.force_norm_limit_n));
        raw.torque_norm_limit_nm = a.torque_norm_limit_nm.is_finite().then(|| fixed(a.torque_norm_limit_nm));
        raw.lag_s = fixed(a.lag_s);
        raw.force_scale_error = vec3(&a.force_scale_error);
        raw.torque_scale_error = vec3(&a.torque_scale_error);
        raw.force_misalignment_deg = vec3(&a.force_misalignment_deg);
        raw.torque_misalignment_deg = vec3(&a.torque_misalignment_deg);
    }
    if let (Some(raw), Some(n)) = (&mut c.navigation, &hw.navigation) {
        let slots = raw.channels_mut();
        for (slot, ch) in slots.into_iter().zip(&n.channels) {
            if let Some(slot) = slot {
                slot.noise_std = vec3(&ch.noise_std);
                slot.bias = vec3(&ch.bias);
            }
        }
        raw.noise_run = Some(n.run);
    }
    if let Some(raw) = &mut c.safety {
        // a key left out takes a default computed from the fixed values (|p_t|): keep it
        raw.keep_out_radius_m = raw.keep_out_radius_m.as_ref().map(|_| fixed(sc.safety.keep_out_radius_m));
        raw.corridor_half_angle_deg =
            raw.corridor_half_angle_deg.as_ref().map(|_| fixed(sc.safety.corridor_half_angle_deg));
    }
    // The sim table and trace of one run; a fixed file has no ensemble to trace.
    c.sim.traces = None;
    c
}
