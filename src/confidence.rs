//! Distribution-free confidence bounds (issue 18): the exact order-statistic interval of a
//! quantile, the Clopper-Pearson interval of a proportion, and Wilks' sample-size rule.
//!
//! Everything rests on the binomial distribution. For `n` independent draws of a
//! continuous metric with quantile `xi_p` (`P(X <= xi_p) = p`), the number `B` of draws at
//! or below `xi_p` is Binomial(n, p), whatever the metric's distribution. So the k-th
//! smallest draw `X_(k)` (1-based) lies at or above `xi_p` exactly when `B <= k - 1`:
//! `P(X_(k) >= xi_p) = P(B <= k - 1)`. A rank whose binomial probability reaches the
//! confidence is a bound that holds for any continuous distribution (Conover, *Practical
//! Nonparametric Statistics*, 3rd ed., 1999, section 3.2; David and Nagaraja, *Order
//! Statistics*, 3rd ed., 2003, section 7.1). With ties (a discrete metric) the coverage can
//! only grow. Wilks' rule (Wilks 1941, "Determination of sample sizes for setting tolerance
//! limits", Ann. Math. Stat. 12) is the case `k = n`: the largest of `n` draws bounds
//! `xi_p` with confidence `1 - p^n`.
//!
//! The binomial CDF is the regularized incomplete beta function,
//! `P(B <= k) = I_{1-p}(n - k, k + 1)`, evaluated by its continued fraction (Lentz's
//! method) after the usual symmetry swap, with `ln Gamma` by Lanczos' approximation
//! (g = 7, nine coefficients, relative error below 1e-15 on the positive reals): the
//! algorithm of Press et al., *Numerical Recipes*, 3rd ed., section 6.4, written here.

/// Most runs a campaign may ask for (`config` refuses more); the searches for a number
/// of runs ([`BinomialGate::fewest_runs_to_pass`], [`BinomialGate::runs_to_decide`]) stop
/// here.
pub const MAX_RUNS: u64 = 1_000_000_000;

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, n = 9).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x)
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The continued fraction of the incomplete beta function (modified Lentz), for
/// `x < (a + 1) / (a + b + 2)`, where it converges fast.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-16;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    // Converges in O(sqrt(max(a, b))) terms at worst; the cap is far beyond that for
    // any campaign size (1e9 runs needs a few times 1e4).
    for m in 1..10_000_000u64 {
        let m = m as f64;
        let m2 = 2.0 * m;
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz_step(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), &mut c, &mut d);
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// One term `aa` of the modified Lentz recurrence: update `c` and `d` (each kept off
/// zero) and return the factor `d c` that multiplies the fraction.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    const TINY: f64 = 1e-300;
    *d = 1.0 + aa * *d;
    if d.abs() < TINY {
        *d = TINY;
    }
    *c = 1.0 + aa / *c;
    if c.abs() < TINY {
        *c = TINY;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// The regularized incomplete beta function `I_x(a, b)`, `a, b > 0`, `x` in [0, 1].
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, 1.0 - x) / b
    }
}

/// `P(B <= k)` for `B ~ Binomial(n, p)`.
pub fn binom_cdf(k: u64, n: u64, p: f64) -> f64 {
    if k >= n || p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    beta_inc((n - k) as f64, k as f64 + 1.0, 1.0 - p)
}

/// The smallest `k` in `0..=n` with `f(k)` true, for `f` monotone (false then true);
/// `None` when `f(n)` is false.
pub fn first_true(n: u64, f: impl Fn(u64) -> bool) -> Option<u64> {
    if !f(n) {
        return None;
    }
    let (mut lo, mut hi) = (0u64, n);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if f(mid) { hi = mid } else { lo = mid + 1 }
    }
    Some(lo)
}

/// The 1-based rank `k` of the order statistic `X_(k)` that is a one-sided upper
/// confidence bound of the `p` quantile at level `confidence` from `n` draws: the smallest
/// `k` with `P(B <= k - 1) >= confidence`. `None` when even the largest draw is not (too
/// few draws; the bound is +infinity).
pub fn upper_rank(n: u64, p: f64, confidence: f64) -> Option<u64> {
    first_true(n.saturating_sub(1), |j| binom_cdf(j, n, p) >= confidence).map(|j| j + 1).filter(|_| n > 0)
}

