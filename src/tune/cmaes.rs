//! CMA-ES, the covariance matrix adaptation evolution strategy, written against Hansen's
//! tutorial (N. Hansen, "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772, 2016):
//! the (mu/mu_w, lambda) strategy of its Figure 6 with the default parameters of its
//! Table 1 (positive recombination weights only), cumulative step-size adaptation
//! (eqs. 43-44), the stalling indicator `h_sigma` and its correction `delta(h_sigma)`
//! (eq. 45 and the text after 47), and the rank-one plus rank-mu covariance update
//! (eq. 47). The covariance is decomposed every generation (the searched dimensions are
//! few, at most the 23 AFT gains).
//!
//! The interface is ask and tell, so the caller evaluates a whole generation as it
//! likes (`prox-mc tune` flies it as one parallel work list on common random numbers):
//! [`CmaEs::ask`] draws the generation, [`CmaEs::tell`] takes its objective values in the
//! same order and updates the distribution. Only the ranks of the values matter, so `+inf`
//! (an infeasible candidate) is allowed; ties keep the draw order. The draws come from a
//! ChaCha20 stream seeded by the caller, so a search is reproducible bit for bit.
//!
//! No crate was taken for this: the Rust CMA-ES crates found (`cmaes`, `haru_cmaes`) either
//! offer no ask/tell with batch evaluation, draw from an unseeded thread RNG, compute in
//! `f32`, or pull in a second `rand` major version; the algorithm is 150 lines over
//! nalgebra, which the project already uses.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};

/// The state of one CMA-ES search.
#[derive(Debug, Clone)]
pub struct CmaEs {
    n: usize,
    lambda: usize,
    /// recombination weights of the mu best, summing to 1 (Table 1)
    weights: Vec<f64>,
    mueff: f64,
    /// step-size cumulation and damping
    cs: f64,
    ds: f64,
    /// covariance cumulation, rank-one and rank-mu learning rates
    cc: f64,
    c1: f64,
    cmu: f64,
    /// E||N(0, I)||
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    pc: DVector<f64>,
    ps: DVector<f64>,
    c: DMatrix<f64>,
    /// eigenvectors of C (columns) and the square roots of its eigenvalues
    b: DMatrix<f64>,
    d: DVector<f64>,
    generation: u64,
    /// the steps y = B D z of the generation asked last
    steps: Vec<DVector<f64>>,
    rng: ChaCha20Rng,
}

impl CmaEs {
    /// The default population size of Table 1, `4 + floor(3 ln n)`.
    pub fn default_population(n: usize) -> usize {
        4 + (3.0 * (n as f64).ln()).floor() as usize
    }

