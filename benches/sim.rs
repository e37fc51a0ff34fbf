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
//!   kernels of `prox_mc::transcendental` one at a time, and by one four-lane call;
//! - `command/aft_lanes`, `command/aft_pair`: one AFT command (eqs. 23-30) on four lanes
//!   (`WideF64x4`) and on eight as two interleaved groups (`lanes::Pair`), on fixed
//!   mid-manoeuvre inputs, in the x86-64-v3 code the library is built as (the README's
//!   cycles per call of the AFT command);
//! - `machine/*` (x86-64 only): what this core can issue, for the README's arithmetic of
//!   the throughput target. `dependent_adds_1000`: 1,000 integer additions, each waiting
//!   for the last (one cycle each), so its time is 1,000 cycles and gives the clock the
//!   loop runs at; `sse2_mul_add_1000`: 1,000 iterations of 8 `mulpd` and 6 `addpd` on
//!   14 independent registers (enough chains to cover their latencies), so its time gives
//!   the packed-double arithmetic instructions the core retires per cycle;
//!   `avx_mul_add_1000`, `avx512_mul_add_1000`: the same on 256-bit and 512-bit
//!   registers, where the CPU has AVX and AVX-512F.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use prox_mc::campaign::Campaign;
use prox_mc::campaign::{fly_group, fly_run};
use prox_mc::config;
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
        // What `prox-mc run` does: whole lane groups (sim::LANE_GROUP runs) to rayon.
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

