//! CMA-ES (covariance matrix adaptation evolution strategy) on the unit box
//! [0, 1]^n, after N. Hansen, "The CMA Evolution Strategy: A Tutorial"
//! (2016), with positive weights only (no active update).

use super::{MAX_BUDGET, MAX_DIMENSION, MAX_POPULATION};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Settings of a [`CmaEs`].
#[derive(Debug, Clone, PartialEq)]
pub struct CmaSettings {
    /// Seeds the sampling: generation g draws from ChaCha8 stream g of this
    /// seed, so a run is fixed by the seed and the costs.
    pub seed: u64,
    /// Initial step size in unit-box coordinates (0 < sigma0 <= 1; 0.3
    /// covers most of the box in the first generations).
    pub sigma0: f64,
    /// Points per generation (lambda), 2 to [`MAX_POPULATION`]; `None`
    /// takes the default 4 + floor(3 ln n).
    pub population: Option<usize>,
}

impl Default for CmaSettings {
    /// Seed 0, sigma0 = 0.3, the default population.
    fn default() -> Self {
        Self {
            seed: 0,
            sigma0: 0.3,
            population: None,
        }
    }
}

/// The points of one generation, in the unit box.
#[derive(Debug, Clone, PartialEq)]
pub struct Generation {
    /// The generation's number (0 is the first).
    pub index: usize,
    /// The points to evaluate, each inside [0, 1]^n.
    pub points: Vec<DVector<f64>>,
}

/// The state of a CMA-ES run. [`CmaEs::ask`] gives a generation's points,
/// [`CmaEs::tell`] takes their costs (smaller is better) and updates the
/// distribution. Points that fall outside the box are reflected into it
/// (x -> -x, x -> 2 - x, repeatedly) and the update uses the reflected
/// points, so every point evaluated and every mean lies in the box.
#[derive(Debug, Clone)]
pub struct CmaEs {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    pc: DVector<f64>,
    ps: DVector<f64>,
    c: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    generation: usize,
    seed: u64,
}

/// Reflects a coordinate into [0, 1].
fn reflect(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    let r = x.rem_euclid(2.0);
    if r > 1.0 {
        2.0 - r
    } else {
        r
    }
}

/// A standard normal number (Box-Muller on two uniforms of 53 bits).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u = |rng: &mut ChaCha8Rng| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let u1 = 1.0 - u(rng);
    let u2 = u(rng);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl CmaEs {
    /// A run starting at `x0` (each coordinate in [0, 1]; values outside are
    /// clamped), 1 to [`MAX_DIMENSION`] coordinates.
    pub fn new(x0: &[f64], settings: &CmaSettings) -> Result<Self> {
        let n = x0.len();
        if n == 0 {
            return Err(Error::invalid(
                "parameters",
                "none",
                "at least one parameter to tune",
            ));
        }
        // The covariance is n x n: no allocation from an unchecked size.
        if n > MAX_DIMENSION {
            return Err(Error::invalid(
                "parameters",
                n,
                format!("at most {MAX_DIMENSION} parameters to tune"),
            ));
        }
        if !(settings.sigma0 > 0.0 && settings.sigma0 <= 1.0) {
            return Err(Error::invalid(
                "sigma0",
                settings.sigma0,
                "0 < sigma0 <= 1 (unit-box coordinates)",
            ));
        }
        let nf = n as f64;
        let lambda = settings
            .population
            .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize);
        // A generation's points are held at once.
        if !(2..=MAX_POPULATION).contains(&lambda) {
            return Err(Error::invalid(
                "population",
                lambda,
                format!("2 to {MAX_POPULATION} points per generation"),
            ));
        }
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Ok(Self {
            n,
            lambda,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean: DVector::from_iterator(n, x0.iter().map(|x| x.clamp(0.0, 1.0))),
            sigma: settings.sigma0,
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
            c: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            generation: 0,
            seed: settings.seed,
        })
    }

    /// Points per generation.
    pub fn population(&self) -> usize {
        self.lambda
    }

    /// Dimension.
    pub fn dimension(&self) -> usize {
        self.n
    }

    /// The distribution's mean (in the box).
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The current step size.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Generations told so far.
    pub fn generation(&self) -> usize {
        self.generation
    }

    /// The next generation's points: x_k = m + sigma B D z_k, z_k standard
    /// normal from stream `generation` of the seed, reflected into the box.
    /// Asking twice without telling gives the same points.
    pub fn ask(&self) -> Generation {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(self.generation as u64);
        let bd = &self.b * DMatrix::from_diagonal(&self.d);
        let points = (0..self.lambda)
            .map(|_| {
                let z = DVector::from_iterator(self.n, (0..self.n).map(|_| normal(&mut rng)));
                let x = &self.mean + (&bd * z) * self.sigma;
                x.map(reflect)
            })
            .collect();
        Generation {
            index: self.generation,
            points,
        }
    }

    /// Updates the distribution from the costs of `generation`'s points (in
    /// their order; NaN counts as +infinity, ties keep the points' order).
    pub fn tell(&mut self, generation: &Generation, costs: &[f64]) -> Result<()> {
        if generation.index != self.generation
            || costs.len() != self.lambda
            || generation.points.len() != self.lambda
        {
            return Err(Error::invalid(
                "costs",
                format!("{} costs for generation {}", costs.len(), generation.index),
                format!(
                    "{} costs for generation {}, the one asked",
                    self.lambda, self.generation
                ),
            ));
        }
        let key = |c: f64| if c.is_nan() { f64::INFINITY } else { c };
        let mut order: Vec<usize> = (0..self.lambda).collect();
        order.sort_by(|&a, &b| key(costs[a]).total_cmp(&key(costs[b])).then(a.cmp(&b)));
        let sigma = self.sigma;
        let ys: Vec<DVector<f64>> = order[..self.weights.len()]
            .iter()
            .map(|&k| (&generation.points[k] - &self.mean) / sigma)
            .collect();
        let mut yw = DVector::zeros(self.n);
        for (w, y) in self.weights.iter().zip(&ys) {
            yw += y * *w;
        }
        self.mean = (&self.mean + &yw * sigma).map(|x| x.clamp(0.0, 1.0));
        // C^{-1/2} y_w = B D^-1 B^T y_w.
        let dinv = DMatrix::from_diagonal(&self.d.map(|d| 1.0 / d));
        let c_inv_sqrt_yw = &self.b * (dinv * (self.b.transpose() * &yw));
        self.ps = &self.ps * (1.0 - self.cs)
            + c_inv_sqrt_yw * (self.cs * (2.0 - self.cs) * self.mueff).sqrt();
        let g = (self.generation + 1) as f64;
        let ps_norm = self.ps.norm();
        let hsig = ps_norm / (1.0 - (1.0 - self.cs).powf(2.0 * g)).sqrt()
            < (1.4 + 2.0 / (self.n as f64 + 1.0)) * self.chi_n;
        let h = if hsig { 1.0 } else { 0.0 };
        self.pc = &self.pc * (1.0 - self.cc)
            + &yw * (h * (self.cc * (2.0 - self.cc) * self.mueff).sqrt());
        let mut rank_mu = DMatrix::zeros(self.n, self.n);
        for (w, y) in self.weights.iter().zip(&ys) {
            rank_mu += (y * y.transpose()) * *w;
        }
        let decay = 1.0 - self.c1 - self.cmu + (1.0 - h) * self.c1 * self.cc * (2.0 - self.cc);
        self.c = &self.c * decay + (&self.pc * self.pc.transpose()) * self.c1 + rank_mu * self.cmu;
        self.c = (&self.c + self.c.transpose()) * 0.5;
        self.sigma *= ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp();
        // The box is 1 wide: a larger step only reflects.
        self.sigma = self.sigma.min(1.0);
        let eig = self.c.clone().symmetric_eigen();
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|e| e.max(1e-300).sqrt());
        self.generation += 1;
        Ok(())
    }
}

