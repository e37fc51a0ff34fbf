//! Distributions and keyed random streams for campaigns (issue 3 groundwork).
//!
//! Every draw comes from its own stream, keyed by (campaign seed, run index, parameter
//! path), so results do not depend on thread count or run order, and adding a dispersed
//! parameter never shifts the draws of the others. Streams are ChaCha20, whose output is
//! portable across platforms and rand versions (`StdRng` is documented as not portable).

use crate::dynamics::{Inertia, InertiaError};
use nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ContinuousCDF, Normal};

/// A random stream.
pub type Stream = ChaCha20Rng;

/// 64-bit FNV-1a. Hand-written because the stream keys must never change between
/// releases or platforms, and std's `DefaultHasher` is documented as unstable.
fn fnv1a64(basis: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(basis, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// 128 bits of FNV-1a: the hash of `bytes` from two offset bases.
pub fn fnv1a128(bytes: &[u8]) -> (u64, u64) {
    (fnv1a64(0xcbf2_9ce4_8422_2325, bytes), fnv1a64(0x6c62_272e_07bb_0142, bytes))
}

/// The stream of parameter `path` (e.g. `chaser.mass_kg`) in run `run` of a campaign with
/// seed `seed`: the 256-bit ChaCha key is `seed | run | fnv1a(path) | fnv1a'(path)`,
/// little-endian, with two FNV offset bases giving 128 bits of path hash.
pub fn stream(seed: u64, run: u64, path: &str) -> Stream {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&run.to_le_bytes());
    key[16..24].copy_from_slice(&fnv1a64(0xcbf2_9ce4_8422_2325, path.as_bytes()).to_le_bytes());
    key[24..].copy_from_slice(&fnv1a64(0x6c62_272e_07bb_0142, path.as_bytes()).to_le_bytes());
    ChaCha20Rng::from_seed(key)
}

/// A scalar that is either fixed or drawn from a distribution.
#[derive(Debug, Clone, PartialEq)]
pub enum Scalar {
    Fixed(f64),
    Normal {
        mean: f64,
        std: f64,
    },
    Uniform {
        min: f64,
        max: f64,
    },
    /// normal restricted to `[min, max]`, sampled exactly by inverse CDF (never clipped)
    TruncatedNormal {
        mean: f64,
        std: f64,
        min: f64,
        max: f64,
    },
    /// `median * exp(sigma z)`, `z ~ N(0, 1)`
    LogNormal {
        median: f64,
        sigma: f64,
    },
    /// one of the values, each equally likely
    Choice(Vec<f64>),
}

/// One standard normal draw.
#[inline]
fn gauss(rng: &mut Stream) -> f64 {
    <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
}

fn std_normal() -> Normal {
    Normal::new(0.0, 1.0).expect("the standard normal is valid")
}

impl Scalar {
    /// The rule the parameters break, if any.
    pub fn check(&self) -> Result<(), String> {
        let mut broken: Vec<String> = Vec::new();
        let mut finite = |name: &str, v: f64| {
            if !v.is_finite() {
                broken.push(format!("{name} = {v} must be finite"));
            }
        };
        match self {
            Self::Fixed(v) => finite("the value", *v),
            Self::Normal { mean, std } | Self::TruncatedNormal { mean, std, .. } => {
                finite("mean", *mean);
                finite("std", *std);
            }
            Self::Uniform { min, max } => {
                finite("min", *min);
                finite("max", *max);
            }
            Self::LogNormal { median, sigma } => {
                finite("median", *median);
                finite("sigma", *sigma);
            }
            Self::Choice(values) => values.iter().for_each(|v| finite("every choice", *v)),
        }
        if let Self::TruncatedNormal { min, max, .. } = self {
            finite("min", *min);
            finite("max", *max);
        }
        if let Self::Normal { std, .. } | Self::TruncatedNormal { std, .. } = self
            && *std < 0.0
        {
            broken.push(format!("std = {std} must be >= 0"));
        }
        if let Self::Uniform { min, max } | Self::TruncatedNormal { min, max, .. } = self
            && min >= max
        {
            broken.push(format!("min = {min} must be < max = {max}"));
        }
        match self {
            Self::LogNormal { median, sigma } => {
                if *median <= 0.0 {
                    broken.push(format!("median = {median} must be > 0"));
                }
                if *sigma < 0.0 {
                    broken.push(format!("sigma = {sigma} must be >= 0"));
                }
            }
            Self::Choice(values) if values.is_empty() => broken.push("choice needs at least one value".into()),
            Self::TruncatedNormal { mean, std, min, max } if broken.is_empty() => {
                if *std == 0.0 && !(min..=max).contains(&mean) {
                    broken.push(format!("with std = 0 the mean {mean} must lie in [min, max] = [{min}, {max}]"));
                } else if *std > 0.0 && truncated_mass(*mean, *std, *min, *max) < 1e-12 {
                    broken.push(format!(
                        "keeps less than 1e-12 of the probability: [{min}, {max}] lies more than 7 std from the mean"
                    ));
                }
            }
            _ => {}
        }
        if broken.is_empty() { Ok(()) } else { Err(broken.join("; ")) }
    }

    /// Draw one value. A fixed value draws nothing from the stream.
    pub fn sample(&self, rng: &mut Stream) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            Self::Normal { mean, std } => mean + std * gauss(rng),
            Self::Uniform { min, max } => min + (max - min) * rng.random::<f64>(),
            Self::TruncatedNormal { mean, std, min, max } => {
                if *std == 0.0 {
                    return *mean;
                }
                truncated_normal_inverse_cdf(*mean, *std, *min, *max, rng.random::<f64>())
            }
            Self::LogNormal { median, sigma } => median * (sigma * gauss(rng)).exp(),
            Self::Choice(values) => values[rng.random_range(0..values.len())],
        }
    }
}

