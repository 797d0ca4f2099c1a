//! Fuzzy logic system (Eq. 10-12, 44): singleton fuzzifier, product
//! inference, centre-average defuzzification, on a grid of Gaussian sets.

use crate::error::{require_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// Most inputs and sets accepted (the rule count m^n is preallocated).
pub const MAX_RULES: usize = 4096;

/// The same Gaussian sets on every input:
/// mu_j(x) = exp(-((x - c_j) / width)^2)  (Eq. 44).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzySets {
    /// Centres c_j.
    pub centres: Vec<f64>,
    /// Width (same units as the input).
    pub width: f64,
}

impl Default for FuzzySets {
    /// Eq. 44: centres -pi/6, -pi/12, 0, pi/12, pi/6 (NB, NS, ZO, PS, PB), width pi/24.
    fn default() -> Self {
        use std::f64::consts::PI;
        Self {
            centres: vec![-PI / 6.0, -PI / 12.0, 0.0, PI / 12.0, PI / 6.0],
            width: PI / 24.0,
        }
    }
}

/// A fuzzy basis on `inputs` inputs, each with the same sets; rules are
/// all combinations (m^n), in mixed-radix order (the last input fastest).
///
/// zeta_l(x) = prod_i mu_{i,l_i}(x_i) / sum_l prod_i mu_{i,l_i}(x_i)   (Eq. 12)
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyBasis {
    sets: FuzzySets,
    inputs: usize,
    rules: usize,
    memberships: Vec<f64>,
    /// For equally spaced centres: (first centre, spacing, kappa = (spacing/width)^2,
    /// exp(-kappa)), which lets the Gaussians be computed with one exp per input.
    uniform: Option<(f64, f64, f64, f64)>,
    /// For five equally spaced sets: the constants of [`five`].
    five: Option<FiveSets>,
}

/// The constants [`five`] needs for five equally spaced sets, computed once
/// from `uniform` = (c0, step, kappa, b): 2 kappa and the odd powers of b,
/// each by the same products the recurrence wrote (b2 = b b, b3 = b b2,
/// b5 = b3 b2, b7 = b5 b2), so the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FiveSets {
    c0: f64,
    step: f64,
    two_kappa: f64,
    b: f64,
    b3: f64,
    b5: f64,
    b7: f64,
}

impl FiveSets {
    fn new((c0, step, kappa, b): (f64, f64, f64, f64)) -> Self {
        let b2 = b * b;
        let b3 = b * b2;
        let b5 = b3 * b2;
        Self {
            c0,
            step,
            two_kappa: 2.0 * kappa,
            b,
            b3,
            b5,
            b7: b5 * b2,
        }
    }
}

impl FuzzyBasis {
    /// Validates and preallocates.
    pub fn new(sets: FuzzySets, inputs: usize) -> Result<Self> {
        if sets.centres.is_empty() {
            return Err(Error::invalid("centres", "[]", "needs at least one centre"));
        }
        if sets.centres.iter().any(|c| !c.is_finite()) {
            return Err(Error::invalid(
                "centres",
                format!("{:?}", sets.centres),
                "must be finite",
            ));
        }
        require_positive("width", sets.width)?;
        let m = sets.centres.len();
        let rules = (0..inputs)
            .try_fold(1usize, |acc, _| acc.checked_mul(m))
            .unwrap_or(usize::MAX);
        if inputs == 0 || rules > MAX_RULES {
            return Err(Error::invalid(
                "centres",
                format!("{inputs} inputs x {m} sets"),
                format!("needs 1 or more inputs and at most {MAX_RULES} rules"),
            ));
        }
        let uniform = if m >= 2 {
            let step = sets.centres[1] - sets.centres[0];
            let even = step > 0.0
                && sets
                    .centres
                    .windows(2)
                    .all(|w| ((w[1] - w[0]) - step).abs() <= 1e-12 * step.abs());
            even.then(|| {
                let kappa = (step / sets.width).powi(2);
                (sets.centres[0], step, kappa, (-kappa).exp())
            })
        } else {
            None
        };
        Ok(Self {
            memberships: vec![0.0; inputs * m],
            sets,
            inputs,
            rules,
            uniform,
            five: uniform.filter(|_| m == 5).map(FiveSets::new),
        })
    }