/// One evaluation of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// 0 for the starting point, g + 1 for the points of CMA-ES generation g.
    pub generation: usize,
    /// The point (unit box).
    pub point: DVector<f64>,
    /// Its cost.
    pub cost: f64,
}

/// Minimises a cost over the unit box with exactly `budget` evaluations (1
/// to [`MAX_BUDGET`]):
/// first `x0` itself (generation 0), then CMA-ES generations; the last
/// generation is cut to the budget (its points are evaluated, not told).
/// `evaluate` gets a batch of points and returns their costs in order (it
/// may evaluate them in parallel). Returns every evaluation in order; the
/// best is the first one of smallest cost (NaN counts as +infinity).
pub fn minimize(
    x0: &[f64],
    settings: &CmaSettings,
    budget: usize,
    mut evaluate: impl FnMut(&[DVector<f64>]) -> Vec<f64>,
) -> Result<Vec<Evaluation>> {
    let mut es = CmaEs::new(x0, settings)?;
    // Every evaluation is kept: the budget sizes the result.
    if !(1..=MAX_BUDGET).contains(&budget) {
        return Err(Error::invalid(
            "budget",
            budget,
            format!("1 to {MAX_BUDGET} evaluations"),
        ));
    }
    let mut out = Vec::with_capacity(budget);
    let start = vec![es.mean().clone()];
    let c = evaluate(&start);
    out.push(Evaluation {
        generation: 0,
        point: start[0].clone(),
        cost: c[0],
    });
    while out.len() < budget {
        let mut g = es.ask();
        let left = budget - out.len();
        let full = left >= g.points.len();
        g.points.truncate(left);
        let costs = evaluate(&g.points);
        for (p, c) in g.points.iter().zip(&costs) {
            out.push(Evaluation {
                generation: g.index + 1,
                point: p.clone(),
                cost: *c,
            });
        }
        if full {
            es.tell(&g, &costs)?;
        }
    }
    Ok(out)
}