/// The rank `k` of the one-sided lower confidence bound `X_(k)` of the `p` quantile: the
/// largest `k` with `P(B >= k) >= confidence`, i.e. `P(B <= k - 1) <= 1 - confidence`.
/// `None` when even the smallest draw is not (the bound is -infinity).
pub fn lower_rank(n: u64, p: f64, confidence: f64) -> Option<u64> {
    if n == 0 {
        return None;
    }
    // the first j with P(B <= j) > 1 - confidence; the bound's rank is that j (1-based j)
    let j = first_true(n, |j| binom_cdf(j, n, p) > 1.0 - confidence)?;
    (j >= 1).then_some(j)
}

/// The equal-tailed two-sided `1 - alpha` interval of the `p` quantile: the ranks of its
/// lower and upper order statistics (each a one-sided bound at `1 - alpha / 2`); `None`
/// for an end that is infinite.
pub fn quantile_interval(n: u64, p: f64, alpha: f64) -> (Option<u64>, Option<u64>) {
    (lower_rank(n, p, 1.0 - alpha / 2.0), upper_rank(n, p, 1.0 - alpha / 2.0))
}

/// The Clopper-Pearson (1934) interval of a proportion from `k` successes in `n` trials at
/// level `1 - alpha`: the `p` at which `P(B >= k) = alpha / 2` and `P(B <= k) = alpha / 2`
/// (0 and 1 at the ends), found by bisection to 1e-15.
pub fn clopper_pearson(k: u64, n: u64, alpha: f64) -> (f64, f64) {
    let solve = |f: &dyn Fn(f64) -> f64| {
        // f is increasing in p from negative to positive
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                hi = mid
            } else {
                lo = mid
            }
            if hi - lo < 1e-15 {
                break;
            }
        }
        0.5 * (lo + hi)
    };
    let lower = if k == 0 { 0.0 } else { solve(&|p| (1.0 - binom_cdf(k - 1, n, p)) - alpha / 2.0) };
    let upper = if k >= n { 1.0 } else { solve(&|p| alpha / 2.0 - binom_cdf(k, n, p)) };
    (lower, upper)
}

/// Wilks' rule: the fewest draws whose largest bounds the `p` quantile from above with
/// `confidence`, `1 - p^n >= confidence` (59 for 95/95, 299 for a p99 at 95%). The same
/// number is the success-run sample size: `n` trials without a failure show a success
/// probability of at least `p` with that confidence.
pub fn wilks_runs(p: f64, confidence: f64) -> u64 {
    let n = ((1.0 - confidence).ln() / p.ln()).ceil() as u64;
    // guard the rounding of the logarithms on both sides
    (n.saturating_sub(1)..=n + 1).find(|&m| 1.0 - p.powi(m as i32) >= confidence).unwrap_or(n)
}

/// What a gate with a confidence level concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// the requirement holds, with the confidence
    Pass,
    /// the requirement is broken, with the confidence
    Fail,
    /// neither can be said yet
    Undecided,
}

/// How the runs are looked at, which fixes the test a confidence gate uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// One look at a fixed number of runs: the exact one-sided binomial test, equal to
    /// comparing the order-statistic bound (or the one-sided Clopper-Pearson bound) with
    /// the limit.
    Exact,
    /// Looks after every chunk, as many as it takes (`runs.until: decided`): the
    /// beta-binomial mixture confidence sequence, valid at every look at once.
    Sequential,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact binomial (order statistics / Clopper-Pearson)",
            Self::Sequential => "beta-binomial confidence sequence",
        }
    }
}

