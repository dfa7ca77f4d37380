//! Corrected (Schwaiger) Laplacian, docs/method.md §5.2: Eq. (20b)
//! ∇²p_i ≈ (2/τ_i) Σ_j c_ij [p_ij − r_ij·⟨∇p⟩_i], with the kernel gradient (20c, CISPH1) or the moment-corrected
//! gradient (20d, CISPH2) ⟨∇p⟩_i = Γ_i^{−T} Σ_j V_j (p_j − p_i) ∇_iW_ij, Γ_i^{αβ} = Σ_j V_j (x_j−x_i)^α ∂_βW_ij,
//! τ_i = −Σ_j V_j (r_ij·∇_iW_ij) r²/(r²+η²) (default) or tr Γ_i (option). c_ij as in (20a), see isph.rs.
//! Row (closed form of §5.2): A_ii = (2/τ)[Σc + b·Σ_k g_ik], A_ik = (2/τ)[−c_ik − b·g_ik], b = Σ c_ij r_ij.

use super::SphOperator;

/// Normaliser of Eq. (20b).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normaliser {
    /// τ_i, the η-consistent trace: (20b) is then exact for a + b·x + λ|x|²/2 with the exact gradient.
    #[default]
    Tau,
    /// tr Γ_i: leaves an O(η²/r²) error.
    Trace,
}

/// Form of the kernel gradient (20c) inside CISPH1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Cisph1Gradient {
    /// Σ_j V_j (p_j − p_i) ∇_iW_ij (default; matches Fig. 3).
    #[default]
    Difference,
    /// Σ_j V_j p_j ∇_iW_ij (the paper's description; §15 Q6).
    Plain,
}

/// Options of the corrected Laplacian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CorrectedOptions {
    /// τ (default) or tr Γ.
    pub normaliser: Normaliser,
    /// Difference (default) or plain kernel gradient for CISPH1.
    pub cisph1_gradient: Cisph1Gradient,
}

/// The gradient estimate used inside (20b).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GradientKind {
    /// (20c) in the given form.
    Kernel(Cisph1Gradient),
    /// (20d).
    MomentCorrected,
}

/// Neighbour sums of particle i needed by (20b)–(20d).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    /// Σ c_ij (1/m²).
    sum_c: f64,
    /// b = Σ c_ij r_ij (1/m).
    b: [f64; 2],
    /// Γ^{αβ} (dimensionless).
    gamma: [[f64; 2]; 2],
    /// τ (dimensionless).
    tau: f64,
    /// Σ V_j ∇_iW_ij (1/m).
    sum_grad_w: [f64; 2],
}

impl Moments {
    #[inline]
    fn add(&mut self, c: f64, vf: f64, rij: [f64; 2], r2: f64, eta2: f64) {
        self.sum_c += c;
        self.b[0] += c * rij[0];
        self.b[1] += c * rij[1];
        // (x_j − x_i)^α ∂_βW_ij = (−r_ij^α)(F r_ij^β)
        for a in 0..2 {
            for b in 0..2 {
                self.gamma[a][b] -= vf * rij[a] * rij[b];
            }
        }
        self.tau -= vf * r2 * r2 / (r2 + eta2);
        self.sum_grad_w[0] += vf * rij[0];
        self.sum_grad_w[1] += vf * rij[1];
    }

    #[inline]
    fn normaliser(&self, n: Normaliser) -> f64 {
        match n {
            Normaliser::Tau => self.tau,
            Normaliser::Trace => self.gamma[0][0] + self.gamma[1][1],
        }
    }
}

/// 2/normaliser, or 0 for an empty neighbourhood.
#[inline]
fn two_over(norm: f64) -> f64 {
    if norm > 0.0 {
        2.0 / norm
    } else {
        0.0
    }
}

/// Γ^{−T}, or the identity when Γ is singular (|det Γ| < 1e-12 · max|Γ_αβ|², e.g. collinear neighbours).
#[inline]
pub fn moment_inverse_transpose(g: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    let scale = g[0][0].abs().max(g[1][1].abs()).max(g[0][1].abs()).max(g[1][0].abs());
    if det.is_nan() || det.abs() <= 1e-12 * scale * scale {
        return [[1.0, 0.0], [0.0, 1.0]];
    }
    let inv = 1.0 / det;
    // (Γᵀ)⁻¹ with Γᵀ = [[g00, g10], [g01, g11]]
    [[g[1][1] * inv, -g[1][0] * inv], [-g[0][1] * inv, g[0][0] * inv]]
}

