//! Particle Laplacian operators of docs/method.md §5 (ISPH 20a; corrected 20b with gradients 20c/20d) and
//! the ISPH_R circle-mean estimator of §6.4, each as "apply to a field" and "matrix row coefficients".
//!
//! Conventions: r_ij = r_i − r_j, ∇_iW_ij = F(r_ij) r_ij (kernel.rs), V_j = m_j/ρ_j (m²). Sums run over the
//! neighbours j of i in the list with `include[j]` true and r_ij < 2h. Rows are pushed as (column, coefficient)
//! with the diagonal first and exactly once, so Σ coeff · f[col] equals the apply form.

pub mod corrected;
pub mod isph;
pub mod rankine;

use crate::core::kernel::CubicSpline;
use crate::core::neighbours::NeighbourList;
use crate::core::pair_loops::for_each_pair;
use crate::core::simd::Simd;

pub use corrected::{Cisph1Gradient, CorrectedOptions, Normaliser};
pub use rankine::{CentreTerm, RankineOperator, RankineOptions};

/// Which SPH Laplacian of §5 to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Laplacian {
    /// Eq. (20a): Cummins–Rudman / Shao–Lo.
    Isph,
    /// Eq. (20b) with the kernel gradient (20c).
    Cisph1,
    /// Eq. (20b) with the moment-corrected gradient (20d).
    Cisph2,
}

/// The data every SPH operator of §5 reads.
#[derive(Debug, Clone, Copy)]
pub struct SphOperator<'a> {
    /// Positions (m).
    pub pos: &'a [[f64; 2]],
    /// Particle volumes V_j = m_j/ρ_j (m²).
    pub vol: &'a [f64],
    /// Smoothing kernel (support 2h).
    pub kernel: CubicSpline,
    /// Regulariser η² (m²), 0.01h² by default.
    pub eta2: f64,
    /// Neighbour lists, built with a radius ≥ 2h.
    pub nbrs: &'a NeighbourList,
    /// `include[j] == false` leaves j out of every sum (e.g. dummy particles).
    pub include: &'a [bool],
}

/// One neighbour pair (i, j) inside the kernel support.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pair {
    /// Neighbour index j.
    pub j: u32,
    /// r_ij = r_i − r_j (m).
    pub rij: [f64; 2],
    /// r_ij² (m²).
    pub r2: f64,
    /// V_j F(r_ij), so that V_j ∇_iW_ij = vf · r_ij (1/m²).
    pub vf: f64,
}

impl<'a> SphOperator<'a> {
    /// Operator context; η² = `eta2_over_h2` · h².
    pub fn new(
        pos: &'a [[f64; 2]],
        vol: &'a [f64],
        kernel: CubicSpline,
        eta2_over_h2: f64,
        nbrs: &'a NeighbourList,
        include: &'a [bool],
    ) -> Self {
        assert!(pos.len() == vol.len() && pos.len() == include.len() && nbrs.len() == pos.len());
        Self { pos, vol, kernel, eta2: eta2_over_h2 * kernel.h * kernel.h, nbrs, include }
    }

    /// Call `g` for every included neighbour j of i with r_ij < 2h.
    #[inline]
    pub(crate) fn for_each_pair(&self, i: usize, mut g: impl FnMut(Pair)) {
        let support2 = self.kernel.support() * self.kernel.support();
        let k = self.kernel;
        // the kernel factors a batch of neighbours at a time (pair_loops.rs), the pairs in list order
        let kern = |r: f64| (0.0, k.grad_factor_select(r));
        for_each_pair(Simd::best(), self.pos[i], self.pos, self.nbrs.of(i), kern, |ju, rij, _, f| {
            if !self.include[ju] {
                return true;
            }
            let r2 = rij[0] * rij[0] + rij[1] * rij[1];
            if r2 >= support2 {
                return true;
            }
            g(Pair { j: ju as u32, rij, r2, vf: self.vol[ju] * f });
            true
        });
    }