/// The binomial model of a confidence gate: each run is a *hit* or not (a value at or
/// below a `max` limit, a settled error, ...), hits are independent with an unknown
/// probability `q`, and the requirement is `q >= p0`. Every confidence gate of `gates`
/// becomes one of these.
///
/// - [`Method::Exact`]: pass when `P(B >= hits) <= alpha` for `B ~ Binomial(n, p0)` (the
///   one-sided exact test of `q <= p0`; for a quantile gate this is "the order-statistic
///   upper bound is at or below the limit"), fail when `P(B <= hits) <= alpha`. Each wrong
///   verdict has probability at most `alpha` at one look.
/// - [`Method::Sequential`]: Robbins' beta-binomial mixture. For a Beta(a, b) prior,
///   `M_n(p) = B(a + hits, b + n - hits) / B(a, b) / (p^hits (1 - p)^(n - hits))` is a
///   nonnegative martingale with mean 1 when `q = p`, so by Ville's inequality
///   `P(exists n: M_n(q) >= 1 / alpha) <= alpha`, and `{p : M_n(p) < 1 / alpha}` is a
///   confidence sequence: it holds `q` at every `n` at once with probability `1 - alpha`
///   (Robbins 1970, "Statistical methods related to the law of the iterated logarithm",
///   Ann. Math. Stat. 41; Howard, Ramdas, McAuliffe and Sekhon 2021, "Time-uniform,
///   nonparametric, nonasymptotic confidence sequences", Ann. Stat. 49, section 3). The
///   gate passes when `p0` is outside the sequence below the observed rate, and fails
///   when it is outside above it; so looking after every chunk and stopping when every
///   gate is decided cannot raise the rate of a wrong verdict above `alpha`. The prior is
///   fixed before any run: mean `p0` with one pseudo-observation on the rarer side
///   (`a = p0 / (1 - p0), b = 1` for `p0 >= 1/2`, mirrored below), which puts its mass
///   near the boundary that matters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinomialGate {
    /// the hit probability the requirement needs, in (0, 1)
    pub p0: f64,
    /// 1 - the confidence level
    pub alpha: f64,
    pub method: Method,
}

/// `ln B(a, b)`.
fn ln_beta(a: f64, b: f64) -> f64 {
    ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b)
}

impl BinomialGate {
    /// The prior of the mixture: mean `p0`, one pseudo-observation on the rarer side.
    fn prior(&self) -> (f64, f64) {
        if self.p0 >= 0.5 { (self.p0 / (1.0 - self.p0), 1.0) } else { (1.0, (1.0 - self.p0) / self.p0) }
    }

    /// `ln M_n(p0)`, the log of the mixture martingale at the boundary.
    pub fn ln_mixture(&self, n: u64, hits: u64) -> f64 {
        let (a, b) = self.prior();
        let (s, f) = (hits as f64, (n - hits) as f64);
        let ln_lik = |x: f64, p: f64| if x == 0.0 { 0.0 } else { x * p.ln() };
        ln_beta(a + s, b + f) - ln_beta(a, b) - ln_lik(s, self.p0) - ln_lik(f, 1.0 - self.p0)
    }

    /// The verdict from `hits` of `n` runs.
    pub fn decide(&self, n: u64, hits: u64) -> Decision {
        if n == 0 {
            return Decision::Undecided;
        }
        match self.method {
            Method::Exact => {
                let upper_tail = if hits == 0 { 1.0 } else { 1.0 - binom_cdf(hits - 1, n, self.p0) };
                if upper_tail <= self.alpha {
                    Decision::Pass
                } else if binom_cdf(hits, n, self.p0) <= self.alpha {
                    Decision::Fail
                } else {
                    Decision::Undecided
                }
            }
            Method::Sequential => {
                if self.ln_mixture(n, hits) < -self.alpha.ln() {
                    Decision::Undecided
                } else if hits as f64 > self.p0 * n as f64 {
                    Decision::Pass
                } else {
                    Decision::Fail
                }
            }
        }
    }

    /// The fewest runs with which the gate can pass: all of them hits. For
    /// [`Method::Exact`] this is Wilks' number (59 for 95% of runs at 95%, 299 for 99%).
    /// `None` beyond `limit` runs.
    pub fn fewest_runs_to_pass(&self, limit: u64) -> Option<u64> {
        match self.method {
            Method::Exact => Some(wilks_runs(self.p0, 1.0 - self.alpha)).filter(|&n| n <= limit),
            Method::Sequential => first_n(limit, |n| self.decide(n, n) == Decision::Pass),
        }
    }