/// `Phi(b') - Phi(a')` for the standardised bounds.
fn truncated_mass(mean: f64, std: f64, min: f64, max: f64) -> f64 {
    let n = std_normal();
    let (a, b) = ((min - mean) / std, (max - mean) / std);
    // In the upper tail, use the mirror image so that both CDF values stay small.
    if a > 0.0 { n.cdf(-a) - n.cdf(-b) } else { n.cdf(b) - n.cdf(a) }
}

/// Inverse-CDF draw of a normal truncated to `[min, max]` from `u` in `[0, 1)`:
/// `x = mean + std Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))`, computed in the lower tail (by
/// symmetry) so that intervals far above the mean keep their precision.
pub fn truncated_normal_inverse_cdf(mean: f64, std: f64, min: f64, max: f64, u: f64) -> f64 {
    let n = std_normal();
    let (a, b) = ((min - mean) / std, (max - mean) / std);
    let z = if a > 0.0 {
        let (lo, hi) = (n.cdf(-b), n.cdf(-a));
        -n.inverse_cdf(hi - u * (hi - lo))
    } else {
        let (lo, hi) = (n.cdf(a), n.cdf(b));
        n.inverse_cdf(lo + u * (hi - lo))
    };
    (mean + std * z).clamp(min, max) // the clamp only absorbs the last ulp of rounding
}

/// A direction uniform on the unit sphere (a normalised Gaussian vector).
pub fn uniform_direction(rng: &mut Stream) -> Vector3<f64> {
    loop {
        let v = Vector3::<f64>::from_fn(|_, _| gauss(rng));
        let n = v.norm();
        // A zero-length draw has probability zero; the loop cannot run away.
        if n > 1e-300 {
            return v / n;
        }
    }
}

/// A rotation uniform over SO(3) (Haar measure), by Shoemake's method; scalar-last.
pub fn uniform_so3(rng: &mut Stream) -> Quaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quaternion::new(b * (tau * u3).cos(), a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin())
}