    /// Number of rules N.
    pub fn rules(&self) -> usize {
        self.rules
    }

    /// Number of inputs n.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// For the paper's grid with two inputs (five equally spaced sets each)
    /// and finite inputs: the two inputs' normalised memberships, whose
    /// Kronecker product is zeta(x) (the fast form of [`Self::basis`], which
    /// [`FuzzyApproximator::evaluate`] uses directly).
    #[inline(always)]
    fn five_by_five(&self, x: &[f64]) -> Option<([f64; 5], [f64; 5])> {
        match (self.five, x) {
            (Some(u), &[x0, x1]) if self.inputs == 2 && x0.is_finite() && x1.is_finite() => {
                Some((five(x0, u), five(x1, u)))
            }
            _ => None,
        }
    }

    /// Writes zeta(x) into `out` (length N) without allocating.
    ///
    /// The product over rules factorises: sum_l prod_i mu_{i,l_i} =
    /// prod_i sum_j mu_ij, so zeta is the Kronecker product of each input's
    /// memberships normalised by their sum (Eq. 12 exactly), built in place.
    /// Each input's Gaussians are computed relative to the nearest centre
    /// (exp(d_min - d_j)), which cancels in the normalisation and keeps far
    /// inputs from 0/0. A non-finite input gets uniform memberships.
    pub fn basis(&mut self, x: &[f64], out: &mut [f64]) {
        let m = self.sets.centres.len();
        // The paper's grid (five equally spaced sets, one or two inputs):
        // fixed-size arrays on the stack, no slicing, fully unrolled.
        if let Some((a, b)) = self.five_by_five(x) {
            for (row, ai) in out.chunks_exact_mut(5).zip(&a) {
                for (o, bj) in row.iter_mut().zip(&b) {
                    *o = ai * bj;
                }
            }
            return;
        }
        if let Some(u) = self.five {
            if self.inputs == 1 && x[0].is_finite() {
                out.copy_from_slice(&five(x[0], u));
                return;
            }
        }
        debug_assert_eq!(x.len(), self.inputs);
        debug_assert_eq!(out.len(), self.rules);
        let inv_w = 1.0 / self.sets.width;
        for (i, xi) in x.iter().enumerate().take(self.inputs) {
            let row = &mut self.memberships[i * m..(i + 1) * m];
            let mut sum = 0.0;
            match self.uniform {
                Some((c0, step, kappa, b)) if xi.is_finite() => {
                    // mu_j / mu_n = exp(-kappa ((u - j)^2 - (u - n)^2)) with u = (x - c0)/step and
                    // n the nearest centre: going up, each factor is A B^(2k-1) with A =
                    // exp(2 kappa (u - n)), B = exp(-kappa); going down, B^(2k-1) / A.
                    let u = (xi - c0) / step;
                    let n = u.round().clamp(0.0, (m - 1) as f64) as usize;
                    let du = u - n as f64;
                    let a = (2.0 * kappa * du).exp();
                    let inv_a = 1.0 / a;
                    row[n] = 1.0;
                    let (mut up, mut bk) = (1.0, b);
                    for r in row[n + 1..].iter_mut() {
                        up *= a * bk;
                        bk *= b * b;
                        *r = up;
                    }
                    let (mut down, mut bk) = (1.0, b);
                    for r in row[..n].iter_mut().rev() {
                        down *= inv_a * bk;
                        bk *= b * b;
                        *r = down;
                    }
                    sum = row.iter().sum();
                }
                _ => {
                    let mut dmin = f64::INFINITY;
                    for (r, c) in row.iter_mut().zip(&self.sets.centres) {
                        let d = (xi - c) * inv_w;
                        *r = d * d;
                        dmin = dmin.min(*r);
                    }
                    for r in row.iter_mut() {
                        *r = (dmin - *r).exp();
                        sum += *r;
                    }
                }
            }
            if sum > 0.0 && sum.is_finite() {
                let inv = 1.0 / sum;
                for r in row.iter_mut() {
                    *r *= inv;
                }
            } else {
                row.fill(1.0 / m as f64);
            }
        }
        match self.inputs {
            1 => out.copy_from_slice(&self.memberships[..m]),
            2 => {
                let (a, b) = self.memberships.split_at(m);
                for (chunk, mu) in out.chunks_exact_mut(m).zip(a) {
                    for (o, nu) in chunk.iter_mut().zip(&b[..m]) {
                        *o = mu * nu;
                    }
                }
            }
            _ => {
                out[0] = 1.0;
                let mut len = 1;
                for i in 0..self.inputs {
                    let row = &self.memberships[i * m..(i + 1) * m];
                    // Expand from the back so that out[l] is read before it is overwritten.
                    for l in (0..len).rev() {
                        let v = out[l];
                        for (j, mu) in row.iter().enumerate().rev() {
                            out[l * m + j] = v * mu;
                        }
                    }
                    len *= m;
                }
            }
        }
    }
}

