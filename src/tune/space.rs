//! The search space: each gain's values or range, and the candidates a grid, random or
//! Latin-hypercube search draws from it.

use super::spec::{GainSpace, Search, TuneSpec};
use crate::control::{ControllerKind, ControllerSpec};
use crate::sampling::stream;
use rand::RngExt;

/// `n` evenly spaced values from `min` to `max` (both included; `[min]` for n = 1).
pub fn linspace(min: f64, max: f64, n: u64) -> Vec<f64> {
    if n == 1 {
        return vec![min];
    }
    (0..n).map(|i| if i == n - 1 { max } else { min + (max - min) * i as f64 / (n - 1) as f64 }).collect()
}

/// `n` geometrically spaced values from `min` to `max` (both included; `[min]` for n = 1).
pub fn logspace(min: f64, max: f64, n: u64) -> Vec<f64> {
    linspace(min.ln(), max.ln(), n)
        .into_iter()
        .enumerate()
        .map(|(i, x)| {
            if i == 0 {
                min
            } else if i as u64 == n - 1 {
                max
            } else {
                x.exp()
            }
        })
        .collect()
}

/// One point of the search.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub id: u32,
    /// the searched gains' values, in the order of `TuneSpec::space`
    pub values: Vec<f64>,
    pub spec: ControllerSpec,
    /// whether these are the base campaign's gains
    pub is_base: bool,
    /// why the candidate is not flown (Theorem 1 without `allow_unproven`, RK4 step)
    pub skipped: Option<String>,
    /// the CMA-ES generation that drew it (0-based); `None` for the base candidate and the
    /// other searches
    pub generation: Option<u32>,
}

/// The candidates of a search, base first when `include_base` adds it; every candidate
/// is a distinct point.
pub fn candidates(t: &TuneSpec) -> Vec<Candidate> {
    let dims: Vec<&GainSpace> = t.space.iter().map(|(_, s)| s).collect();
    let points: Vec<Vec<f64>> = match t.search {
        Search::Grid => grid(&dims),
        Search::Random(n) => (0..n)
            .map(|i| {
                t.space
                    .iter()
                    .map(|(name, s)| s.at(stream(t.base.seed, i, &format!("tune.random.{name}")).random()))
                    .collect()
            })
            .collect(),
        Search::LatinHypercube(n) => latin_hypercube(t.search_seed, n, &t.space),
        // drawn generation by generation (`search_cmaes`); only the base is known here
        Search::Cmaes(_) => Vec::new(),
    };
    let base_values = base_values(t);
    let mut out: Vec<Vec<f64>> = Vec::new();
    if t.include_base {
        out.push(base_values.clone());
    }
    // A point drawn twice (a random search over lists, say) is flown once.
    for p in points {
        if !out.contains(&p) {
            out.push(p);
        }
    }
    out.into_iter().enumerate().map(|(id, values)| candidate(t, id as u32, values, &base_values, None)).collect()
}

/// The base campaign's values of the searched gains, in the order of `TuneSpec::space`.
pub fn base_values(t: &TuneSpec) -> Vec<f64> {
    let base = t.base_controller();
    t.space
        .iter()
        .map(|(name, _)| base.named_gains().iter().find(|(g, _)| g == name).expect("validated gain").1)
        .collect()
}

/// Candidate `id` with the searched gains `values` (the others the base campaign's), and
/// why it is not flown: Theorem 1 (or the PD-H-infinity conditions) without
/// `allow_unproven`, or the RK4 step limit.
pub fn candidate(t: &TuneSpec, id: u32, values: Vec<f64>, base_values: &[f64], generation: Option<u32>) -> Candidate {
    let mut spec = t.base_controller();
    for ((name, _), v) in t.space.iter().zip(&values) {
        assert!(spec.set_gain(name, *v), "validated gain {name}");
    }
    let violations = spec.violations();
    let mut reasons = Vec::new();
    if !violations.is_empty() && !t.allow_unproven {
        let list: Vec<String> = violations.iter().map(|v| v.to_string()).collect();
        let what = match spec.kind() {
            ControllerKind::Aft => "breaks Theorem 1",
            ControllerKind::PdHinf => "breaks the PD-H-infinity gain conditions",
        };
        reasons.push(format!("{what}: {} (allow_unproven: true flies it)", list.join("; ")));
    }
    if let Some((limit, law)) = spec.max_stable_step()
        && t.base.sim.step_s > limit
    {
        reasons.push(format!(
            "the RK4 step {} ms exceeds the stability limit {:.3} ms of {law}",
            t.base.sim.step_s * 1e3,
            limit * 1e3
        ));
    }
    let skipped = (!reasons.is_empty()).then(|| reasons.join("; "));
    Candidate { id, is_base: values == base_values, values, spec, skipped, generation }
}

