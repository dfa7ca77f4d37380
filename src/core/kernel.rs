//! Cubic B-spline smoothing kernel in 2D (docs/method.md §2).
//!
//! Convention: support radius 2h, q = r/h, normalisation α_d = 15/(7πh²), so that
//! W(0) = 10/(7πh²). The smoothing length is h = h_over_s · s (default 1.8, [P]).
//! Imports nothing but std.

use std::f64::consts::PI;

/// The cubic B-spline kernel with smoothing length `h` (support `2h`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubicSpline {
    /// Smoothing length h (m).
    pub h: f64,
    inv_h: f64,
    alpha_d: f64,
}

impl CubicSpline {
    /// Kernel with smoothing length `h` (m).
    pub fn new(h: f64) -> Self {
        assert!(h > 0.0 && h.is_finite(), "kernel smoothing length must be positive");
        Self { h, inv_h: 1.0 / h, alpha_d: 15.0 / (7.0 * PI * h * h) }
    }

    /// Kernel for particle spacing `s` and ratio `h_over_s`.
    pub fn from_spacing(s: f64, h_over_s: f64) -> Self {
        Self::new(h_over_s * s)
    }

    /// Normalisation α_d = 15/(7πh²) (1/m²).
    #[inline]
    pub fn alpha_d(&self) -> f64 {
        self.alpha_d
    }