/// Normalised memberships of five equally spaced Gaussian sets at x, by the
/// recurrence of [`FuzzyBasis::basis`] (one `exp`).
#[inline]
fn five(x: f64, k: FiveSets) -> [f64; 5] {
    let u = (x - k.c0) / k.step;
    // The nearest centre n (as a float: exact), 0 <= n <= 4; in the middle
    // branch 0.5 < u + 0.5 < 4.5, so the conversion through i32 is exact
    // and cheaper than through usize.
    let (index, n) = if u <= 0.0 {
        (0, 0.0)
    } else if u >= 4.0 {
        (4, 4.0)
    } else {
        let i = (u + 0.5) as i32;
        (i as usize, i as f64)
    };
    let du = u - n;
    let a = (k.two_kappa * du).exp();
    let inv_a = 1.0 / a;
    // The recurrence of `basis` for all four steps up and down, without
    // branches (the same products in the same order, so the same bits);
    // the ones past the grid's ends are not used.
    let up1 = a * k.b;
    let up2 = up1 * (a * k.b3);
    let up3 = up2 * (a * k.b5);
    let up4 = up3 * (a * k.b7);
    let down1 = inv_a * k.b;
    let down2 = down1 * (inv_a * k.b3);
    let down3 = down2 * (inv_a * k.b5);
    let down4 = down3 * (inv_a * k.b7);
    // mu_j is up_(j - n) for j >= n and down_(n - j) below, written out
    // per nearest centre: no array indexed by n, whose store and unaligned
    // reload stall the store buffer (n changes rarely along a trajectory,
    // so the branch is predicted).
    let mu = match index {
        0 => [1.0, up1, up2, up3, up4],
        1 => [down1, 1.0, up1, up2, up3],
        2 => [down2, down1, 1.0, up1, up2],
        3 => [down3, down2, down1, 1.0, up1],
        _ => [down4, down3, down2, down1, 1.0],
    };
    let inv = 1.0 / (mu[0] + mu[1] + mu[2] + mu[3] + mu[4]);
    mu.map(|m| m * inv)
}

/// A fuzzy approximator f_hat(x) = w^T zeta(x) (Eq. 11) with the adaptive
/// law w' = rate * zeta(x) * signal (Eq. 37 with signal = s / P), integrated
/// by explicit Euler over the control period, and an optional box
/// projection |w_l| <= bound.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyApproximator {
    basis: FuzzyBasis,
    weights: Vec<f64>,
    initial_weight: f64,
    zeta: Vec<f64>,
    bound: f64,
}

impl FuzzyApproximator {
    /// Weights start at `initial_weight`; `bound` may be infinite.
    pub fn new(basis: FuzzyBasis, initial_weight: f64, bound: f64) -> Result<Self> {
        if !initial_weight.is_finite() {
            return Err(Error::invalid(
                "initial_weight",
                initial_weight,
                "must be finite",
            ));
        }
        if bound.is_nan() || bound <= 0.0 {
            return Err(Error::invalid(
                "weight_bound",
                bound,
                "must be > 0 (or inf)",
            ));
        }
        if initial_weight.abs() > bound {
            // Not clamped quietly: the resolved scenario would say one
            // thing and the controller do another.
            return Err(Error::invalid(
                "initial_weight",
                initial_weight,
                format!(
                    "must lie within weight_bound = {bound} (|initial_weight| <= weight_bound)"
                ),
            ));
        }
        let n = basis.rules();
        Ok(Self {
            basis,
            weights: vec![initial_weight.clamp(-bound, bound); n],
            initial_weight,
            zeta: vec![0.0; n],
            bound,
        })
    }

