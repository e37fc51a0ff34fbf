//! Speed of the closed loop, from one right-hand side to a whole campaign.
//!
//! `CARGO_TARGET_DIR="$HOME/.cache/prox-mc-target" cargo bench --profile dev --bench sim`
//! (the one build profile; criterion's own statistics; `bash benches/estimates.sh` lists
//! the means). The README's "Speed and memory" table is
//! copied from its output. Benchmarks never run as tests.
//!
//! - `rhs/aft`, `rhs/pd_hinf`: one evaluation of the closed-loop derivative (truth model
//!   of both bodies, relative errors, controller, adaptive laws) at the paper-case-1
//!   initial state [ns];
//! - `rk4_step/*`: one RK4 step (four derivatives and the projection);
//! - `run/*`: one 40 s paper-case-1 run with the metrics, as campaigns fly it;
//! - `campaign/threads_1`, `campaign/threads_all`: `PAIRS` scenario pairs (AFT and PD-H∞
//!   on the same drawn scenario) of campaigns/robustness.yaml on a rayon pool of one
//!   thread and of every core, in lane groups of four as `prox-mc run` flies them
//!   (`*_scalar`: the same runs one by one); criterion's throughput is pairs per second;
//! - `four_runs/*`: four robustness scenarios per controller, one by one and as one lane
//!   group;
//! - `transcendental/*`: four values of `sig^alpha` and of `tanh` by libm and by the
//!   kernels of `prox_mc::transcendental` one at a time, and by one four-lane call.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use prox_mc::campaign::{fly_group, fly_run};
use prox_mc::config::{self, Campaign};
use prox_mc::control::{Aft, ControllerSpec, PdHinf};
use prox_mc::integrate::{Ode, rk4_step};
use prox_mc::scenario::Scenario;
use prox_mc::sim::{ClosedLoop, LANE_GROUP, fly, fly_lanes};
use rayon::prelude::*;
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

/// Scenario pairs per campaign iteration.
const PAIRS: u64 = 24;

fn paper() -> (Campaign, Scenario) {
    let c = config::load(Path::new("campaigns/paper_case1.yaml")).expect("paper case 1 loads");
    let s = c.nominal().expect("a nominal scenario");
    (c, s)
}

fn bench_loop<C: prox_mc::control::Controller>(c: &mut Criterion, name: &str, sys: ClosedLoop<C>, h: f64) {
    let x0 = sys.initial_state();
    c.bench_function(&format!("rhs/{name}"), |b| b.iter(|| black_box(sys.deriv(black_box(0.5), black_box(&x0)))));
    c.bench_function(&format!("rk4_step/{name}"), |b| {
        b.iter(|| {
            let (k1, _) = sys.deriv(0.5, black_box(&x0));
            black_box(rk4_step(&sys, 0.5, black_box(&x0), &k1, h))
        })
    });
}

fn micro(c: &mut Criterion) {
    let (campaign, scenario) = paper();
    let p_t = scenario.docking_offset_t_m;
    let h = campaign.sim.step_s;
    for spec in &campaign.controllers {
        match *spec {
            ControllerSpec::Aft { gains, initial } => {
                bench_loop(c, "aft", ClosedLoop::new(&scenario, Aft::new(gains, initial, p_t)), h)
            }
            ControllerSpec::PdHinf { gains } => {
                bench_loop(c, "pd_hinf", ClosedLoop::new(&scenario, PdHinf::new(gains)), h)
            }
        }
    }
}

fn runs(c: &mut Criterion) {
    let (campaign, scenario) = paper();
    let mut g = c.benchmark_group("run");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    for spec in &campaign.controllers {
        g.bench_function(spec.kind().name(), |b| b.iter(|| black_box(fly(0, &scenario, spec, &campaign.sim))));
    }
    g.finish();
}

fn campaign(c: &mut Criterion) {
    let campaign = config::load(Path::new("campaigns/robustness.yaml")).expect("robustness loads");
    let mut g = c.benchmark_group("campaign");
    g.sample_size(10).measurement_time(Duration::from_secs(20)).throughput(Throughput::Elements(PAIRS));
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (label, threads) in [("threads_1", 1), ("threads_all", all)] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
        // What `prox-mc run` does: whole lane groups of four runs to rayon.
        g.bench_function(label, |b| {
            b.iter_batched(
                || (),
                |()| {
                    pool.install(|| {
                        let groups = (0..PAIRS).step_by(LANE_GROUP).collect::<Vec<_>>();
                        groups.into_par_iter().map(|r| fly_group(&campaign, r..r + LANE_GROUP as u64)).count()
                    })
                },
                BatchSize::PerIteration,
            )
        });
        // The same runs one by one (the scalar path), for comparison.
        g.bench_function(format!("{label}_scalar"), |b| {
            b.iter_batched(
                || (),
                |()| pool.install(|| (0..PAIRS).into_par_iter().map(|run| fly_run(&campaign, run)).count()),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

/// Four robustness scenarios per controller: flown one by one (scalar) and as one lane
/// group (four SIMD lanes in lockstep, bit-identical results).
fn lanes(c: &mut Criterion) {
    let campaign = config::load(Path::new("campaigns/robustness.yaml")).expect("robustness loads");
    let drawn: Vec<(u64, Scenario)> =
        (0..4).map(|r| (r, campaign.spec.draw(campaign.seed, r).expect("robustness draws"))).collect();
    let runs: Vec<(u64, &Scenario)> = drawn.iter().map(|(r, s)| (*r, s)).collect();
    let mut g = c.benchmark_group("four_runs");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for spec in &campaign.controllers {
        let name = spec.kind().name();
        g.bench_function(format!("{name}/scalar"), |b| {
            b.iter(|| {
                for (r, s) in &runs {
                    black_box(fly(*r, s, spec, &campaign.sim));
                }
            })
        });
        g.bench_function(format!("{name}/lanes"), |b| b.iter(|| black_box(fly_lanes(&runs, spec, &campaign.sim))));
    }
    g.finish();
}

fn transcendental(c: &mut Criterion) {
    use prox_mc::lanes::{Real, WideF64x4};
    use prox_mc::transcendental::{sig_alpha, tanh};
    let x = [3.1e-4, -2.2e-2, 0.7, -1.9];
    let lanes = WideF64x4::from_lanes(|i| x[i]);
    let mut g = c.benchmark_group("transcendental");
    g.bench_function("sig_alpha/libm_x4", |b| {
        b.iter(|| black_box(black_box(x).map(|v: f64| v.signum() * v.abs().powf(0.6))))
    });
    g.bench_function("sig_alpha/kernel_x4", |b| b.iter(|| black_box(black_box(x).map(|v| sig_alpha(v, 0.6)))));
    g.bench_function("sig_alpha/kernel_lanes", |b| b.iter(|| black_box(sig_alpha(black_box(lanes), 0.6))));
    g.bench_function("tanh/libm_x4", |b| b.iter(|| black_box(black_box(x).map(|v: f64| (10.0 * v).tanh()))));
    g.bench_function("tanh/kernel_x4", |b| b.iter(|| black_box(black_box(x).map(|v| tanh(10.0 * v)))));
    g.bench_function("tanh/kernel_lanes", |b| {
        b.iter(|| black_box(tanh(black_box(lanes) * WideF64x4::splat_f64(10.0))))
    });
    g.finish();
}

criterion_group!(benches, micro, runs, campaign, lanes, transcendental);
criterion_main!(benches);
