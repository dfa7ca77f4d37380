//! ISPH Laplacian, docs/method.md §5.1, Eq. (20a) (Cummins & Rudman / Shao & Lo):
//! ∇²p_i ≈ Σ_j c_ij (p_i − p_j), c_ij = 2 V_j (r_ij · ∇_iW_ij)/(r_ij² + η²) < 0 (1/m²).
//! Row: A_ii = Σ_j c_ij, A_ij = −c_ij. Sums over included neighbours inside 2h (see mod.rs).

use super::SphOperator;

impl SphOperator<'_> {
    /// c_ij = 2 V_j F r² / (r² + η²) from the pair data (1/m²).
    #[inline]
    pub(crate) fn isph_coefficient(&self, vf: f64, r2: f64) -> f64 {
        2.0 * vf * r2 / (r2 + self.eta2)
    }

    /// Eq. (20a) applied to `f` at particle i (units of f per m²).
    pub fn isph_laplacian(&self, i: usize, f: &[f64]) -> f64 {
        let fi = f[i];
        let mut sum = 0.0;
        self.for_each_pair(i, |p| sum += self.isph_coefficient(p.vf, p.r2) * (fi - f[p.j as usize]));
        sum
    }

    /// Append the row of Eq. (20a) at particle i: (i, Σ c_ij) first, then (j, −c_ij) (1/m²).
    pub fn isph_laplacian_row(&self, i: usize, out: &mut Vec<(u32, f64)>) {
        let start = out.len();
        out.push((i as u32, 0.0));
        let mut diag = 0.0;
        self.for_each_pair(i, |p| {
            let c = self.isph_coefficient(p.vf, p.r2);
            diag += c;
            out.push((p.j, -c));
        });
        out[start].1 = diag;
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_diagonal_once, row_vs_apply, Cloud};

    #[test]
    fn row_equals_apply_and_sums_to_zero() {
        let cloud = Cloud::new(30, 1.2, 17);
        let op = cloud.op();
        let f: Vec<f64> = cloud.pos.iter().map(|p| (3.0 * p[0]).sin() * (2.0 * p[1]).cos() + p[0]).collect();
        let mut row = Vec::new();
        for i in 0..cloud.pos.len() {
            row.clear();
            op.isph_laplacian_row(i, &mut row);
            assert_diagonal_once(i, &row);
            // same terms summed in a different order: a few ulps of the term magnitudes
            assert!(row_vs_apply(op.isph_laplacian(i, &f), &row, &f) < 1e-13);
            let sum: f64 = row.iter().map(|e| e.1).sum();
            let scale: f64 = row.iter().map(|e| e.1.abs()).sum();
            assert!(sum.abs() < 1e-14 * scale, "row sum {sum}");
        }
    }

    #[test]
    fn close_to_exact_for_quadratic_on_regular_interior() {
        // On the k = 0 lattice the (20a) kernel moments are near their continuous values: for p = x²+y²
        // (∇²p = 4) the error is the η² regularisation (≈ 1%) plus the lattice quadrature error (≈ 1%);
        // 5% bounds both while still failing for any sign or factor-2 error.
        let cloud = Cloud::new(30, 0.0, 1);
        let op = cloud.op();
        let f: Vec<f64> = cloud.pos.iter().map(|p| p[0] * p[0] + p[1] * p[1]).collect();
        let mut n = 0;
        for i in cloud.interior() {
            let l = op.isph_laplacian(i, &f);
            assert!((l - 4.0).abs() < 0.2, "∇²p = {l}");
            n += 1;
        }
        assert!(n > 100);
    }

    #[test]
    fn excluded_particles_are_left_out() {
        let mut cloud = Cloud::new(20, 0.5, 4);
        let f: Vec<f64> = cloud.pos.iter().map(|p| p[0] * p[1]).collect();
        let i = 210;
        let j = cloud.nbrs.of(i)[0] as usize;
        let mut row = Vec::new();
        cloud.op().isph_laplacian_row(i, &mut row);
        let a_ij = row.iter().find(|e| e.0 as usize == j).unwrap().1;
        let full = cloud.op().isph_laplacian(i, &f);
        cloud.include[j] = false;
        let op = cloud.op();
        row.clear();
        op.isph_laplacian_row(i, &mut row);
        assert!(row.iter().all(|e| e.0 as usize != j));
        // removing j removes exactly the term c_ij (f_i − f_j) = −A_ij (f_i − f_j); values O(1e3)
        let reduced = op.isph_laplacian(i, &f);
        assert!((full - reduced + a_ij * (f[i] - f[j])).abs() < 1e-12 * full.abs().max(1.0));
    }
}