    /// f_hat(x) for the current weights (also stores zeta(x) for [`Self::adapt`]).
    pub fn evaluate(&mut self, x: &[f64]) -> f64 {
        if let (Some((a, b)), Some(w), Some(z)) = (
            self.basis.five_by_five(x),
            <&[f64; 25]>::try_from(self.weights.as_slice()).ok(),
            <&mut [f64; 25]>::try_from(self.zeta.as_mut_slice()).ok(),
        ) {
            // zeta = a (x) b, and w^T zeta = sum_i a_i (sum_j w_ij b_j): five
            // short sums instead of one running sum of 25 terms (the same
            // value up to rounding; a dependency chain a fifth as long).
            // Fixed-size arrays (the grid has 25 rules): unrolled, no
            // lengths to divide by 5 or to check.
            let mut f = 0.0;
            for i in 0..5 {
                let w = &w[5 * i..5 * i + 5];
                let inner = w[0] * b[0] + w[1] * b[1] + w[2] * b[2] + w[3] * b[3] + w[4] * b[4];
                f += a[i] * inner;
                for j in 0..5 {
                    z[5 * i + j] = a[i] * b[j];
                }
            }
            return f;
        }
        self.basis.basis(x, &mut self.zeta);
        self.weights
            .iter()
            .zip(&self.zeta)
            .map(|(w, z)| w * z)
            .sum()
    }

    /// One Euler step of w' = rate * signal * zeta, zeta from the last [`Self::evaluate`].
    pub fn adapt(&mut self, rate: f64, signal: f64, dt: f64) {
        let k = rate * signal * dt;
        if !k.is_finite() {
            return;
        }
        if let (false, Some(w), Some(z)) = (
            self.bound.is_finite(),
            <&mut [f64; 25]>::try_from(self.weights.as_mut_slice()).ok(),
            <&[f64; 25]>::try_from(self.zeta.as_slice()).ok(),
        ) {
            // 25 rules (the paper's grid) without projection: the loop
            // below on fixed-size arrays (unrolled, no lengths to compare),
            // every load before the first store: the compiler cannot tell
            // that the two vectors do not overlap, and reading them whole
            // first lets it pair the products and sums.
            let (old, z) = (*w, *z);
            *w = std::array::from_fn(|l| old[l] + k * z[l]);
        } else if self.bound.is_finite() {
            for (w, z) in self.weights.iter_mut().zip(&self.zeta) {
                *w = (*w + k * z).clamp(-self.bound, self.bound);
            }
        } else {
            // No projection (clamping to +-inf is the identity).
            for (w, z) in self.weights.iter_mut().zip(&self.zeta) {
                *w += k * z;
            }
        }
    }

    /// The weights.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The last basis vector.
    pub fn zeta(&self) -> &[f64] {
        &self.zeta
    }