/// `q0 (x) exp(phi / 2)` with the rotation vector `phi ~ N(0, sigma^2 I)` [rad]: a
/// body-frame perturbation of `q0`.
pub fn perturb_gaussian(q0: &Quaternion<f64>, sigma_rad: f64, rng: &mut Stream) -> Quaternion<f64> {
    let phi = Vector3::from_fn(|_, _| sigma_rad * gauss(rng));
    q0 * UnitQuaternion::from_scaled_axis(phi).into_inner()
}

/// `q0 (x) dq` with `dq` drawn from the Haar measure restricted to rotations of angle at
/// most `max_rad`: uniform axis, angle with density proportional to `1 - cos(theta)`.
/// The angle is drawn by inverting `F(theta) = (theta - sin theta)/(m - sin m)` with a
/// fixed number of bisection steps (bounded work, exact to rounding).
pub fn perturb_within(q0: &Quaternion<f64>, max_rad: f64, rng: &mut Stream) -> Quaternion<f64> {
    let axis = uniform_direction(rng);
    let u: f64 = rng.random();
    // t - sin t, by its series below 0.01 rad where the subtraction would cancel
    let g = |t: f64| {
        if t < 1e-2 {
            let t2 = t * t;
            t * t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0))
        } else {
            t - t.sin()
        }
    };
    let target = u * g(max_rad);
    let (mut lo, mut hi) = (0.0f64, max_rad);
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < target { lo = mid } else { hi = mid }
    }
    q0 * UnitQuaternion::from_scaled_axis(axis * (0.5 * (lo + hi))).into_inner()
}

/// A dispersion of a rigid body's inertia that is physically realisable by construction.
///
/// The nominal tensor is split into a rotation `R0` and principal moments `J_i`, and from
/// them the principal second moments `s_i = (J_j + J_k - J_i)/2 >= 0` (the triangle
/// inequality). Each `s_i` is multiplied by `exp(sigma z_i)` with
/// `sigma = principal_std_pct / 100`, the moments rebuilt as `J_i = s_j + s_k`, and the
/// axes turned by a Gaussian rotation vector of `axis_std_deg`. Any positive `s_i` give a
/// positive-definite tensor that obeys the triangle inequality, so no sample is ever
/// rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaDispersion {
    pub nominal: Inertia,
    /// [%] log-normal spread of the principal second moments
    pub principal_std_pct: f64,
    /// [deg] std of the rotation of the principal axes
    pub axis_std_deg: f64,
}

impl InertiaDispersion {
    /// Draw one inertia, scaled by `mass_ratio` (sampled mass over nominal mass; pass 1.0
    /// unless the inertia scales with the mass).
    pub fn sample(&self, rng: &mut Stream, mass_ratio: f64) -> Result<Inertia, InertiaError> {
        let eig = SymmetricEigen::new(*self.nominal.matrix());
        let j = eig.eigenvalues;
        let s0 = Vector3::new(j.y + j.z - j.x, j.x + j.z - j.y, j.x + j.y - j.z) * 0.5;
        let sigma = self.principal_std_pct / 100.0;
        let s = s0.map(|s| s.max(0.0) * (sigma * gauss(rng)).exp());
        let moments = Vector3::new(s.y + s.z, s.x + s.z, s.x + s.y);
        let tilt =
            UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| self.axis_std_deg.to_radians() * gauss(rng)));
        let r = eig.eigenvectors * tilt.to_rotation_matrix().matrix();
        let tensor: Matrix3<f64> = r * Matrix3::from_diagonal(&moments) * r.transpose() * mass_ratio;
        Inertia::new((tensor + tensor.transpose()) * 0.5)
    }
}

impl Scalar {
    /// The nominal value: the fixed value, the mean (of a truncated normal, clamped into
    /// its interval), the midpoint of a uniform, the median of a log-normal, or the first
    /// listed choice. `prox-mc sim` flies it, and `scale_with_mass` divides by it.
    pub fn center(&self) -> f64 {
        match self {
            Self::Fixed(v) | Self::Normal { mean: v, .. } | Self::LogNormal { median: v, .. } => *v,
            Self::Uniform { min, max } => 0.5 * (min + max),
            Self::TruncatedNormal { mean, min, max, .. } => mean.clamp(*min, *max),
            Self::Choice(values) => values[0],
        }
    }