    /// Support radius 2h (m).
    #[inline]
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// W(r) in 1/m².
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.alpha_d * (2.0 / 3.0 - q * q + 0.5 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.alpha_d * (t * t * t / 6.0)
        } else {
            0.0
        }
    }

    /// ∂W/∂r in 1/m³.
    #[inline]
    pub fn dw_dr(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let c = self.alpha_d * self.inv_h;
        if q < 1.0 {
            c * (-2.0 * q + 1.5 * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.5 * c * t * t
        } else {
            0.0
        }
    }

    /// (∂W/∂r)/r, the factor F such that ∇_i W_ij = F · r_ij. Finite at r → 0
    /// (limit −2α_d/h²), so coincident particles give a zero gradient.
    #[inline]
    pub fn grad_factor(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let c = self.alpha_d * self.inv_h * self.inv_h;
        if q < 1.0 {
            c * (-2.0 + 1.5 * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.5 * c * t * t / q
        } else {
            0.0
        }
    }

    /// [`Self::w`] with both pieces evaluated and one selected, so that a loop over lanes vectorises:
    /// the same bits as `w` for every r ≥ 0.
    #[inline(always)]
    pub fn w_select(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let inner = self.alpha_d * (2.0 / 3.0 - q * q + 0.5 * q * q * q);
        let t = 2.0 - q;
        let outer = self.alpha_d * (t * t * t / 6.0);
        select_piece(q, inner, outer)
    }

    /// [`Self::grad_factor`] with both pieces evaluated and one selected (the outer piece's division by q
    /// is not selected at q = 0), so that a loop over lanes vectorises: the same bits as `grad_factor` for
    /// every r ≥ 0.
    #[inline(always)]
    pub fn grad_factor_select(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let c = self.alpha_d * self.inv_h * self.inv_h;
        let inner = c * (-2.0 + 1.5 * q);
        let t = 2.0 - q;
        let outer = -0.5 * c * t * t / q;
        select_piece(q, inner, outer)
    }

    /// W(r) and (∂W/∂r)/r together, without data-dependent branches (both pieces are
    /// evaluated and one is selected), for pair loops. Requires r > 0 or returns the r → 0
    /// limits; zero beyond 2h.
    #[inline(always)]
    pub fn w_and_grad_factor(&self, r: f64) -> (f64, f64) {
        // comparisons rather than f64::max, so that lanes of a pair loop vectorise (no NaN here)
        let pos = |v: f64| if v > 0.0 { v } else { 0.0 };
        let q = r * self.inv_h;
        let t2 = pos(2.0 - q);
        let t1 = pos(1.0 - q);
        let w = self.alpha_d * (t2 * t2 * t2 - 4.0 * t1 * t1 * t1) * (1.0 / 6.0);
        let c = self.alpha_d * self.inv_h * self.inv_h;
        let inner = -2.0 + 1.5 * q;
        let outer = -0.5 * t2 * t2 / if q > 1e-300 { q } else { 1e-300 };
        let f = c * if q < 1.0 { inner } else { outer };
        (w, f)
    }

    /// ∇_i W(|r_i − r_j|) for r_ij = r_i − r_j.
    #[inline]
    pub fn grad(&self, rij: [f64; 2]) -> [f64; 2] {
        let r = (rij[0] * rij[0] + rij[1] * rij[1]).sqrt();
        let f = self.grad_factor(r);
        [f * rij[0], f * rij[1]]
    }
}

/// The cubic spline's piece at q = r/h: `inner` for q < 1, `outer` for 1 ≤ q < 2, 0 beyond (a select, not
/// a branch, when both pieces are already computed).
#[inline(always)]
fn select_piece(q: f64, inner: f64, outer: f64) -> f64 {
    if q < 1.0 {
        inner
    } else if q < 2.0 {
        outer
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_at_origin_is_10_over_7_pi_h2() {
        let k = CubicSpline::new(0.37);
        let expect = 10.0 / (7.0 * PI * 0.37 * 0.37);
        assert!((k.w(0.0) - expect).abs() < 1e-12 * expect);
    }

    #[test]
    fn integrates_to_one_on_a_fine_lattice() {
        // Midpoint rule on a lattice of spacing h/100 over the support disk: the
        // kernel is C², so the quadrature error is far below the 1e-4 asked for.
        let k = CubicSpline::new(1.0);
        let ds = 0.01;
        let n = (2.0 / ds) as i64 + 1;
        let mut sum = 0.0;
        for i in -n..n {
            for j in -n..n {
                let x = (i as f64 + 0.5) * ds;
                let y = (j as f64 + 0.5) * ds;
                sum += k.w((x * x + y * y).sqrt()) * ds * ds;
            }
        }
        assert!((sum - 1.0).abs() < 1e-4, "∫W dA = {sum}");
    }

    #[test]
    fn zero_first_moment_and_gradient_moment_is_minus_identity() {
        // Σ V_j (x_j − x_i) ⊗ ∇_i W_ij = δ on a full lattice (the Γ of method.md §5.2).
        let s = 0.01;
        let k = CubicSpline::from_spacing(s, 1.8);
        let (mut m1, mut g) = ([0.0; 2], [[0.0; 2]; 2]);
        for i in -10..=10 {
            for j in -10..=10 {
                let xj = [i as f64 * s, j as f64 * s];
                let w = k.w((xj[0] * xj[0] + xj[1] * xj[1]).sqrt());
                let gw = k.grad([-xj[0], -xj[1]]);
                for a in 0..2 {
                    m1[a] += s * s * w * xj[a];
                    for b in 0..2 {
                        g[a][b] += s * s * xj[a] * gw[b];
                    }
                }
            }
        }
        assert!(m1[0].abs() < 1e-12 && m1[1].abs() < 1e-12);
        // The lattice quadrature of the moment at h = 1.8s is 0.993769 (checked independently in
        // double precision), so the discrete Γ differs from δ by 6.2e-3: bound it by 1e-2.
        assert!((g[0][0] - 1.0).abs() < 1e-2 && (g[1][1] - 1.0).abs() < 1e-2, "{g:?}");
        assert!(g[0][1].abs() < 1e-12 && g[1][0].abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_central_difference() {
        let k = CubicSpline::new(0.5);
        for &r in &[0.05, 0.3, 0.49, 0.51, 0.8, 0.99] {
            let d = 1e-6;
            let fd = (k.w(r + d) - k.w(r - d)) / (2.0 * d);
            assert!((k.dw_dr(r) - fd).abs() < 1e-6 * k.w(0.0) / k.h, "r = {r}");
            assert!((k.grad_factor(r) * r - k.dw_dr(r)).abs() < 1e-12);
            // the vector gradient in an arbitrary direction
            let rij = [r * 0.6, -r * 0.8];
            let g = k.grad(rij);
            let fx = (k.w(((rij[0] + d).powi(2) + rij[1].powi(2)).sqrt())
                - k.w(((rij[0] - d).powi(2) + rij[1].powi(2)).sqrt()))
                / (2.0 * d);
            assert!((g[0] - fx).abs() < 1e-6 * k.w(0.0) / k.h);
        }
        assert_eq!(k.w(2.0 * k.h), 0.0);
        for &r in &[1e-9, 0.05, 0.3, 0.49, 0.5, 0.51, 0.8, 0.99, 1.0, 1.2] {
            let (w, f) = k.w_and_grad_factor(r);
            assert!((w - k.w(r)).abs() < 1e-12 * k.w(0.0), "w at r = {r}");
            assert!((f - k.grad_factor(r)).abs() < 1e-9 * k.grad_factor(1e-9).abs(), "f at r = {r}");
        }
        assert_eq!(k.dw_dr(2.0 * k.h + 1e-9), 0.0);
    }

    #[test]
    fn select_forms_are_the_branched_forms_bit_for_bit() {
        // r = 0 (i itself in a list), both piece boundaries, beyond the support, and 10 000 points between
        let k = CubicSpline::new(0.0125);
        let mut rs = vec![0.0, k.h, 2.0 * k.h, 3.0 * k.h, f64::MIN_POSITIVE];
        rs.extend((0..10_000).map(|t| (t as f64 + 0.5) * 2.2 * k.h / 10_000.0));
        // the neighbouring doubles of each boundary (positive, so ±1 on the bits)
        rs.extend(
            [k.h, 2.0 * k.h]
                .iter()
                .flat_map(|&b| [f64::from_bits(b.to_bits() - 1), f64::from_bits(b.to_bits() + 1)]),
        );
        for r in rs {
            assert_eq!(k.w_select(r).to_bits(), k.w(r).to_bits(), "w at r = {r:e}");
            assert_eq!(k.grad_factor_select(r).to_bits(), k.grad_factor(r).to_bits(), "F at r = {r:e}");
        }
    }
}