#[inline]
fn mat_vec(m: [[f64; 2]; 2], v: [f64; 2]) -> [f64; 2] {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

impl SphOperator<'_> {
    fn moments(&self, i: usize) -> Moments {
        let mut m = Moments::default();
        self.for_each_pair(i, |p| m.add(self.isph_coefficient(p.vf, p.r2), p.vf, p.rij, p.r2, self.eta2));
        m
    }

    /// Moment tensor Γ_i^{αβ} = Σ_j V_j (x_j^α − x_i^α) ∂_βW_ij (dimensionless; δ^{αβ} for full support).
    pub fn moment_tensor(&self, i: usize) -> [[f64; 2]; 2] {
        self.moments(i).gamma
    }

    /// τ_i = −Σ_j V_j (r_ij·∇_iW_ij) r_ij²/(r_ij² + η²) (dimensionless; ≈ 2 for full support).
    pub fn tau(&self, i: usize) -> f64 {
        self.moments(i).tau
    }

    /// Kernel gradient (20c) of `f` at i (units of f per m), in the difference or plain form.
    pub fn kernel_gradient(&self, i: usize, f: &[f64], form: Cisph1Gradient) -> [f64; 2] {
        let fi = match form {
            Cisph1Gradient::Difference => f[i],
            Cisph1Gradient::Plain => 0.0,
        };
        let mut g = [0.0; 2];
        self.for_each_pair(i, |p| {
            let w = p.vf * (f[p.j as usize] - fi);
            g[0] += w * p.rij[0];
            g[1] += w * p.rij[1];
        });
        g
    }

    /// Moment-corrected gradient (20d) of `f` at i: Γ_i^{−T} Σ_j V_j (f_j − f_i) ∇_iW_ij, exact for linear f.
    pub fn corrected_gradient(&self, i: usize, f: &[f64]) -> [f64; 2] {
        let fi = f[i];
        let mut m = Moments::default();
        let mut s = [0.0; 2];
        self.for_each_pair(i, |p| {
            m.add(0.0, p.vf, p.rij, p.r2, self.eta2);
            let w = p.vf * (f[p.j as usize] - fi);
            s[0] += w * p.rij[0];
            s[1] += w * p.rij[1];
        });
        mat_vec(moment_inverse_transpose(m.gamma), s)
    }

    /// Eq. (20b) with a caller-supplied gradient `grad` at i (e.g. the exact one), units of f per m².
    pub fn corrected_laplacian_with_gradient(
        &self,
        i: usize,
        f: &[f64],
        grad: [f64; 2],
        normaliser: Normaliser,
    ) -> f64 {
        let fi = f[i];
        let mut m = Moments::default();
        let mut sum_cf = 0.0;
        self.for_each_pair(i, |p| {
            let c = self.isph_coefficient(p.vf, p.r2);
            m.add(c, p.vf, p.rij, p.r2, self.eta2);
            sum_cf += c * (fi - f[p.j as usize]);
        });
        two_over(m.normaliser(normaliser)) * (sum_cf - dot(m.b, grad))
    }

    /// CISPH1: Eq. (20b) with the kernel gradient (20c) of `f`, at i (units of f per m²).
    pub fn cisph1_laplacian(&self, i: usize, f: &[f64], opts: CorrectedOptions) -> f64 {
        self.corrected_laplacian(i, f, GradientKind::Kernel(opts.cisph1_gradient), opts.normaliser)
    }

    /// CISPH2: Eq. (20b) with the moment-corrected gradient (20d) of `f`, at i (units of f per m²).
    pub fn cisph2_laplacian(&self, i: usize, f: &[f64], normaliser: Normaliser) -> f64 {
        self.corrected_laplacian(i, f, GradientKind::MomentCorrected, normaliser)
    }

    /// Append the CISPH1 row at i (diagonal first, 1/m²).
    pub fn cisph1_laplacian_row(&self, i: usize, opts: CorrectedOptions, out: &mut Vec<(u32, f64)>) {
        self.corrected_laplacian_row(i, GradientKind::Kernel(opts.cisph1_gradient), opts.normaliser, out)
    }

    /// Append the CISPH2 row at i (diagonal first, 1/m²).
    pub fn cisph2_laplacian_row(&self, i: usize, normaliser: Normaliser, out: &mut Vec<(u32, f64)>) {
        self.corrected_laplacian_row(i, GradientKind::MomentCorrected, normaliser, out)
    }

    /// (20b) in one pass: every sum (Σ c f_ij, b, Γ, τ, gradient sum) is accumulated together.
    fn corrected_laplacian(&self, i: usize, f: &[f64], kind: GradientKind, normaliser: Normaliser) -> f64 {
        let fi = f[i];
        let f_ref = match kind {
            GradientKind::Kernel(Cisph1Gradient::Plain) => 0.0,
            _ => fi,
        };
        let mut m = Moments::default();
        let mut sum_cf = 0.0;
        let mut s = [0.0; 2];
        self.for_each_pair(i, |p| {
            let c = self.isph_coefficient(p.vf, p.r2);
            m.add(c, p.vf, p.rij, p.r2, self.eta2);
            let fj = f[p.j as usize];
            sum_cf += c * (fi - fj);
            let w = p.vf * (fj - f_ref);
            s[0] += w * p.rij[0];
            s[1] += w * p.rij[1];
        });
        let grad = match kind {
            GradientKind::MomentCorrected => mat_vec(moment_inverse_transpose(m.gamma), s),
            GradientKind::Kernel(_) => s,
        };
        two_over(m.normaliser(normaliser)) * (sum_cf - dot(m.b, grad))
    }

    /// Row of (20b): pass 1 gathers the moments, pass 2 pushes A_ik = (2/τ)[−c_ik − b·g_ik].
    fn corrected_laplacian_row(
        &self,
        i: usize,
        kind: GradientKind,
        normaliser: Normaliser,
        out: &mut Vec<(u32, f64)>,
    ) {
        let m = self.moments(i);
        let scale = two_over(m.normaliser(normaliser));
        // g_ik = V_k M ∇_iW_ik with M = Γ^{−T} (CISPH2) or I; b·(M v) = (Mᵀ b)·v
        let mt_b = match kind {
            GradientKind::MomentCorrected => {
                let mi = moment_inverse_transpose(m.gamma);
                [mi[0][0] * m.b[0] + mi[1][0] * m.b[1], mi[0][1] * m.b[0] + mi[1][1] * m.b[1]]
            }
            GradientKind::Kernel(_) => m.b,
        };
        let diag = match kind {
            GradientKind::Kernel(Cisph1Gradient::Plain) => m.sum_c,
            _ => m.sum_c + dot(mt_b, m.sum_grad_w),
        };
        out.push((i as u32, scale * diag));
        self.for_each_pair(i, |p| {
            let c = self.isph_coefficient(p.vf, p.r2);
            let bg = p.vf * dot(mt_b, p.rij);
            out.push((p.j, scale * (-c - bg)));
        });
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_diagonal_once, row_vs_apply, Cloud};
    use super::*;

    fn all_options() -> Vec<CorrectedOptions> {
        let mut v = Vec::new();
        for normaliser in [Normaliser::Tau, Normaliser::Trace] {
            for cisph1_gradient in [Cisph1Gradient::Difference, Cisph1Gradient::Plain] {
                v.push(CorrectedOptions { normaliser, cisph1_gradient });
            }
        }
        v
    }

    #[test]
    fn cisph2_gradient_reproduces_linear_fields_on_disordered_particles() {
        // every particle, boundary ones included (truncated support): the Γ^{−T} correction is exact for
        // linear f on any set with nonsingular Γ. Gradient O(3), sums of ~40 terms: 1e-10 is round-off.
        let cloud = Cloud::new(30, 1.2, 5);
        let op = cloud.op();
        let f: Vec<f64> = cloud.pos.iter().map(|p| 0.7 + 2.0 * p[0] - 3.0 * p[1]).collect();
        for i in 0..cloud.pos.len() {
            let g = op.corrected_gradient(i, &f);
            assert!((g[0] - 2.0).abs() < 1e-10 && (g[1] + 3.0).abs() < 1e-10, "i = {i}: {g:?}");
        }
        // and the uncorrected kernel gradient is not exact there (so the check above is not vacuous)
        let worst = (0..cloud.pos.len())
            .map(|i| (op.kernel_gradient(i, &f, Cisph1Gradient::Difference)[0] - 2.0).abs())
            .fold(0.0, f64::max);
        assert!(worst > 1e-2, "kernel gradient unexpectedly exact: {worst}");
    }

    #[test]
    fn corrected_laplacian_with_exact_gradient_is_exact_for_isotropic_quadratics() {
        // §5.2: with τ, (20b) is exact for a + b·x + λ|x|²/2 on any particle set (boundary particles too).
        // ∇²p = 2λ = 5; terms are O(1/s²·s²) = O(1) per pair with ~40 pairs: 1e-9 absolute is round-off.
        let cloud = Cloud::new(30, 1.2, 8);
        let op = cloud.op();
        let (a, b, lam) = (0.4, [1.5, -0.8], 2.5);
        let f: Vec<f64> = cloud
            .pos
            .iter()
            .map(|p| a + b[0] * p[0] + b[1] * p[1] + 0.5 * lam * (p[0] * p[0] + p[1] * p[1]))
            .collect();
        let mut worst_trace: f64 = 0.0;
        for i in 0..cloud.pos.len() {
            let x = cloud.pos[i];
            let grad = [b[0] + lam * x[0], b[1] + lam * x[1]];
            let l = op.corrected_laplacian_with_gradient(i, &f, grad, Normaliser::Tau);
            assert!((l - 2.0 * lam).abs() < 1e-9, "i = {i}: {l}");
            let lt = op.corrected_laplacian_with_gradient(i, &f, grad, Normaliser::Trace);
            worst_trace = worst_trace.max((lt - 2.0 * lam).abs());
        }
        // tr Γ instead of τ leaves the O(η²/r²) error §5.2 describes: visible, but small (≪ 10 %)
        assert!(worst_trace > 1e-4 && worst_trace < 0.1 * 2.0 * lam, "trace error {worst_trace}");
    }

    #[test]
    fn cisph2_laplacian_exact_for_linear_fields() {
        // the CISPH2 gradient is exact for linear f, so p_ij − r_ij·∇p = 0 pairwise: L = 0 to round-off
        // (terms O(1/s) · O(s) · 40 pairs · 1e-16 · 1/τ ≈ 1e-13).
        let cloud = Cloud::new(30, 1.2, 9);
        let op = cloud.op();
        let f: Vec<f64> = cloud.pos.iter().map(|p| -1.0 + 4.0 * p[0] + 2.0 * p[1]).collect();
        for i in 0..cloud.pos.len() {
            assert!(op.cisph2_laplacian(i, &f, Normaliser::Tau).abs() < 1e-9);
        }
    }

    #[test]
    fn rows_equal_apply_forms() {
        let cloud = Cloud::new(30, 1.2, 21);
        let op = cloud.op();
        let f: Vec<f64> =
            cloud.pos.iter().map(|p| (5.0 * p[0] + 1.0).cos() * (3.0 * p[1]).sin() + 2.0).collect();
        let mut row = Vec::new();
        for opts in all_options() {
            for i in 0..cloud.pos.len() {
                row.clear();
                op.cisph1_laplacian_row(i, opts, &mut row);
                assert_diagonal_once(i, &row);
                // same products, summed in a different order: tens of ulps of Σ|terms|
                let e1 = row_vs_apply(op.cisph1_laplacian(i, &f, opts), &row, &f);
                row.clear();
                op.cisph2_laplacian_row(i, opts.normaliser, &mut row);
                assert_diagonal_once(i, &row);
                let e2 = row_vs_apply(op.cisph2_laplacian(i, &f, opts.normaliser), &row, &f);
                assert!(e1 < 1e-13 && e2 < 1e-13, "i = {i}, {opts:?}: {e1} {e2}");
            }
        }
    }

    #[test]
    fn difference_form_rows_sum_to_zero() {
        // constant f: difference gradients vanish and so does every c_ij p_ij → rows sum to 0
        let cloud = Cloud::new(20, 1.2, 2);
        let op = cloud.op();
        let mut row = Vec::new();
        for i in 0..cloud.pos.len() {
            for two in [false, true] {
                row.clear();
                if two {
                    op.cisph2_laplacian_row(i, Normaliser::Tau, &mut row);
                } else {
                    op.cisph1_laplacian_row(i, CorrectedOptions::default(), &mut row);
                }
                let sum: f64 = row.iter().map(|e| e.1).sum();
                let scale: f64 = row.iter().map(|e| e.1.abs()).sum();
                assert!(sum.abs() < 1e-13 * scale, "row sum {sum} of {scale}");
            }
        }
    }

    #[test]
    fn full_support_moments() {
        // Interior of the regular lattice: the lattice sum of Γ_xx at h = 1.8 s is 0.99377 (direct sum, checked
        // independently), a quadrature error of the C² kernel that decays like (s/h)⁴ (Poisson summation);
        // Γ_xy vanishes by symmetry up to round-off of O(1) terms. τ is below tr Γ by the η² share (≈ 1 %).
        let cloud = Cloud::new(30, 0.0, 1);
        let op = cloud.op();
        for i in cloud.interior() {
            let g = op.moment_tensor(i);
            assert!((g[0][0] - 0.993769).abs() < 1e-5 && (g[1][1] - 0.993769).abs() < 1e-5, "{g:?}");
            assert!(g[0][1].abs() < 1e-12, "{g:?}");
            let t = op.tau(i);
            assert!(t < g[0][0] + g[1][1] && t > 0.98 * (g[0][0] + g[1][1]), "τ = {t}");
        }
    }
}