    /// The largest value a draw can take (`+inf` for an unbounded normal or a log-normal).
    pub fn highest(&self) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            Self::Normal { mean, std } => {
                if *std == 0.0 {
                    *mean
                } else {
                    f64::INFINITY
                }
            }
            Self::Uniform { max, .. } | Self::TruncatedNormal { max, .. } => *max,
            Self::LogNormal { sigma, median } => {
                if *sigma == 0.0 {
                    *median
                } else {
                    f64::INFINITY
                }
            }
            Self::Choice(values) => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// The smallest value a draw can take (`-inf` for an unbounded normal).
    pub fn lowest(&self) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            Self::Normal { mean, std } => {
                if *std == 0.0 {
                    *mean
                } else {
                    f64::NEG_INFINITY
                }
            }
            Self::Uniform { min, .. } | Self::TruncatedNormal { min, .. } => *min,
            Self::LogNormal { .. } => 0.0,
            Self::Choice(values) => values.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }

    pub fn is_fixed(&self) -> bool {
        matches!(self, Self::Fixed(_))
    }

    /// Draw from the stream of `path` in run `run` (no stream is made for a fixed value).
    pub fn draw(&self, seed: u64, run: u64, path: &str) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            _ => self.sample(&mut stream(seed, run, path)),
        }
    }
}

/// A 3-vector that is fixed, dispersed per element, or drawn as a whole.
#[derive(Debug, Clone, PartialEq)]
pub enum Vec3Spec {
    /// each element its own scalar, drawn from the stream `<path>[i]` (i = 0, 1, 2)
    Elements([Scalar; 3]),
    /// independent normals per element, from the one stream `<path>`
    NormalVector { mean: Vector3<f64>, std: Vector3<f64> },
    /// a direction uniform on the sphere times a magnitude, from the stream `<path>`
    Direction { magnitude: Scalar },
}

impl Vec3Spec {
    /// The nominal vector; `None` for a uniformly random direction, which has none.
    pub fn center(&self) -> Option<Vector3<f64>> {
        match self {
            Self::Elements(e) => Some(Vector3::new(e[0].center(), e[1].center(), e[2].center())),
            Self::NormalVector { mean, .. } => Some(*mean),
            Self::Direction { .. } => None,
        }
    }

    pub fn draw(&self, seed: u64, run: u64, path: &str) -> Vector3<f64> {
        match self {
            Self::Elements(e) => Vector3::from_fn(|i, _| {
                if e[i].is_fixed() { e[i].center() } else { e[i].draw(seed, run, &format!("{path}[{i}]")) }
            }),
            Self::NormalVector { mean, std } => {
                let mut rng = stream(seed, run, path);
                Vector3::from_fn(|i, _| mean[i] + std[i] * gauss(&mut rng))
            }
            Self::Direction { magnitude } => {
                let mut rng = stream(seed, run, path);
                let direction = uniform_direction(&mut rng);
                direction * magnitude.sample(&mut rng)
            }
        }
    }
}

/// An attitude (scalar-last unit quaternion) that is fixed or drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttitudeSpec {
    Fixed(Quaternion<f64>),
    /// Haar measure over SO(3)
    UniformSo3,
    /// `about (x) exp(phi/2)`, `phi ~ N(0, sigma^2 I)` [rad]
    Gaussian {
        about: Quaternion<f64>,
        sigma_rad: f64,
    },
    /// `about (x) dq`, `dq` Haar-distributed within `max_rad` of the identity
    Within {
        about: Quaternion<f64>,
        max_rad: f64,
    },
}

impl AttitudeSpec {
    /// The nominal attitude; `None` for a uniformly random one.
    pub fn center(&self) -> Option<Quaternion<f64>> {
        match self {
            Self::Fixed(q) | Self::Gaussian { about: q, .. } | Self::Within { about: q, .. } => Some(*q),
            Self::UniformSo3 => None,
        }
    }