    /// The runs that would decide the gate if the rate of hits seen in `hits` of `n`
    /// held: the smallest `m >= n` whose `round(m hits / n)` hits decide it. `None` when
    /// no number up to `limit` does (a rate at the boundary never decides).
    pub fn runs_to_decide(&self, n: u64, hits: u64, limit: u64) -> Option<u64> {
        if n == 0 {
            return None;
        }
        let rate = hits as f64 / n as f64;
        let decided = |m: u64| self.decide(m, ((rate * m as f64).round() as u64).min(m)) != Decision::Undecided;
        if decided(n) {
            return Some(n);
        }
        first_n(limit, |m| m >= n && decided(m))
    }
}

/// The smallest `m` in `1..=limit` with `f(m)`, for `f` false then true from some point
/// on (found by doubling, then bisection); `None` when `f(limit)` is false.
fn first_n(limit: u64, f: impl Fn(u64) -> bool) -> Option<u64> {
    // f(lo) is false (or lo = 0), f(hi) is true
    let (mut lo, mut hi) = (0u64, 1u64.min(limit));
    while !f(hi) {
        if hi >= limit {
            return None;
        }
        (lo, hi) = (hi, hi.saturating_mul(2).min(limit));
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if f(mid) { hi = mid } else { lo = mid }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha20Rng;

    /// ln Gamma against exact factorials and Gamma(1/2) = sqrt(pi).
    #[test]
    fn ln_gamma_is_exact_to_rounding() {
        let mut fact = 1.0f64;
        for n in 1..=170u32 {
            if n > 1 {
                fact *= f64::from(n - 1);
            }
            let want = fact.ln();
            assert!((ln_gamma(f64::from(n)) - want).abs() <= 1e-13 * want.abs().max(1.0), "{n}");
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    }

    /// The binomial CDF against the direct sum of the probability mass (log space), over a
    /// grid of n, k and p.
    #[test]
    fn the_binomial_cdf_is_the_sum_of_its_mass() {
        for n in [1u64, 2, 7, 30, 59, 100, 299, 1000] {
            for p in [0.01, 0.05, 0.3, 0.5, 0.9, 0.95, 0.99] {
                let ln_pmf = |k: u64| {
                    ln_gamma(n as f64 + 1.0) - ln_gamma(k as f64 + 1.0) - ln_gamma((n - k) as f64 + 1.0)
                        + k as f64 * f64::ln(p)
                        + (n - k) as f64 * f64::ln(1.0 - p)
                };
                let mut sum = 0.0;
                for k in 0..=n {
                    sum += ln_pmf(k).exp();
                    let cdf = binom_cdf(k, n, p);
                    assert!((cdf - sum.min(1.0)).abs() <= 1e-12 + 1e-10 * sum, "n {n} p {p} k {k}: {cdf} vs {sum}");
                }
            }
        }
    }

    #[test]
    fn wilks_gives_the_issue_s_numbers() {
        assert_eq!(wilks_runs(0.95, 0.95), 59);
        assert_eq!(wilks_runs(0.99, 0.95), 299);
        assert_eq!(wilks_runs(0.95, 0.99), 90);
        // and the largest of that many draws is the upper bound rank
        assert_eq!(upper_rank(59, 0.95, 0.95), Some(59));
        assert_eq!(upper_rank(58, 0.95, 0.95), None);
        assert_eq!(upper_rank(299, 0.99, 0.95), Some(299));
    }

    /// The Clopper-Pearson ends solve their defining equations; k = 0 has the closed form
    /// 1 - (alpha / 2)^(1 / n).
    #[test]
    fn clopper_pearson_ends_solve_their_equations() {
        for (k, n) in [(0u64, 10u64), (1, 10), (5, 10), (10, 10), (922, 1000), (3, 59)] {
            let (lo, hi) = clopper_pearson(k, n, 0.05);
            if k > 0 {
                assert!(((1.0 - binom_cdf(k - 1, n, lo)) - 0.025).abs() < 1e-9, "{k}/{n} lo {lo}");
            } else {
                assert_eq!(lo, 0.0);
                assert!((hi - (1.0 - 0.025f64.powf(1.0 / n as f64))).abs() < 1e-12, "{hi}");
            }
            if k < n {
                assert!((binom_cdf(k, n, hi) - 0.025).abs() < 1e-9, "{k}/{n} hi {hi}");
            } else {
                assert_eq!(hi, 1.0);
            }
            assert!(lo <= k as f64 / n as f64 && k as f64 / n as f64 <= hi);
        }
    }

    /// Coverage by simulation: 10,000 samples of n draws from a known continuous
    /// distribution (exponential, rate 1, so xi_p = -ln(1 - p)); the two-sided 95%
    /// order-statistic interval and the one-sided 95% upper bound each contain the true
    /// quantile in at least 95% of samples minus three Monte Carlo standard errors
    /// (3 sqrt(0.95 0.05 / 10000) = 0.0065). An infinite end always contains it.
    #[test]
    fn quantile_bounds_cover_at_their_level() {
        let reps = 10_000;
        let se3 = 3.0 * (0.95f64 * 0.05 / reps as f64).sqrt();
        let mut rng = ChaCha20Rng::seed_from_u64(18);
        for (n, p) in [(20u64, 0.5f64), (100, 0.05), (100, 0.5), (100, 0.95), (300, 0.99), (1000, 0.9)] {
            let xi = -(1.0 - p).ln();
            let (l, u) = quantile_interval(n, p, 0.05);
            let up = upper_rank(n, p, 0.95);
            let (mut two, mut one) = (0, 0);
            let mut x = vec![0.0; n as usize];
            for _ in 0..reps {
                for v in x.iter_mut() {
                    *v = -(1.0 - rng.random::<f64>()).ln();
                }
                x.sort_by(f64::total_cmp);
                let at = |k: Option<u64>, inf: f64| k.map_or(inf, |k| x[k as usize - 1]);
                two += usize::from(at(l, f64::NEG_INFINITY) <= xi && xi <= at(u, f64::INFINITY));
                one += usize::from(xi <= at(up, f64::INFINITY));
            }
            let (two, one) = (two as f64 / reps as f64, one as f64 / reps as f64);
            assert!(two >= 0.95 - se3, "n {n} p {p}: two-sided coverage {two}");
            assert!(one >= 0.95 - se3, "n {n} p {p}: one-sided coverage {one}");
            // not vacuous: the interval is finite where it can be, and not absurdly wide
            if n >= 100 && p <= 0.95 {
                assert!(l.is_some() && u.is_some(), "n {n} p {p}: {l:?} {u:?}");
                assert!(two < 0.99, "n {n} p {p}: coverage {two} is far above its level");
            }
        }
    }

    /// For large n the ranks approach the normal approximation n p -+ z sqrt(n p (1 - p))
    /// (z = 1.95996 for 97.5%), and the computation stays fast at a million runs.
    #[test]
    fn large_n_ranks_match_the_normal_approximation() {
        for (n, p) in [(1_000_000u64, 0.5f64), (1_000_000, 0.99), (100_000, 0.05)] {
            let (l, u) = quantile_interval(n, p, 0.05);
            let (l, u) = (l.unwrap() as f64, u.unwrap() as f64);
            let half = 1.959_963_984_540_054 * (n as f64 * p * (1.0 - p)).sqrt();
            let centre = n as f64 * p;
            assert!(
                (u - (centre + half)).abs() < 3.0 && (l - (centre - half)).abs() < 3.0,
                "n {n} p {p}: [{l}, {u}] vs {centre} +- {half}"
            );
        }
    }

    /// Clopper-Pearson coverage by simulation at several true proportions.
    #[test]
    fn clopper_pearson_covers_at_its_level() {
        let reps = 10_000;
        let se3 = 3.0 * (0.95f64 * 0.05 / reps as f64).sqrt();
        let mut rng = ChaCha20Rng::seed_from_u64(1934);
        for (n, p) in [(50u64, 0.5), (50, 0.9), (200, 0.97), (59, 0.99)] {
            let mut hit = 0;
            for _ in 0..reps {
                let k = (0..n).filter(|_| rng.random::<f64>() < p).count() as u64;
                let (lo, hi) = clopper_pearson(k, n, 0.05);
                hit += usize::from(lo <= p && p <= hi);
            }
            let cov = hit as f64 / reps as f64;
            assert!(cov >= 0.95 - se3, "n {n} p {p}: coverage {cov}");
        }
    }

    /// Oracle: the exact test's verdict is the order-statistic bound compared with the
    /// limit: pass exactly when the hits reach the upper bound's rank (so `X_(k) <= max`),
    /// fail exactly when they fall below the lower bound's rank.
    #[test]
    fn the_exact_verdict_is_the_order_statistic_bound() {
        for n in [1u64, 10, 59, 60, 100, 299, 300, 1000] {
            for p0 in [0.05, 0.5, 0.85, 0.95, 0.99] {
                let g = BinomialGate { p0, alpha: 0.05, method: Method::Exact };
                let (lo, up) = (lower_rank(n, p0, 0.95), upper_rank(n, p0, 0.95));
                for hits in 0..=n {
                    let want = if up.is_some_and(|k| hits >= k) {
                        Decision::Pass
                    } else if lo.is_some_and(|k| hits < k) {
                        Decision::Fail
                    } else {
                        Decision::Undecided
                    };
                    assert_eq!(g.decide(n, hits), want, "n {n} p0 {p0} hits {hits}");
                }
            }
        }
    }

    #[test]
    fn planning_gives_wilks_for_one_look_and_more_for_a_sequence() {
        let exact = |p0| BinomialGate { p0, alpha: 0.05, method: Method::Exact };
        assert_eq!(exact(0.99).fewest_runs_to_pass(1_000_000_000), Some(299));
        assert_eq!(exact(0.95).fewest_runs_to_pass(1_000_000_000), Some(59));
        assert_eq!(exact(0.99).fewest_runs_to_pass(298), None);
        for p0 in [0.5, 0.85, 0.95, 0.99] {
            let seq = BinomialGate { p0, alpha: 0.05, method: Method::Sequential };
            let n = seq.fewest_runs_to_pass(1_000_000).unwrap();
            // it is the first all-hits count that passes
            assert_eq!(seq.decide(n, n), Decision::Pass);
            assert_ne!(seq.decide(n - 1, n - 1), Decision::Pass, "p0 {p0}");
            assert!(n >= exact(p0).fewest_runs_to_pass(u64::MAX).unwrap(), "p0 {p0}: {n}");
        }
    }

    #[test]
    fn runs_to_decide_is_where_the_observed_rate_decides() {
        let g = BinomialGate { p0: 0.99, alpha: 0.05, method: Method::Exact };
        // 3 exceedances in 300 runs: rate 0.99, the boundary itself, never decides
        assert_eq!(g.runs_to_decide(300, 297, 1_000_000), None);
        // 1 exceedance in 300: undecided now, decided later at the same rate
        assert_eq!(g.decide(300, 299), Decision::Undecided);
        let m = g.runs_to_decide(300, 299, 1_000_000).unwrap();
        let at = |m: u64| ((299.0 / 300.0) * m as f64).round() as u64;
        assert_eq!(g.decide(m, at(m)), Decision::Pass);
        assert_eq!(g.decide(m - 1, at(m - 1)), Decision::Undecided);
        // already decided: the runs it has
        assert_eq!(g.runs_to_decide(1000, 1000, 1_000_000), Some(1000));
    }

    /// The sequential guarantee by simulation: 10,000 synthetic streams with a hit rate
    /// exactly at the boundary, looked at after every 256-run chunk up to 16 chunks (as
    /// `runs: {max: 4096, until: decided}` does). Any verdict there is one the requirement
    /// cannot support, so the rate of decided streams must stay at or below alpha = 0.05
    /// plus three Monte Carlo standard errors. As a control, the one-look exact test
    /// applied at every look is shown to break the guarantee (the reason a sequence is
    /// needed), and away from the boundary the sequence decides (it is not vacuous).
    #[test]
    fn looking_after_every_chunk_keeps_the_wrong_verdict_rate_at_alpha() {
        use rand_distr::{Binomial, Distribution};
        let (reps, looks, chunk, alpha) = (10_000u32, 16u64, 256u64, 0.05);
        let se3 = 3.0 * (alpha * (1.0 - alpha) / f64::from(reps)).sqrt();
        let mut rng = ChaCha20Rng::seed_from_u64(1970);
        for p0 in [0.5, 0.85, 0.95, 0.99] {
            let seq = BinomialGate { p0, alpha, method: Method::Sequential };
            let naive = BinomialGate { method: Method::Exact, ..seq };
            let draw = Binomial::new(chunk, p0).unwrap();
            let (mut wrong, mut naive_wrong) = (0u32, 0u32);
            for _ in 0..reps {
                let (mut hits, mut seq_done, mut naive_done) = (0u64, false, false);
                for look in 1..=looks {
                    hits += draw.sample(&mut rng);
                    let n = look * chunk;
                    seq_done |= seq.decide(n, hits) != Decision::Undecided;
                    naive_done |= naive.decide(n, hits) != Decision::Undecided;
                    if seq_done && naive_done {
                        break;
                    }
                }
                wrong += u32::from(seq_done);
                naive_wrong += u32::from(naive_done);
            }
            let (rate, naive_rate) = (f64::from(wrong) / f64::from(reps), f64::from(naive_wrong) / f64::from(reps));
            // the README quotes these (`cargo test --lib looking_after -- --nocapture`)
            eprintln!(
                "p0 {p0}: {reps} streams at the boundary, 16 looks: wrong verdicts {rate:.4} (sequence), {naive_rate:.4} (one-look test at every look)"
            );
            assert!(rate <= alpha + se3, "p0 {p0}: wrong verdicts {rate}");
            assert!(naive_rate > 2.0 * alpha, "p0 {p0}: repeated one-look tests err {naive_rate}");
            // a hit rate a third of the way to 1 (or 0) is decided within the looks
            for q in [p0 + (1.0 - p0) / 1.5, p0 - p0 / 3.0] {
                let draw = Binomial::new(chunk, q).unwrap();
                let mut decided = 0u32;
                for _ in 0..1000 {
                    let mut hits = 0;
                    decided += u32::from((1..=looks).any(|look| {
                        hits += draw.sample(&mut rng);
                        seq.decide(look * chunk, hits) != Decision::Undecided
                    }));
                }
                assert!(decided >= 900, "p0 {p0} q {q}: decided {decided} of 1000");
            }
        }
    }

    /// At one look the exact test errs at most alpha on each side at the boundary, by
    /// simulation as above.
    #[test]
    fn one_look_errs_at_most_alpha_at_the_boundary() {
        use rand_distr::{Binomial, Distribution};
        let (reps, alpha) = (10_000u32, 0.05);
        let se3 = 3.0 * (alpha * (1.0 - alpha) / f64::from(reps)).sqrt();
        let mut rng = ChaCha20Rng::seed_from_u64(41);
        for (n, p0) in [(59u64, 0.95), (300, 0.99), (1000, 0.85)] {
            let g = BinomialGate { p0, alpha, method: Method::Exact };
            let draw = Binomial::new(n, p0).unwrap();
            let (mut pass, mut fail) = (0u32, 0u32);
            for _ in 0..reps {
                match g.decide(n, draw.sample(&mut rng)) {
                    Decision::Pass => pass += 1,
                    Decision::Fail => fail += 1,
                    Decision::Undecided => {}
                }
            }
            for (side, k) in [("pass", pass), ("fail", fail)] {
                assert!(f64::from(k) / f64::from(reps) <= alpha + se3, "n {n} p0 {p0}: {side} {k}");
            }
        }
    }
}