    /// A search from `mean` with step size `sigma` (> 0), `lambda` (>= 2) candidates per
    /// generation, and draws seeded by `seed`.
    pub fn new(mean: &[f64], sigma: f64, lambda: usize, seed: u64) -> Self {
        let n = mean.len();
        assert!(n >= 1 && lambda >= 2 && sigma > 0.0, "validated: n >= 1, lambda >= 2, sigma > 0");
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln()).collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let ds = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Self {
            n,
            lambda,
            weights,
            mueff,
            cs,
            ds,
            cc,
            c1,
            cmu,
            chi_n,
            mean: DVector::from_column_slice(mean),
            sigma,
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
            c: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            generation: 0,
            steps: Vec::new(),
            rng: ChaCha20Rng::seed_from_u64(seed),
        }
    }

    /// Draw the next generation: `lambda` points `m + sigma B D z`, `z ~ N(0, I)`.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        self.steps.clear();
        let mut out = Vec::with_capacity(self.lambda);
        for _ in 0..self.lambda {
            let z = DVector::from_fn(self.n, |_, _| StandardNormal.sample(&mut self.rng));
            let y = &self.b * self.d.component_mul(&z);
            out.push((&self.mean + self.sigma * &y).iter().copied().collect());
            self.steps.push(y);
        }
        out
    }

    /// Draw point `k` of the generation asked last again (a point outside the bounds or
    /// breaking a constraint is resampled), keeping the others.
    pub fn redraw(&mut self, k: usize) -> Vec<f64> {
        let z = DVector::from_fn(self.n, |_, _| StandardNormal.sample(&mut self.rng));
        let y = &self.b * self.d.component_mul(&z);
        let x = (&self.mean + self.sigma * &y).iter().copied().collect();
        self.steps[k] = y;
        x
    }

    /// Replace point `k` of the generation asked last by `x` (a repaired point): the
    /// update then uses the step that leads to `x`.
    pub fn set_point(&mut self, k: usize, x: &[f64]) {
        self.steps[k] = (DVector::from_column_slice(x) - &self.mean) / self.sigma;
    }

    /// Update the distribution from the objective values of the generation asked last, in
    /// its order (lower is better).
    pub fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.steps.len(), "one value per asked point");
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]).then(a.cmp(&b)));
        let nf = self.n as f64;
        // <y>_w, the weighted mean step of the mu best (eq. 41)
        let mut yw = DVector::zeros(self.n);
        for (w, &k) in self.weights.iter().zip(&order) {
            yw += *w * &self.steps[k];
        }
        self.mean += self.sigma * &yw;
        // C^(-1/2) <y>_w = B D^-1 B^T <y>_w
        let inv_sqrt = &self.b * (self.b.transpose() * &yw).component_div(&self.d);
        self.ps = (1.0 - self.cs) * &self.ps + (self.cs * (2.0 - self.cs) * self.mueff).sqrt() * inv_sqrt;
        self.generation += 1;
        let ps_norm = self.ps.norm();
        let hs_bound = (1.0 - (1.0 - self.cs).powi(2 * self.generation as i32)).sqrt() * (1.4 + 2.0 / (nf + 1.0));
        let hs = if ps_norm / self.chi_n < hs_bound { 1.0 } else { 0.0 };
        self.pc = (1.0 - self.cc) * &self.pc + hs * (self.cc * (2.0 - self.cc) * self.mueff).sqrt() * &yw;
        let delta = (1.0 - hs) * self.cc * (2.0 - self.cc);
        let mut rank_mu = DMatrix::zeros(self.n, self.n);
        for (w, &k) in self.weights.iter().zip(&order) {
            let y = &self.steps[k];
            rank_mu += *w * y * y.transpose();
        }
        self.c = (1.0 + self.c1 * delta - self.c1 - self.cmu) * &self.c
            + self.c1 * &self.pc * self.pc.transpose()
            + self.cmu * rank_mu;
        self.sigma *= ((self.cs / self.ds) * (ps_norm / self.chi_n - 1.0)).exp();
        // keep C symmetric against rounding, then decompose it
        self.c = 0.5 * (&self.c + self.c.transpose());
        let eig = self.c.clone().symmetric_eigen();
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|v| v.max(1e-300).sqrt());
        self.steps.clear();
    }

    pub fn mean(&self) -> Vec<f64> {
        self.mean.iter().copied().collect()
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    pub fn population(&self) -> usize {
        self.lambda
    }

    /// The condition number of C (largest over smallest eigenvalue).
    pub fn condition(&self) -> f64 {
        let (max, min) = self.d.iter().fold((0.0f64, f64::INFINITY), |(a, b), &d| (a.max(d * d), b.min(d * d)));
        max / min
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    /// The ellipsoid with condition 1e6: `sum 10^(6 (i - 1) / (n - 1)) x_i^2`.
    fn ellipsoid(x: &[f64]) -> f64 {
        let n = x.len() as f64;
        x.iter().enumerate().map(|(i, v)| 10f64.powf(6.0 * i as f64 / (n - 1.0)) * v * v).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
    }

    /// Evaluations until the best value is below `target` (None within `budget`).
    fn evaluations(
        f: fn(&[f64]) -> f64,
        n: usize,
        x0: f64,
        sigma: f64,
        seed: u64,
        target: f64,
        budget: u64,
    ) -> Option<u64> {
        let mut es = CmaEs::new(&vec![x0; n], sigma, CmaEs::default_population(n), seed);
        let mut evals = 0;
        while evals < budget {
            let xs = es.ask();
            let values: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            evals += values.len() as u64;
            if values.iter().any(|v| *v < target) {
                return Some(evals);
            }
            es.tell(&values);
        }
        None
    }

    /// Convergence on the standard functions within the evaluations Hansen's tutorial and
    /// its reference implementation need in 10 dimensions with the default population of
    /// 10 (sphere: about 1,100 to 1e-10; ellipsoid, condition 1e6: about 6,000; Rosenbrock:
    /// about 6,000, occasionally trapped in its local minimum): each bound is about twice
    /// the typical count, and the median over five seeds must meet it.
    #[test]
    fn converges_on_sphere_ellipsoid_and_rosenbrock_in_the_expected_evaluations() {
        let median = |f: fn(&[f64]) -> f64, x0: f64, budget: u64| -> u64 {
            let mut e: Vec<u64> =
                (0..5).map(|seed| evaluations(f, 10, x0, 0.5, seed, 1e-10, budget).unwrap_or(u64::MAX)).collect();
            e.sort();
            e[2]
        };
        let s = median(sphere, 1.0, 10_000);
        let e = median(ellipsoid, 1.0, 40_000);
        let r = median(rosenbrock, 0.0, 40_000);
        eprintln!("evaluations to 1e-10 in 10-D (median of 5 seeds): sphere {s}, ellipsoid {e}, rosenbrock {r}");
        assert!(s <= 2_500, "sphere {s}");
        assert!(e <= 12_000, "ellipsoid {e}");
        assert!(r <= 12_000, "rosenbrock {r}");
        // a population of 2, the smallest allowed, still makes progress on the sphere
        assert!(evaluations(sphere, 3, 1.0, 0.5, 0, 1e-6, 20_000).is_some());
    }

    /// The same seed gives the same search, bit for bit; another seed another one.
    #[test]
    fn a_seed_fixes_the_search() {
        let run = |seed| {
            let mut es = CmaEs::new(&[0.3, 0.7], 0.2, 6, seed);
            let mut all = Vec::new();
            for _ in 0..5 {
                let xs = es.ask();
                let v: Vec<f64> = xs.iter().map(|x| rosenbrock(x)).collect();
                es.tell(&v);
                all.extend(xs.into_iter().flatten().map(f64::to_bits));
            }
            all
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    /// Only ranks matter: +inf values (infeasible points) rank last and the search still
    /// moves towards the feasible minimum.
    #[test]
    fn infinite_values_rank_last() {
        let mut es = CmaEs::new(&[2.0, 2.0], 0.5, 8, 3);
        for _ in 0..200 {
            let xs = es.ask();
            let v: Vec<f64> = xs.iter().map(|x| if x[0] < 0.5 { f64::INFINITY } else { sphere(x) }).collect();
            es.tell(&v);
        }
        let m = es.mean();
        assert!((m[0] - 0.5).abs() < 0.05 && m[1].abs() < 0.05, "{m:?}");
    }
}