    pub fn draw(&self, seed: u64, run: u64, path: &str) -> Quaternion<f64> {
        let q = match self {
            Self::Fixed(q) => return *q,
            Self::UniformSo3 => uniform_so3(&mut stream(seed, run, path)),
            Self::Gaussian { about, sigma_rad } => perturb_gaussian(about, *sigma_rad, &mut stream(seed, run, path)),
            Self::Within { about, max_rad } => perturb_within(about, *max_rad, &mut stream(seed, run, path)),
        };
        q / q.norm()
    }
}

/// A body inertia that is fixed or dispersed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InertiaSpec {
    Fixed(Inertia),
    Dispersed {
        dispersion: InertiaDispersion,
        /// multiply the sample by (drawn mass / nominal mass)
        scale_with_mass: bool,
    },
}

impl InertiaSpec {
    pub fn center(&self) -> Inertia {
        match self {
            Self::Fixed(j) => *j,
            Self::Dispersed { dispersion, .. } => dispersion.nominal,
        }
    }

    /// Draw the inertia of a body whose mass was drawn as `mass_ratio` times its nominal.
    pub fn draw(&self, seed: u64, run: u64, path: &str, mass_ratio: f64) -> Result<Inertia, InertiaError> {
        match self {
            Self::Fixed(j) => Ok(*j),
            Self::Dispersed { dispersion, scale_with_mass } => {
                let ratio = if *scale_with_mass { mass_ratio } else { 1.0 };
                dispersion.sample(&mut stream(seed, run, path), ratio)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Kolmogorov-Smirnov statistic of `xs` against `cdf`.
    fn ks(mut xs: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
        xs.sort_by(f64::total_cmp);
        let n = xs.len() as f64;
        xs.iter().enumerate().fold(0.0f64, |d, (i, &x)| {
            let f = cdf(x);
            d.max((f - i as f64 / n).abs()).max(((i + 1) as f64 / n - f).abs())
        })
    }

    const N: usize = 20_000;
    /// KS critical value at alpha = 0.001 for N samples.
    fn critical() -> f64 {
        1.95 / (N as f64).sqrt()
    }

    fn draws(s: &Scalar, path: &str) -> Vec<f64> {
        (0..N as u64).map(|run| s.sample(&mut stream(42, run, path))).collect()
    }

    #[test]
    fn normal_uniform_and_truncated_normal_pass_ks() {
        let n = Normal::new(3.0, 2.0).unwrap();
        assert!(ks(draws(&Scalar::Normal { mean: 3.0, std: 2.0 }, "a"), |x| n.cdf(x)) < critical());
        assert!(
            ks(draws(&Scalar::Uniform { min: -1.0, max: 4.0 }, "b"), |x| ((x + 1.0) / 5.0).clamp(0.0, 1.0))
                < critical()
        );
        for (mean, std, min, max) in [(0.0, 1.0, -0.5, 2.0), (10.0, 1.0, 13.0, 15.0), (0.0, 1.0, -9.0, -6.5)] {
            let s = Scalar::TruncatedNormal { mean, std, min, max };
            s.check().unwrap();
            let xs = draws(&s, "c");
            assert!(xs.iter().all(|x| (min..=max).contains(x)));
            let z = |x: f64| Normal::new(mean, std).unwrap().cdf(x);
            let (lo, hi) = (z(min), z(max));
            // Far tails lose precision in this direct reference CDF; use the mirrored form.
            let cdf = |x: f64| {
                if min > mean {
                    let m = |x: f64| Normal::new(mean, std).unwrap().cdf(2.0 * mean - x);
                    (m(min) - m(x)) / (m(min) - m(max))
                } else {
                    (z(x) - lo) / (hi - lo)
                }
            };
            let d = ks(xs, cdf);
            assert!(d < critical(), "truncated normal {mean} {std} [{min}, {max}]: KS {d}");
        }
    }

    #[test]
    fn clipping_would_fail_the_ks_test() {
        // The oracle can fail: a clipped normal piles mass at the bounds.
        let n = Normal::new(0.0, 1.0).unwrap();
        let (lo, hi) = (n.cdf(-0.5), n.cdf(2.0));
        let clipped: Vec<f64> = (0..N as u64).map(|r| gauss(&mut stream(1, r, "x")).clamp(-0.5, 2.0)).collect();
        assert!(ks(clipped, |x| (n.cdf(x) - lo) / (hi - lo)) > critical());
    }

    #[test]
    fn log_normal_and_choice() {
        let n = Normal::new(0.0, 0.3).unwrap();
        let xs = draws(&Scalar::LogNormal { median: 2.0, sigma: 0.3 }, "d");
        assert!(ks(xs, |x| n.cdf((x / 2.0).ln())) < critical());
        let xs = draws(&Scalar::Choice(vec![1.0, 2.0, 5.0]), "e");
        for v in [1.0, 2.0, 5.0] {
            let frac = xs.iter().filter(|&&x| x == v).count() as f64 / N as f64;
            assert!((frac - 1.0 / 3.0).abs() < 0.015, "{v}: {frac}");
        }
    }

    #[test]
    fn invalid_distributions_are_named() {
        for s in [
            Scalar::Normal { mean: 0.0, std: -1.0 },
            Scalar::Uniform { min: 1.0, max: 1.0 },
            Scalar::TruncatedNormal { mean: 0.0, std: 1.0, min: 2.0, max: 1.0 },
            Scalar::TruncatedNormal { mean: 0.0, std: 1.0, min: 40.0, max: 41.0 },
            Scalar::LogNormal { median: 0.0, sigma: 1.0 },
            Scalar::Choice(vec![]),
            Scalar::Fixed(f64::INFINITY),
        ] {
            assert!(s.check().is_err(), "{s:?}");
        }
    }

    #[test]
    fn streams_are_keyed_and_independent_of_each_other() {
        let a1: f64 = stream(7, 3, "chaser.mass_kg").random();
        let _other: f64 = stream(7, 3, "target.rate_rad_s").random();
        let a2: f64 = stream(7, 3, "chaser.mass_kg").random();
        assert_eq!(a1, a2);
        assert_ne!(a1, stream(7, 4, "chaser.mass_kg").random::<f64>());
        assert_ne!(a1, stream(8, 3, "chaser.mass_kg").random::<f64>());
        assert_ne!(a1, stream(7, 3, "chaser.mass_kg2").random::<f64>());
        // The key derivation is frozen: this value must never change between releases.
        assert_eq!(fnv1a64(0xcbf2_9ce4_8422_2325, b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    fn angle(q: &Quaternion<f64>) -> f64 {
        2.0 * q.w.abs().min(1.0).acos()
    }

    #[test]
    fn uniform_so3_angles_follow_the_haar_density() {
        // The rotation angle of a Haar-uniform rotation has density (1 - cos t)/pi on
        // [0, pi], so CDF (t - sin t)/pi.
        let xs: Vec<f64> = (0..N as u64).map(|r| angle(&uniform_so3(&mut stream(5, r, "q")))).collect();
        let d = ks(xs, |t| (t - t.sin()) / std::f64::consts::PI);
        assert!(d < critical(), "KS {d}");
        // Euler-angle sampling would not pass (a check that the oracle can fail).
        let euler: Vec<f64> = (0..N as u64)
            .map(|r| {
                let mut s = stream(5, r, "e");
                let tau = std::f64::consts::TAU;
                let (a, b, c): (f64, f64, f64) = (s.random(), s.random(), s.random());
                angle(&UnitQuaternion::from_euler_angles(a * tau, b * tau, c * tau).into_inner())
            })
            .collect();
        assert!(ks(euler, |t| (t - t.sin()) / std::f64::consts::PI) > critical());
    }

    #[test]
    fn restricted_haar_and_gaussian_perturbations() {
        let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0).into_inner();
        let m = 20f64.to_radians();
        let xs: Vec<f64> =
            (0..N as u64).map(|r| angle(&(q0.conjugate() * perturb_within(&q0, m, &mut stream(9, r, "p"))))).collect();
        assert!(xs.iter().all(|&t| t <= m * (1.0 + 1e-9)));
        assert!(ks(xs, |t| (t - t.sin()) / (m - m.sin())) < critical());
        // Gaussian rotation vector: the angle is Maxwell-distributed with scale sigma.
        let sigma = 5f64.to_radians();
        let xs: Vec<f64> = (0..N as u64)
            .map(|r| angle(&(q0.conjugate() * perturb_gaussian(&q0, sigma, &mut stream(9, r, "g")))))
            .collect();
        let maxwell = |t: f64| {
            let x = t / sigma;
            statrs::function::erf::erf(x / 2f64.sqrt()) - (2.0 / std::f64::consts::PI).sqrt() * x * (-x * x / 2.0).exp()
        };
        assert!(ks(xs, maxwell) < critical());
    }

    #[test]
    fn inertia_dispersion_around_the_paper_tensor() {
        let nominal = Inertia::new(Matrix3::new(75.0, -28.1, -28.1, -28.1, 75.0, -28.1, -28.1, -28.1, 75.0)).unwrap();
        let d = InertiaDispersion { nominal, principal_std_pct: 0.0, axis_std_deg: 0.0 };
        let j = d.sample(&mut stream(1, 0, "j"), 1.0).unwrap();
        assert!((j.matrix() - nominal.matrix()).norm() < 1e-10, "zero dispersion returns the nominal");
        let j2 = d.sample(&mut stream(1, 0, "j"), 2.0).unwrap();
        assert!((j2.matrix() - nominal.matrix() * 2.0).norm() < 1e-10, "inertia scales with the mass ratio");
        let d = InertiaDispersion { nominal, principal_std_pct: 10.0, axis_std_deg: 3.0 };
        let mean = (0..2000u64)
            .fold(Matrix3::zeros(), |acc, r| acc + d.sample(&mut stream(1, r, "j"), 1.0).unwrap().matrix() / 2000.0);
        assert!((mean - nominal.matrix()).norm() / nominal.matrix().norm() < 0.03);
    }

    mod prop {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]
            /// Every sample is a realisable rigid body, whatever the nominal tensor (any
            /// orientation, including near-flat plates), spread, tilt and mass ratio.
            #[test]
            fn every_inertia_sample_is_a_rigid_body(
                s in proptest::array::uniform3(0.0f64..500.0),
                rot in proptest::array::uniform3(-3.2f64..3.2),
                pct in 0.0f64..200.0,
                tilt in 0.0f64..180.0,
                mass_ratio in 0.1f64..10.0,
                seed in any::<u64>(),
            ) {
                prop_assume!(s.iter().filter(|&&x| x > 1e-3).count() >= 2);
                let moments = Vector3::new(s[1] + s[2], s[0] + s[2], s[0] + s[1]);
                let r = UnitQuaternion::from_euler_angles(rot[0], rot[1], rot[2]).to_rotation_matrix();
                let nominal = Inertia::new(r.matrix() * Matrix3::from_diagonal(&moments) * r.matrix().transpose()).unwrap();
                let d = InertiaDispersion { nominal, principal_std_pct: pct, axis_std_deg: tilt };
                for run in 0..8 {
                    let j = d.sample(&mut stream(seed, run, "chaser.inertia_kgm2"), mass_ratio);
                    prop_assert!(j.is_ok(), "{:?}", j);
                    let mut p: [f64; 3] = j.unwrap().matrix().symmetric_eigenvalues().into();
                    p.sort_by(f64::total_cmp);
                    prop_assert!(p[0] > 0.0);
                    prop_assert!(p[0] + p[1] >= p[2] * (1.0 - 1e-12));
                }
            }
        }
    }
}