/// The cartesian product of the dimensions' values, the last dimension varying fastest.
pub fn grid(dims: &[&GainSpace]) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new()];
    for d in dims {
        let GainSpace::Values(values) = d else { unreachable!("validated: a grid takes values") };
        out = out.iter().flat_map(|p| values.iter().map(move |v| [p.clone(), vec![*v]].concat())).collect();
    }
    out
}

/// `n` Latin-hypercube points: each dimension's unit interval is cut into `n` strata, a
/// keyed permutation assigns one stratum to each point, and the point sits at a keyed
/// uniform position inside it. So every stratum of every dimension is hit exactly once.
pub fn latin_hypercube(seed: u64, n: u64, space: &[(String, GainSpace)]) -> Vec<Vec<f64>> {
    let strata: Vec<Vec<u64>> = space
        .iter()
        .map(|(name, _)| {
            let mut rng = stream(seed, 0, &format!("tune.latin_hypercube.{name}.strata"));
            let mut p: Vec<u64> = (0..n).collect();
            for i in (1..p.len()).rev() {
                p.swap(i, rng.random_range(0..=i));
            }
            p
        })
        .collect();
    (0..n)
        .map(|i| {
            space
                .iter()
                .zip(&strata)
                .map(|((name, s), p)| {
                    let jitter: f64 = stream(seed, i, &format!("tune.latin_hypercube.{name}")).random();
                    s.at((p[i as usize] as f64 + jitter) / n as f64)
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_the_cartesian_product_last_gain_fastest() {
        let a = GainSpace::Values(vec![1.0, 2.0]);
        let b = GainSpace::Values(vec![10.0, 20.0, 30.0]);
        let g = grid(&[&a, &b]);
        assert_eq!(g.len(), 6);
        assert_eq!(g[0], [1.0, 10.0]);
        assert_eq!(g[1], [1.0, 20.0]);
        assert_eq!(g[5], [2.0, 30.0]);
        let mut unique = g.clone();
        unique.dedup();
        assert_eq!(unique.len(), 6);
    }

    /// Oracle: Latin-hypercube stratification; in every dimension each of the n strata
    /// holds exactly one point.
    #[test]
    fn latin_hypercube_hits_every_stratum_exactly_once() {
        let space = vec![
            ("k1".to_string(), GainSpace::Uniform { min: 100.0, max: 1000.0 }),
            ("k2".to_string(), GainSpace::LogUniform { min: 10.0, max: 1000.0 }),
        ];
        for n in [1u64, 7, 50] {
            let points = latin_hypercube(42, n, &space);
            assert_eq!(points.len() as u64, n);
            for (d, (_, s)) in space.iter().enumerate() {
                let mut hits = vec![0; n as usize];
                for p in &points {
                    let u = match s {
                        GainSpace::Uniform { min, max } => (p[d] - min) / (max - min),
                        GainSpace::LogUniform { min, max } => (p[d].ln() - min.ln()) / (max.ln() - min.ln()),
                        GainSpace::Values(_) => unreachable!(),
                    };
                    hits[((u * n as f64) as usize).min(n as usize - 1)] += 1;
                }
                assert!(hits.iter().all(|&h| h == 1), "n = {n}, dimension {d}: {hits:?}");
            }
        }
        assert_eq!(latin_hypercube(42, 7, &space), latin_hypercube(42, 7, &space), "keyed, so reproducible");
        assert_ne!(latin_hypercube(42, 7, &space), latin_hypercube(43, 7, &space));
    }

    #[test]
    fn linspace_and_logspace_hit_their_ends_and_spacing() {
        assert_eq!(linspace(150.0, 600.0, 4), [150.0, 300.0, 450.0, 600.0]);
        assert_eq!(linspace(2.0, 9.0, 1), [2.0]);
        let g = logspace(100.0, 10_000.0, 3);
        assert_eq!((g[0], g[2]), (100.0, 10_000.0));
        assert!((g[1] - 1000.0).abs() < 1e-9, "{g:?}");
        // constant ratio
        let g = logspace(0.1, 0.8, 4);
        for w in g.windows(3) {
            assert!((w[1] / w[0] - w[2] / w[1]).abs() < 1e-12, "{g:?}");
        }
    }

    #[test]
    fn gain_space_maps_the_unit_interval() {
        let v = GainSpace::Values(vec![1.0, 2.0, 3.0]);
        assert_eq!([v.at(0.0), v.at(0.34), v.at(0.999_999)], [1.0, 2.0, 3.0]);
        assert_eq!(GainSpace::Uniform { min: 2.0, max: 4.0 }.at(0.5), 3.0);
        let l = GainSpace::LogUniform { min: 1.0, max: 100.0 }.at(0.5);
        assert!((l - 10.0).abs() < 1e-12);
    }
}