    /// Back to the initial weights.
    pub fn reset(&mut self) {
        let w0 = self.initial_weight.clamp(-self.bound, self.bound);
        self.weights.fill(w0);
        self.zeta.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn basis_is_a_partition_of_unity(x1 in -20.0f64..20.0, x2 in -20.0f64..20.0) {
            let mut b = FuzzyBasis::new(FuzzySets::default(), 2).unwrap();
            let mut z = vec![0.0; 25];
            b.basis(&[x1, x2], &mut z);
            let sum: f64 = z.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-12);
            prop_assert!(z.iter().all(|v| *v >= 0.0 && v.is_finite()));
        }
    }

    #[test]
    fn basis_matches_hand_computed_values() {
        // One input, x = pi/24 (halfway between ZO and PS):
        // mu = exp(-((x - c)/w)^2) for c/w = -4, -2, 0, 2, 4 and x/w = 1.
        let w = std::f64::consts::PI / 24.0;
        let mut b = FuzzyBasis::new(FuzzySets::default(), 1).unwrap();
        let mut z = vec![0.0; 5];
        b.basis(&[w], &mut z);
        let mu: Vec<f64> = [-4.0f64, -2.0, 0.0, 2.0, 4.0]
            .iter()
            .map(|c| (-(1.0 - c) * (1.0 - c)).exp())
            .collect();
        let s: f64 = mu.iter().sum();
        for j in 0..5 {
            assert!((z[j] - mu[j] / s).abs() < 1e-15, "{j}");
        }
        assert!((z[2] - z[3]).abs() < 1e-15);
        // Two inputs: the rule (i, j) is the product of the one-input values.
        let mut b2 = FuzzyBasis::new(FuzzySets::default(), 2).unwrap();
        let mut z2 = vec![0.0; 25];
        b2.basis(&[w, 0.0], &mut z2);
        let mut z0 = vec![0.0; 5];
        b.basis(&[0.0], &mut z0);
        for i in 0..5 {
            for j in 0..5 {
                assert!((z2[i * 5 + j] - z[i] * z0[j]).abs() < 1e-15);
            }
        }
    }

    proptest! {
        #[test]
        fn uniform_recurrence_equals_direct_gaussians(x in -3.0f64..3.0) {
            // Same sets, one copy with a centre nudged off the grid (direct path).
            let mut fast = FuzzyBasis::new(FuzzySets::default(), 1).unwrap();
            let mut sets = FuzzySets::default();
            sets.centres[4] += 1e-9;
            let mut slow = FuzzyBasis::new(sets, 1).unwrap();
            assert!(fast.uniform.is_some() && slow.uniform.is_none());
            let (mut a, mut b) = (vec![0.0; 5], vec![0.0; 5]);
            fast.basis(&[x], &mut a);
            slow.basis(&[x], &mut b);
            for j in 0..5 {
                prop_assert!((a[j] - b[j]).abs() < 1e-7, "{} {} {}", j, a[j], b[j]);
            }
        }
    }

    /// `five` as first written (loops from the nearest centre), to check the
    /// branch-free form against bit for bit.
    fn five_loops(x: f64, (c0, step, kappa, b): (f64, f64, f64, f64)) -> [f64; 5] {
        let u = (x - c0) / step;
        let n = if u <= 0.0 {
            0
        } else if u >= 4.0 {
            4
        } else {
            (u + 0.5) as usize
        };
        let du = u - n as f64;
        let a = (2.0 * kappa * du).exp();
        let inv_a = 1.0 / a;
        let b2 = b * b;
        let mut mu = [0.0; 5];
        mu[n] = 1.0;
        let (mut up, mut bk) = (1.0, b);
        for m in mu.iter_mut().skip(n + 1) {
            up *= a * bk;
            bk *= b2;
            *m = up;
        }
        let (mut down, mut bk) = (1.0, b);
        for m in mu.iter_mut().take(n).rev() {
            down *= inv_a * bk;
            bk *= b2;
            *m = down;
        }
        let inv = 1.0 / (mu[0] + mu[1] + mu[2] + mu[3] + mu[4]);
        mu.map(|m| m * inv)
    }

    #[test]
    fn five_is_the_loop_form_bit_for_bit_across_the_grid_and_at_its_midpoints() {
        // Two grids (the paper's and a wide one with another kappa); inputs
        // across and beyond the centres, and at the midpoints between
        // centres (where the nearest centre changes) with their neighbours.
        let wide = FuzzySets {
            centres: vec![-4.0, -2.0, 0.0, 2.0, 4.0],
            width: 1.5,
        };
        for sets in [FuzzySets::default(), wide] {
            let basis = FuzzyBasis::new(sets.clone(), 1).unwrap();
            let (k, tuple) = (basis.five.unwrap(), basis.uniform.unwrap());
            let (c0, step) = (tuple.0, tuple.1);
            let mut xs: Vec<f64> = (-600..=600).map(|i| i as f64 * step / 97.0).collect();
            for j in -1..=5 {
                let mid = c0 + (j as f64 + 0.5) * step;
                let centre = c0 + j as f64 * step;
                for x in [mid, centre] {
                    xs.extend([x, x.next_up(), x.next_down()]);
                }
            }
            for x in xs {
                let (a, b) = (five(x, k), five_loops(x, tuple));
                for j in 0..5 {
                    assert_eq!(a[j].to_bits(), b[j].to_bits(), "x = {x}, j = {j}");
                }
            }
        }
    }

    proptest! {
        #[test]
        fn branch_free_five_is_the_loop_form_bit_for_bit(x in -50.0f64..50.0) {
            let basis = FuzzyBasis::new(FuzzySets::default(), 1).unwrap();
            let a = five(x, basis.five.unwrap());
            let b = five_loops(x, basis.uniform.unwrap());
            for j in 0..5 {
                prop_assert_eq!(a[j].to_bits(), b[j].to_bits(), "x = {}, j = {}", x, j);
            }
        }

        #[test]
        fn factored_evaluation_equals_the_weighted_sum(
            x1 in -3.0f64..3.0,
            x2 in -10.0f64..10.0,
            seed in 0u64..1000,
        ) {
            // Weights that differ per rule; the same approximator on a grid
            // nudged off uniform takes the general path.
            let mut fast = FuzzyApproximator::new(
                FuzzyBasis::new(FuzzySets::default(), 2).unwrap(), 0.0, f64::INFINITY).unwrap();
            let mut sets = FuzzySets::default();
            sets.centres[4] += 1e-12;
            let mut slow = FuzzyApproximator::new(
                FuzzyBasis::new(sets, 2).unwrap(), 0.0, f64::INFINITY).unwrap();
            assert!(fast.basis.five_by_five(&[x1, x2]).is_some());
            assert!(slow.basis.five_by_five(&[x1, x2]).is_none());
            for (l, (a, b)) in fast.weights.iter_mut().zip(slow.weights.iter_mut()).enumerate() {
                let w = ((l as u64 * 7919 + seed) % 101) as f64 / 10.0 - 5.0;
                *a = w;
                *b = w;
            }
            let f = fast.evaluate(&[x1, x2]);
            let g = slow.evaluate(&[x1, x2]);
            prop_assert!((f - g).abs() < 1e-9, "{} vs {}", f, g);
            let direct: f64 = fast.weights.iter().zip(&fast.zeta).map(|(w, z)| w * z).sum();
            prop_assert!((f - direct).abs() < 1e-13, "{} vs {}", f, direct);
            for (za, zb) in fast.zeta.iter().zip(&slow.zeta) {
                prop_assert!((za - zb).abs() < 1e-9);
            }
        }
    }

    /// [`FuzzyApproximator::evaluate`]'s 5 x 5 path and `adapt` as first
    /// written (on slices: chunks of 5, zipped iterators), to check the
    /// fixed-size forms against bit for bit.
    fn evaluate_as_first_written(f: &mut FuzzyApproximator, x: &[f64]) -> f64 {
        let (a, b) = f.basis.five_by_five(x).unwrap();
        let mut out = 0.0;
        for ((w, z), ai) in f
            .weights
            .chunks_exact(5)
            .zip(f.zeta.chunks_exact_mut(5))
            .zip(&a)
        {
            let inner = w[0] * b[0] + w[1] * b[1] + w[2] * b[2] + w[3] * b[3] + w[4] * b[4];
            out += ai * inner;
            for (zj, bj) in z.iter_mut().zip(&b) {
                *zj = ai * bj;
            }
        }
        out
    }

    fn adapt_as_first_written(f: &mut FuzzyApproximator, rate: f64, signal: f64, dt: f64) {
        let k = rate * signal * dt;
        if !k.is_finite() {
            return;
        }
        for (w, z) in f.weights.iter_mut().zip(&f.zeta) {
            *w += k * z;
        }
    }

    #[test]
    fn the_fixed_size_five_by_five_path_is_the_slice_form_bit_for_bit() {
        // A run of evaluations and adaptations on a trajectory through and
        // beyond the grid, with signed zeros and a signal that flips sign:
        // the outputs, the basis and the weights keep the same bits.
        let basis = FuzzyBasis::new(FuzzySets::default(), 2).unwrap();
        let mut fast = FuzzyApproximator::new(basis, 0.0, f64::INFINITY).unwrap();
        let mut slow = fast.clone();
        for k in 0..20_000 {
            let t = k as f64 * 1e-3;
            let x = [1.2 * (0.7 * t).sin(), 3.0 * (1.9 * t).cos() - 0.5];
            let x = if k % 1000 == 0 { [-0.0, 0.0] } else { x };
            let (f, g) = (fast.evaluate(&x), evaluate_as_first_written(&mut slow, &x));
            assert_eq!(f.to_bits(), g.to_bits(), "sample {k}");
            let signal = if k % 7 == 0 {
                -0.0
            } else {
                (3.1 * t).sin() * 40.0
            };
            fast.adapt(0.2, signal, 1e-3);
            adapt_as_first_written(&mut slow, 0.2, signal, 1e-3);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(fast.zeta()), bits(slow.zeta()), "sample {k}");
            assert_eq!(bits(fast.weights()), bits(slow.weights()), "sample {k}");
        }
        assert!(fast.weights().iter().any(|w| *w != 0.0));
        // Other sizes keep their own paths: one input (5 rules), three (125).
        for inputs in [1, 3] {
            let basis = FuzzyBasis::new(FuzzySets::default(), inputs).unwrap();
            let mut a = FuzzyApproximator::new(basis, 0.0, f64::INFINITY).unwrap();
            let mut b = a.clone();
            let x = vec![0.1; inputs];
            a.evaluate(&x);
            b.evaluate(&x);
            a.adapt(1.0, 2.0, 1e-3);
            adapt_as_first_written(&mut b, 1.0, 2.0, 1e-3);
            assert_eq!(a.weights(), b.weights());
            assert!(a.weights().iter().all(|w| *w > 0.0), "{inputs}");
        }
    }

    #[test]
    fn three_inputs_are_the_kronecker_product_of_one_input_bases() {
        let mut b3 = FuzzyBasis::new(FuzzySets::default(), 3).unwrap();
        let mut b1 = FuzzyBasis::new(FuzzySets::default(), 1).unwrap();
        let x = [0.1, -0.3, 0.05];
        let mut z3 = vec![0.0; 125];
        b3.basis(&x, &mut z3);
        let one = |b: &mut FuzzyBasis, v: f64| {
            let mut z = vec![0.0; 5];
            b.basis(&[v], &mut z);
            z
        };
        let (a, bb, c) = (one(&mut b1, x[0]), one(&mut b1, x[1]), one(&mut b1, x[2]));
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    assert!((z3[(i * 5 + j) * 5 + k] - a[i] * bb[j] * c[k]).abs() < 1e-15);
                }
            }
        }
    }

    #[test]
    fn adaptive_law_learns_a_known_friction() {
        // Gradient law w' = rate (f - f_hat) zeta on a Stribeck-like curve over
        // v in [-0.5, 0.5]: the approximation error falls.
        let f = |v: f64| v.signum() * (1.0 + 0.5 * (-(v / 0.05) * (v / 0.05)).exp()) + 0.4 * v;
        let mut a = FuzzyApproximator::new(
            FuzzyBasis::new(FuzzySets::default(), 1).unwrap(),
            0.0,
            f64::INFINITY,
        )
        .unwrap();
        let grid: Vec<f64> = (0..101).map(|k| -0.5 + k as f64 * 0.01).collect();
        let err = |a: &mut FuzzyApproximator| {
            grid.iter()
                .map(|&v| (f(v) - a.evaluate(&[v])).powi(2))
                .sum::<f64>()
                / grid.len() as f64
        };
        let e0 = err(&mut a);
        for k in 0..20_000 {
            let v = (0.37 * k as f64).sin() * 0.5;
            let fh = a.evaluate(&[v]);
            a.adapt(50.0, f(v) - fh, 1e-3);
        }
        let e1 = err(&mut a);
        assert!(e1 < 0.3 * e0, "{e0} -> {e1}");
        a.reset();
        assert!(a.weights().iter().all(|w| *w == 0.0));
    }

    #[test]
    fn projection_bounds_the_weights() {
        let mut a =
            FuzzyApproximator::new(FuzzyBasis::new(FuzzySets::default(), 1).unwrap(), 0.0, 2.0)
                .unwrap();
        for _ in 0..10_000 {
            a.evaluate(&[0.0]);
            a.adapt(1.0, 100.0, 1e-3);
        }
        assert!(a.weights().iter().all(|w| w.abs() <= 2.0));
        assert!(a.weights().iter().any(|w| (w - 2.0).abs() < 1e-12));
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(FuzzyBasis::new(
            FuzzySets {
                centres: vec![],
                width: 1.0
            },
            1
        )
        .is_err());
        assert!(FuzzyBasis::new(
            FuzzySets {
                width: 0.0,
                ..Default::default()
            },
            1
        )
        .is_err());
        assert!(FuzzyBasis::new(FuzzySets::default(), 9).is_err());
    }
}