/// The first evaluation of smallest cost (NaN counts as +infinity).
pub fn best(evaluations: &[Evaluation]) -> Option<&Evaluation> {
    let key = |c: f64| if c.is_nan() { f64::INFINITY } else { c };
    evaluations
        .iter()
        .reduce(|a, b| if key(b.cost) < key(a.cost) { b } else { a })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &DVector<f64>, centre: f64) -> f64 {
        x.iter().map(|v| (v - centre).powi(2)).sum()
    }

    #[test]
    fn finds_the_centre_of_a_sphere() {
        let s = CmaSettings {
            seed: 7,
            ..Default::default()
        };
        let evals = minimize(&[0.1, 0.9, 0.5, 0.2], &s, 1500, |pts| {
            pts.iter().map(|p| sphere(p, 0.37)).collect()
        })
        .unwrap();
        assert_eq!(evals.len(), 1500);
        let b = best(&evals).unwrap();
        assert!(b.cost < 1e-10, "{}", b.cost);
        for v in b.point.iter() {
            assert!((v - 0.37).abs() < 1e-5, "{v}");
        }
    }

    #[test]
    fn solves_rosenbrock_in_the_box() {
        // Rosenbrock on [-2, 2]^3 mapped to the unit box; minimum 0 at (1, 1, 1),
        // i.e. u = 0.75.
        let f = |u: &DVector<f64>| {
            let x: Vec<f64> = u.iter().map(|v| 4.0 * v - 2.0).collect();
            (0..x.len() - 1)
                .map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2))
                .sum::<f64>()
        };
        let s = CmaSettings {
            seed: 3,
            sigma0: 0.2,
            population: None,
        };
        let evals = minimize(&[0.3, 0.3, 0.3], &s, 6000, |pts| {
            pts.iter().map(f).collect()
        })
        .unwrap();
        let b = best(&evals).unwrap();
        assert!(b.cost < 1e-8, "{}", b.cost);
        for v in b.point.iter() {
            assert!((v - 0.75).abs() < 1e-3, "{v}");
        }
    }

    #[test]
    fn every_point_is_in_the_box_when_the_optimum_is_outside() {
        // The minimum of (x - 1.5)^2 lies outside the box: the best is at the bound.
        let s = CmaSettings {
            seed: 1,
            sigma0: 1.0,
            population: Some(10),
        };
        let evals = minimize(&[0.5, 0.5], &s, 400, |pts| {
            pts.iter().map(|p| sphere(p, 1.5)).collect()
        })
        .unwrap();
        for e in &evals {
            assert!(
                e.point.iter().all(|v| (0.0..=1.0).contains(v)),
                "{}",
                e.point
            );
        }
        let b = best(&evals).unwrap();
        assert!(b.point.iter().all(|v| *v > 0.999), "{}", b.point);
    }

    #[test]
    fn the_same_seed_gives_the_same_points_and_another_does_not() {
        let run = |seed| {
            minimize(
                &[0.2, 0.4, 0.6],
                &CmaSettings {
                    seed,
                    ..Default::default()
                },
                50,
                |pts| pts.iter().map(|p| sphere(p, 0.5)).collect(),
            )
            .unwrap()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn the_budget_is_exact_and_the_start_comes_first() {
        let mut calls = 0;
        let evals = minimize(&[0.25], &CmaSettings::default(), 11, |pts| {
            calls += pts.len();
            pts.iter().map(|p| p[0]).collect()
        })
        .unwrap();
        assert_eq!(evals.len(), 11);
        assert_eq!(calls, 11);
        assert_eq!(evals[0].generation, 0);
        assert_eq!(evals[0].point[0], 0.25);
        assert!(minimize(&[0.5], &CmaSettings::default(), 0, |p| vec![0.0; p.len()]).is_err());
    }

    #[test]
    fn sizes_past_the_limits_are_refused_before_anything_is_allocated() {
        // Without the checks these abort (a capacity overflow, or an
        // allocation of terabytes) instead of returning an error.
        let never = |_: &[DVector<f64>]| -> Vec<f64> { unreachable!("nothing is evaluated") };
        let s = CmaSettings::default();
        for budget in [MAX_BUDGET + 1, 100_000_000_000, usize::MAX] {
            let e = minimize(&[0.5], &s, budget, never).unwrap_err().to_string();
            assert!(e.contains("budget") && e.contains("100000"), "{e}");
        }
        assert_eq!(
            minimize(&[0.5], &s, MAX_BUDGET, |p| vec![0.0; p.len()])
                .unwrap()
                .len(),
            MAX_BUDGET
        );
        for population in [MAX_POPULATION + 1, usize::MAX] {
            let big = CmaSettings {
                population: Some(population),
                ..Default::default()
            };
            let e = CmaEs::new(&[0.5], &big).unwrap_err().to_string();
            assert!(e.contains("population") && e.contains("10000"), "{e}");
        }
        let wide: Vec<f64> = (0..=MAX_DIMENSION).map(|_| 0.5).collect();
        let e = CmaEs::new(&wide, &s).unwrap_err().to_string();
        assert!(e.contains("parameters") && e.contains("1000"), "{e}");
    }

    #[test]
    fn reflection_stays_in_the_box() {
        for (x, r) in [
            (1.2, 0.8),
            (-0.3, 0.3),
            (2.5, 0.5),
            (-1.25, 0.75),
            (0.4, 0.4),
        ] {
            assert!((reflect(x) - r).abs() < 1e-12, "{x}");
        }
    }
}