/// Eight robustness scenarios per controller: flown one by one (scalar), as two lane
/// groups of four, and as one group of eight (two four-lane groups interleaved), with
/// bit-identical results; `four_runs/*/lanes` is the first four as one group of four.
fn lanes(c: &mut Criterion) {
    let campaign = config::load(Path::new("campaigns/robustness.yaml")).expect("robustness loads");
    let drawn: Vec<(u64, Scenario)> =
        (0..8).map(|r| (r, campaign.spec.draw(campaign.seed, r).expect("robustness draws"))).collect();
    let eight: Vec<(u64, &Scenario)> = drawn.iter().map(|(r, s)| (*r, s)).collect();
    let mut g = c.benchmark_group("eight_runs");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for spec in &campaign.controllers {
        let name = spec.kind().name();
        g.bench_function(format!("{name}/fours"), |b| {
            b.iter(|| {
                for four in eight.chunks(4) {
                    black_box(fly_lanes(four, spec, &campaign.sim));
                }
            })
        });
        g.bench_function(format!("{name}/eight"), |b| b.iter(|| black_box(fly_lanes(&eight, spec, &campaign.sim))));
    }
    g.finish();
    let drawn = &drawn[..4];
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

fn command(c: &mut Criterion) {
    use nalgebra::{Matrix3, Quaternion, SVector, Vector3};
    use prox_mc::control::{AftGains, Controller, Measurement};
    use prox_mc::lanes::{Pair, Real, WideF64x4};
    /// The same inputs on four lanes of `T`'s group, lane `i` scaled by `1 + i / 10`.
    fn inputs<T: Real>() -> (Aft<T>, Measurement<T>, SVector<T, 11>) {
        let w = |a: f64| T::from_lanes(|i| a * (1.0 + (i % 4) as f64 / 10.0));
        let v = |a: f64, b: f64, c: f64| Vector3::new(w(a), w(b), w(c));
        let q = Quaternion::new(w(0.9), w(0.1), w(0.2), w(0.3));
        let m = Measurement {
            t_s: 1.0,
            r_b: v(1.0, 2.0, 3.0),
            v_b: v(0.1, 0.2, 0.3),
            q_bi: q,
            w_b: v(0.01, 0.02, 0.03),
            q_e: q,
            n: Matrix3::from_fn(|r, c| w((r * 3 + c) as f64 * 0.1)),
            r_e: v(0.5, 0.4, 0.3),
            v_e: v(0.05, 0.04, 0.03),
            w_e: v(0.005, 0.004, 0.003),
        };
        let a = SVector::<T, 11>::from_fn(|r, _| w(r as f64));
        (Aft::new(AftGains::default(), Default::default(), v(1.0, 0.5, 0.2)), m, a)
    }
    let mut g = c.benchmark_group("command");
    let (aft, m, a) = inputs::<WideF64x4>();
    g.bench_function("aft_lanes", |b| b.iter(|| black_box(aft.command(black_box(&m), black_box(&a)))));
    let (aft, m, a) = inputs::<Pair<WideF64x4>>();
    g.bench_function("aft_pair", |b| b.iter(|| black_box(aft.command(black_box(&m), black_box(&a)))));
    g.finish();
}

/// 1,000 dependent 64-bit register additions (ten per iteration of a counted loop whose
/// own `dec`/`jnz` run beside them): 1,000 cycles. Register plus register, since recent
/// cores fold chains of `add reg, imm` at rename (measured: 65 ns per 1,000 here).
#[cfg(target_arch = "x86_64")]
fn dependent_adds_1000(x: u64, y: u64) -> u64 {
    let (mut x, mut i) = (x, 100u64);
    // SAFETY: register-only arithmetic on the two operands; no memory, no stack.
    unsafe {
        std::arch::asm!(
            "2:",
            ".rept 10",
            "add {x}, {y}",
            ".endr",
            "dec {i}",
            "jnz 2b",
            x = inout(reg) x,
            y = in(reg) y,
            i = inout(reg) i,
            options(nomem, nostack),
        );
    }
    black_box(i);
    x
}

/// 1,000 iterations of 8 `mulpd` (by 1.0) and 6 `addpd` (of 0.0) on 14 independent
/// registers: 14,000 packed-double instructions, 28,000 flops, values unchanged.
#[cfg(target_arch = "x86_64")]
fn sse2_mul_add_1000(one: f64) {
    use std::arch::x86_64::{__m128d, _mm_set1_pd};
    // SAFETY: SSE2 is part of the x86-64 baseline.
    let one: __m128d = unsafe { _mm_set1_pd(one) };
    // In an AVX build the surrounding code leaves the upper halves of the ymm registers
    // in use, and legacy SSE instructions then wait on them (measured: 1.72 against
    // 1.34 µs); clear them first, as compiled AVX code does before calling SSE code.
    #[cfg(target_feature = "avx")]
    // SAFETY: `vzeroupper` only clears the upper halves of ymm0-15, all declared
    // clobbered (explicitly: on Windows the C ABI keeps xmm6-15).
    unsafe {
        std::arch::asm!(
            "vzeroupper",
            out("ymm0") _, out("ymm1") _, out("ymm2") _, out("ymm3") _, out("ymm4") _, out("ymm5") _,
            out("ymm6") _, out("ymm7") _, out("ymm8") _, out("ymm9") _, out("ymm10") _, out("ymm11") _,
            out("ymm12") _, out("ymm13") _, out("ymm14") _, out("ymm15") _,
            options(nomem, nostack),
        );
    }
    // SAFETY: register-only arithmetic; every register written is declared clobbered.
    unsafe {
        std::arch::asm!(
            "movapd xmm0, {one}", "movapd xmm1, {one}", "movapd xmm2, {one}", "movapd xmm3, {one}",
            "movapd xmm4, {one}", "movapd xmm5, {one}", "movapd xmm6, {one}", "movapd xmm7, {one}",
            "xorpd xmm8, xmm8", "xorpd xmm9, xmm9", "xorpd xmm10, xmm10", "xorpd xmm11, xmm11",
            "xorpd xmm12, xmm12", "xorpd xmm13, xmm13", "xorpd xmm15, xmm15",
            "mov {i}, 1000",
            "2:",
            "mulpd xmm0, {one}", "addpd xmm8, xmm15", "mulpd xmm1, {one}", "addpd xmm9, xmm15",
            "mulpd xmm2, {one}", "addpd xmm10, xmm15", "mulpd xmm3, {one}", "addpd xmm11, xmm15",
            "mulpd xmm4, {one}", "addpd xmm12, xmm15", "mulpd xmm5, {one}", "addpd xmm13, xmm15",
            "mulpd xmm6, {one}", "mulpd xmm7, {one}",
            "dec {i}",
            "jnz 2b",
            one = in(xmm_reg) one,
            i = out(reg) _,
            out("xmm0") _, out("xmm1") _, out("xmm2") _, out("xmm3") _, out("xmm4") _,
            out("xmm5") _, out("xmm6") _, out("xmm7") _, out("xmm8") _, out("xmm9") _,
            out("xmm10") _, out("xmm11") _, out("xmm12") _, out("xmm13") _, out("xmm15") _,
            options(nomem, nostack),
        );
    }
}

/// The same 14,000 instructions as [`sse2_mul_add_1000`] on 256-bit registers (`vmulpd`,
/// `vaddpd`, four doubles each): 56,000 flops.
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn avx_mul_add_1000(one: f64) {
    use std::arch::x86_64::{__m256d, _mm256_set1_pd};
    let one: __m256d = _mm256_set1_pd(one);
    // SAFETY: register-only arithmetic; every register written is declared clobbered.
    unsafe {
        std::arch::asm!(
            "vmovapd ymm0, {one}", "vmovapd ymm1, {one}", "vmovapd ymm2, {one}", "vmovapd ymm3, {one}",
            "vmovapd ymm4, {one}", "vmovapd ymm5, {one}", "vmovapd ymm6, {one}", "vmovapd ymm7, {one}",
            "vxorpd ymm8, ymm8, ymm8", "vxorpd ymm9, ymm9, ymm9", "vxorpd ymm10, ymm10, ymm10",
            "vxorpd ymm11, ymm11, ymm11", "vxorpd ymm12, ymm12, ymm12", "vxorpd ymm13, ymm13, ymm13",
            "vxorpd ymm15, ymm15, ymm15",
            "mov {i}, 1000",
            "2:",
            "vmulpd ymm0, ymm0, {one}", "vaddpd ymm8, ymm8, ymm15", "vmulpd ymm1, ymm1, {one}",
            "vaddpd ymm9, ymm9, ymm15", "vmulpd ymm2, ymm2, {one}", "vaddpd ymm10, ymm10, ymm15",
            "vmulpd ymm3, ymm3, {one}", "vaddpd ymm11, ymm11, ymm15", "vmulpd ymm4, ymm4, {one}",
            "vaddpd ymm12, ymm12, ymm15", "vmulpd ymm5, ymm5, {one}", "vaddpd ymm13, ymm13, ymm15",
            "vmulpd ymm6, ymm6, {one}", "vmulpd ymm7, ymm7, {one}",
            "dec {i}",
            "jnz 2b",
            one = in(ymm_reg) one,
            i = out(reg) _,
            out("ymm0") _, out("ymm1") _, out("ymm2") _, out("ymm3") _, out("ymm4") _,
            out("ymm5") _, out("ymm6") _, out("ymm7") _, out("ymm8") _, out("ymm9") _,
            out("ymm10") _, out("ymm11") _, out("ymm12") _, out("ymm13") _, out("ymm15") _,
            options(nomem, nostack),
        );
    }
}

/// The same 14,000 instructions as [`sse2_mul_add_1000`] on 512-bit registers (eight
/// doubles each): 112,000 flops.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512_mul_add_1000(one: f64) {
    use std::arch::x86_64::{__m512d, _mm512_set1_pd};
    let one: __m512d = _mm512_set1_pd(one);
    // SAFETY: register-only arithmetic; every register written is declared clobbered.
    unsafe {
        std::arch::asm!(
            "vmovapd zmm0, {one}", "vmovapd zmm1, {one}", "vmovapd zmm2, {one}", "vmovapd zmm3, {one}",
            "vmovapd zmm4, {one}", "vmovapd zmm5, {one}", "vmovapd zmm6, {one}", "vmovapd zmm7, {one}",
            "vpxorq zmm8, zmm8, zmm8", "vpxorq zmm9, zmm9, zmm9", "vpxorq zmm10, zmm10, zmm10",
            "vpxorq zmm11, zmm11, zmm11", "vpxorq zmm12, zmm12, zmm12", "vpxorq zmm13, zmm13, zmm13",
            "vpxorq zmm15, zmm15, zmm15",
            "mov {i}, 1000",
            "2:",
            "vmulpd zmm0, zmm0, {one}", "vaddpd zmm8, zmm8, zmm15", "vmulpd zmm1, zmm1, {one}",
            "vaddpd zmm9, zmm9, zmm15", "vmulpd zmm2, zmm2, {one}", "vaddpd zmm10, zmm10, zmm15",
            "vmulpd zmm3, zmm3, {one}", "vaddpd zmm11, zmm11, zmm15", "vmulpd zmm4, zmm4, {one}",
            "vaddpd zmm12, zmm12, zmm15", "vmulpd zmm5, zmm5, {one}", "vaddpd zmm13, zmm13, zmm15",
            "vmulpd zmm6, zmm6, {one}", "vmulpd zmm7, zmm7, {one}",
            "dec {i}",
            "jnz 2b",
            one = in(zmm_reg) one,
            i = out(reg) _,
            out("zmm0") _, out("zmm1") _, out("zmm2") _, out("zmm3") _, out("zmm4") _,
            out("zmm5") _, out("zmm6") _, out("zmm7") _, out("zmm8") _, out("zmm9") _,
            out("zmm10") _, out("zmm11") _, out("zmm12") _, out("zmm13") _, out("zmm15") _,
            options(nomem, nostack),
        );
    }
}

fn machine(c: &mut Criterion) {
    #[cfg(target_arch = "x86_64")]
    {
        let mut g = c.benchmark_group("machine");
        g.bench_function("dependent_adds_1000", |b| b.iter(|| dependent_adds_1000(black_box(1), black_box(1))));
        g.bench_function("sse2_mul_add_1000", |b| b.iter(|| sse2_mul_add_1000(black_box(1.0))));
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: AVX was detected.
            g.bench_function("avx_mul_add_1000", |b| b.iter(|| unsafe { avx_mul_add_1000(black_box(1.0)) }));
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F was detected.
            g.bench_function("avx512_mul_add_1000", |b| b.iter(|| unsafe { avx512_mul_add_1000(black_box(1.0)) }));
        }
        g.finish();
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = c;
}

criterion_group!(benches, micro, runs, campaign, lanes, transcendental, command, machine);
criterion_main!(benches);