    /// The Laplacian of `f` at particle i (units of f per m²) with the chosen discretisation.
    pub fn laplacian(&self, kind: Laplacian, opts: CorrectedOptions, i: usize, f: &[f64]) -> f64 {
        match kind {
            Laplacian::Isph => self.isph_laplacian(i, f),
            Laplacian::Cisph1 => self.cisph1_laplacian(i, f, opts),
            Laplacian::Cisph2 => self.cisph2_laplacian(i, f, opts.normaliser),
        }
    }

    /// Append the row of the chosen Laplacian at particle i to `out` (diagonal first, 1/m²).
    pub fn laplacian_row(
        &self,
        kind: Laplacian,
        opts: CorrectedOptions,
        i: usize,
        out: &mut Vec<(u32, f64)>,
    ) {
        match kind {
            Laplacian::Isph => self.isph_laplacian_row(i, out),
            Laplacian::Cisph1 => self.cisph1_laplacian_row(i, opts, out),
            Laplacian::Cisph2 => self.cisph2_laplacian_row(i, opts.normaliser, out),
        }
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::core::neighbours::CellGrid;
    use crate::core::rng::SplitMix64;

    /// A disordered particle set: n×n cells of side s on [0, n s]², each particle displaced from its cell
    /// centre by k·s·(U − 0.5) in x then y, with V = s², h = 1.8 s, neighbour radius 2h.
    pub struct Cloud {
        pub pos: Vec<[f64; 2]>,
        pub vol: Vec<f64>,
        pub include: Vec<bool>,
        pub nbrs: NeighbourList,
        pub kernel: CubicSpline,
        pub s: f64,
    }

    impl Cloud {
        pub fn new(n: usize, k: f64, seed: u64) -> Self {
            let s = 1.0 / n as f64;
            let mut rng = SplitMix64::new(seed);
            let mut pos = Vec::with_capacity(n * n);
            for iy in 0..n {
                for ix in 0..n {
                    let ux = rng.next_f64();
                    let uy = rng.next_f64();
                    pos.push([
                        (ix as f64 + 0.5 + k * (ux - 0.5)) * s,
                        (iy as f64 + 0.5 + k * (uy - 0.5)) * s,
                    ]);
                }
            }
            let kernel = CubicSpline::from_spacing(s, 1.8);
            let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], kernel.support());
            let mut nbrs = NeighbourList::default();
            grid.build(&pos, kernel.support(), &mut nbrs);
            let np = pos.len();
            Self { pos, vol: vec![s * s; np], include: vec![true; np], nbrs, kernel, s }
        }

        pub fn op(&self) -> SphOperator<'_> {
            SphOperator::new(&self.pos, &self.vol, self.kernel, 0.01, &self.nbrs, &self.include)
        }

        /// Particles at least 2h from the boundary of [0,1]² (full kernel support).
        pub fn interior(&self) -> impl Iterator<Item = usize> + '_ {
            let m = self.kernel.support();
            (0..self.pos.len()).filter(move |&i| {
                let p = self.pos[i];
                p[0] > m && p[0] < 1.0 - m && p[1] > m && p[1] < 1.0 - m
            })
        }
    }

    /// |Σ row·f − apply| divided by Σ |coeff · f[col]|, the natural round-off scale of either sum.
    pub fn row_vs_apply(apply: f64, row: &[(u32, f64)], f: &[f64]) -> f64 {
        let from_row: f64 = row.iter().map(|&(j, c)| c * f[j as usize]).sum();
        let scale: f64 = row.iter().map(|&(j, c)| (c * f[j as usize]).abs()).sum();
        (from_row - apply).abs() / scale.max(f64::MIN_POSITIVE)
    }

    /// Exactly one diagonal entry, and it comes first.
    pub fn assert_diagonal_once(i: usize, row: &[(u32, f64)]) {
        assert_eq!(row[0].0 as usize, i, "diagonal must come first");
        assert_eq!(row.iter().filter(|e| e.0 as usize == i).count(), 1, "diagonal must appear once");
    }
}
