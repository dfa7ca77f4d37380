//! ISPH_R circle-mean operator, docs/method.md §6.4 (Eq. 33) and §6.5: the row
//! A_IJ = (1/N_θ) Σ_k Φ_J(x_k) − Φ_J(x_I), x_k = x_I + R_I e_k, θ_k = 2π(k−1)/N_θ, with MLS shape functions
//! (§6.3, mls.rs) and the MLS centre term (nodal δ_IJ as a debug option); read as a Laplacian it is
//! (4/R_I²)(⟨p^h⟩_circle − p^h(x_I)). R_I = c_R · min(d_min,I, s). MLS candidates: I and its included
//! neighbours in the list, which must have been built with a radius ≥ r_w + c_R s. The row can also return
//! the circle mean of the normal component of a vector field interpolated with the same shape functions,
//! ⟨u^h·e_k⟩, from which ISPH_R forms its velocity term (R_I/2)⟨u*·n⟩ (§6.2).
//!
//! Optional stabilisation (not in the paper): θ (R_I/r_w)² (p^h_q(x_I) − p_I) added to the row, p^h_q the
//! quadratic MLS fit at x_I (linear where the quadratic one is not full; no term where neither is). Read as
//! a Laplacian it is θ (4/r_w²)(p^h_q(x_I) − p_I): zero for every quadratic field (so the row keeps its
//! zero sum, its linear and, with the quadratic basis, quadratic exactness), but a diagonal penalty on the
//! pressure modes at the particle scale, which the circle mean of the smooth MLS field barely sees (the
//! row's symbol at k s = π is about a tenth of the SPH Laplacian's; `examples/isphr_modes.rs`).

use std::mem::MaybeUninit;
use std::sync::OnceLock;

use crate::core::mls::{Mls, MlsBasis, MlsFit, BATCH_CANDIDATES_MAX};
use crate::core::neighbours::NeighbourList;
use crate::core::simd::Simd;

/// Largest supported number of circle points.
pub const MAX_N_THETA: usize = 64;

/// Most candidates within r_w + R_I that a row keeps on the stack (about 30 at r_w = 2.5 s, R_I = s/2);
/// a row with more fits over its whole neighbour list.
const NEAR_MAX: usize = 128;
const _: () = assert!(NEAR_MAX <= BATCH_CANDIDATES_MAX);

/// Circle points fitted together by one [`Mls::shapes_batch`] call.
const BATCH: usize = 8;

/// Centre term p^h(x_I) of the circle-mean row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CentreTerm {
    /// MLS value Σ_J Φ_J(x_I) p_J (default, as in the MLPG_R code).
    #[default]
    Mls,
    /// Nodal value p_I (debug only; §6.4 explains why it is ~10× less accurate).
    Nodal,
}

/// A row's near candidates for `RankineOperator::near_fits`: row `i` of radius `r`, the field `u` of the
/// velocity term, the candidates `j` within r_w + R_I and their slots `idx` in the row at `out[start..]`.
#[derive(Clone, Copy)]
struct Near<'a> {
    i: usize,
    r: f64,
    u: Option<&'a [[f64; 2]]>,
    idx: &'a [u32],
    j: &'a [u32],
    start: usize,
}

/// Settings of the ISPH_R row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankineOptions {
    /// MLS approximation used on the circle and at the centre.
    pub mls: Mls,
    /// Number of circle points N_θ (default 8).
    pub n_theta: usize,
    /// c_R in R_I = c_R min(d_min, s) (default 0.5).
    pub c_r: f64,
    /// Initial particle spacing s (m): the cap of d_min.
    pub spacing: f64,
    /// Centre term (default MLS).
    pub centre: CentreTerm,
    /// Stabilisation weight θ ≥ 0 of θ (R_I/r_w)² (p^h_q(x_I) − p_I) (0: the paper's row).
    pub stabilisation: f64,
}

/// The ISPH_R operator over a particle set.
#[derive(Debug, Clone)]
pub struct RankineOperator<'a> {
    /// Positions (m).
    pub pos: &'a [[f64; 2]],
    /// Neighbour lists (radius ≥ r_w + c_R s).
    pub nbrs: &'a NeighbourList,
    /// `include[j] == false` leaves j out of the MLS fits (e.g. dummy particles).
    pub include: &'a [bool],
    /// Settings.
    pub opts: RankineOptions,
    /// Unit directions e_k of the circle points (N_θ of them).
    dirs: &'static [[f64; 2]],
    /// Quadratic then linear MLS (weight and r_w of `opts.mls`) for the stabilisation term.
    stab_fits: [Mls; 2],
}

/// The N_θ unit directions e_k = (cos θ_k, sin θ_k), θ_k = 2πk/N_θ, from a table computed once for every
/// N_θ ≤ MAX_N_THETA (an operator is made per row, and 2N_θ trigonometric calls per row showed in the
/// profile).
fn circle_directions(n_theta: usize) -> &'static [[f64; 2]] {
    static TABLE: OnceLock<Vec<Vec<[f64; 2]>>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..=MAX_N_THETA)
            .map(|n| {
                (0..n)
                    .map(|k| {
                        let theta = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                        [theta.cos(), theta.sin()]
                    })
                    .collect()
            })
            .collect()
    });
    &table[n_theta]
}

impl<'a> RankineOperator<'a> {
    /// Operator over `pos` with neighbour lists built with radius `list_radius` (m).
    pub fn new(
        pos: &'a [[f64; 2]],
        nbrs: &'a NeighbourList,
        include: &'a [bool],
        list_radius: f64,
        opts: RankineOptions,
    ) -> Self {
        assert!(opts.n_theta >= 1 && opts.n_theta <= MAX_N_THETA, "N_θ must be in 1..={MAX_N_THETA}");
        assert!(opts.c_r > 0.0 && opts.spacing > 0.0);
        assert!(opts.stabilisation >= 0.0 && opts.stabilisation.is_finite(), "stabilisation must be ≥ 0");
        assert!(
            opts.mls.rw + opts.c_r * opts.spacing <= list_radius * (1.0 + 1e-12),
            "neighbour list radius {list_radius} < r_w + c_R s: circle-point MLS would miss candidates"
        );
        assert!(pos.len() == include.len() && nbrs.len() == pos.len());
        let stab_fits = [
            Mls::new(MlsBasis::Quadratic, opts.mls.weight, opts.mls.rw),
            Mls::new(MlsBasis::Linear, opts.mls.weight, opts.mls.rw),
        ];
        Self { pos, nbrs, include, opts, dirs: circle_directions(opts.n_theta), stab_fits }
    }

    /// The stabilisation weight c = θ (R_I/r_w)² of a row of radius `r`, and whether the row has the term.
    #[inline]
    fn stabilisation_weight(&self, r: f64) -> Option<f64> {
        (self.opts.stabilisation > 0.0).then(|| self.opts.stabilisation * (r / self.opts.mls.rw).powi(2))
    }

    /// Call `add(idx, j, Φ^q_j(x_I))` with the shape functions of the stabilisation fit at `xi`: the
    /// quadratic MLS if its full fit exists, else the linear one; false (and no call) if neither does.
    fn stabilisation_fit<C, F>(&self, xi: [f64; 2], cands: C, mut add: F) -> bool
    where
        C: Iterator<Item = u32> + Clone,
        F: FnMut(usize, u32, f64),
    {
        self.stab_fits
            .iter()
            .any(|m| m.for_each_full_shape(xi, self.pos, cands.clone(), &mut add) == MlsFit::Full)
    }

    /// R_I = c_R · min(d_min, s) (m), d_min over included neighbours at positive distance (s if none).
    pub fn radius(&self, i: usize) -> f64 {
        let xi = self.pos[i];
        let mut d2min = self.opts.spacing * self.opts.spacing;
        for &j in self.nbrs.of(i) {
            if self.include[j as usize] {
                let p = self.pos[j as usize];
                let d2 = (p[0] - xi[0]).powi(2) + (p[1] - xi[1]).powi(2);
                if d2 > 0.0 && d2 < d2min {
                    d2min = d2;
                }
            }
        }
        self.opts.c_r * d2min.sqrt()
    }

    /// MLS candidates of particle i: i itself, then its included neighbours.
    #[inline]
    fn candidates(&self, i: usize) -> impl Iterator<Item = u32> + Clone + '_ {
        let inc = self.include;
        std::iter::once(i as u32).chain(self.nbrs.of(i).iter().copied().filter(move |&j| inc[j as usize]))
    }

    /// ⟨p^h⟩_circle − p^h(x_I) of `f` at particle i (units of f): Eq. (33) applied to a field.
    pub fn circle_mean_minus_centre(&self, i: usize, f: &[f64]) -> f64 {
        let r = self.radius(i);
        self.circle_mean_minus_centre_at(i, r, f)
    }

    /// The circle-mean estimator (4/R_I²)(⟨p^h⟩_circle − p^h(x_I)) of ∇²f at i (units of f per m²).
    pub fn rankine_laplacian(&self, i: usize, f: &[f64]) -> f64 {
        let r = self.radius(i);
        4.0 / (r * r) * self.circle_mean_minus_centre_at(i, r, f)
    }

    /// Append the Eq. (33) row A_IJ at i (dimensionless, diagonal first, exact zeros dropped); returns R_I.
    pub fn rankine_circle_row(&self, i: usize, out: &mut Vec<(u32, f64)>) -> f64 {
        self.circle_row(i, None, out).0
    }

    /// Append the Eq. (33) row at i as [`Self::rankine_circle_row`] does and return (R_I, ⟨u^h·e_k⟩), the
    /// circle mean of the normal component of the field `u` interpolated with the same shape functions
    /// (units of u): the semi-analytical velocity integral of §6.2 is (R_I/2)·⟨u^h·e_k⟩.
    pub fn rankine_row_and_normal_mean(
        &self,
        i: usize,
        u: &[[f64; 2]],
        out: &mut Vec<(u32, f64)>,
    ) -> (f64, f64) {
        self.circle_row(i, Some(u), out)
    }

    fn circle_row(&self, i: usize, u: Option<&[[f64; 2]]>, out: &mut Vec<(u32, f64)>) -> (f64, f64) {
        self.circle_row_in(i, u, out, Some(Simd::best()))
    }

    /// `circle_row` with the circle points fitted eight at a time in the vector build `batched`, or one at
    /// a time (`None`); the rows are the same bit for bit (test `batched_rows_are_the_one_point_rows`).
    fn circle_row_in(
        &self,
        i: usize,
        u: Option<&[[f64; 2]]>,
        out: &mut Vec<(u32, f64)>,
        batched: Option<Simd>,
    ) -> (f64, f64) {
        let start = out.len();
        let xi = self.pos[i];
        // One pass over the candidates: the row's slots, each candidate's squared distance, and their
        // least positive value, which gives R_I as `radius` does (its d_min runs over the same included
        // neighbours, I excepted, with the same formula).
        let mut d2 = [0.0f64; NEAR_MAX];
        let mut d2min = self.opts.spacing * self.opts.spacing;
        let mut n_cand = 0;
        for (idx, j) in self.candidates(i).enumerate() {
            out.push((j, 0.0));
            let q = self.pos[j as usize];
            let e = (q[0] - xi[0]).powi(2) + (q[1] - xi[1]).powi(2);
            if idx > 0 && e > 0.0 && e < d2min {
                d2min = e;
            }
            if idx < NEAR_MAX {
                d2[idx] = e;
            }
            n_cand += 1;
        }
        let r = self.opts.c_r * d2min.sqrt();
        debug_assert_eq!(r.to_bits(), self.radius(i).to_bits());
        // The MLS fits at the circle points and the centre only see candidates within r_w + R_I of x_I:
        // the others (about a third of a list of radius 2h) are dropped once here instead of at each of
        // the N_θ + 1 fits. A dropped candidate has zero weight at every point, so the fits, and the
        // order of their sums, are those over the whole list.
        let reach2 = (self.opts.mls.rw + r) * (self.opts.mls.rw + r) * (1.0 + 1e-9);
        let mut near_idx = [0u32; NEAR_MAX];
        let mut near_j = [0u32; NEAR_MAX];
        let mut m = 0;
        if n_cand <= NEAR_MAX {
            for (idx, &e) in d2[..n_cand].iter().enumerate() {
                if e <= reach2 {
                    near_idx[m] = idx as u32;
                    near_j[m] = out[start + idx].0;
                    m += 1;
                }
            }
        } else {
            for (idx, j) in self.candidates(i).enumerate() {
                let q = self.pos[j as usize];
                if (q[0] - xi[0]).powi(2) + (q[1] - xi[1]).powi(2) <= reach2 {
                    if m == NEAR_MAX {
                        // a crowded list: fit over all candidates
                        m = usize::MAX;
                        break;
                    }
                    near_idx[m] = idx as u32;
                    near_j[m] = j;
                    m += 1;
                }
            }
        }
        let normal_mean = match (m, batched) {
            (usize::MAX, _) => {
                self.circle_fits(i, r, u, self.candidates(i), None, Simd::Portable, |k| k, start, out)
            }
            (_, None) => {
                let (near_idx, near_j) = (&near_idx[..m], &near_j[..m]);
                let slot = |k| near_idx[k] as usize;
                self.circle_fits(i, r, u, near_j.iter().copied(), None, Simd::Portable, slot, start, out)
            }
            (_, Some(simd)) => {
                let n = Near { i, r, u, idx: &near_idx[..m], j: &near_j[..m], start };
                self.near_fits(n, out, simd)
            }
        };
        let mut w = start + 1;
        for r in start + 1..out.len() {
            if out[r].1 != 0.0 {
                out[w] = out[r];
                w += 1;
            }
        }
        out.truncate(w);
        (r, normal_mean)
    }

    /// `circle_fits` over the near candidates of `n`, the circle points fitted eight at a time in the vector
    /// build `simd` (the portable one where this processor cannot run it): the batched fits vectorise across
    /// their eight points, and every build does the same operations in the same order, so the rows are
    /// bit-identical.
    fn near_fits(&self, n: Near<'_>, out: &mut [(u32, f64)], simd: Simd) -> f64 {
        #[cfg(target_arch = "x86_64")]
        match simd {
            // SAFETY: each build runs only where `available` says this processor has its features
            Simd::Avx512 if simd.available() => return unsafe { self.near_fits_avx512(n, out) },
            Simd::Avx2 if simd.available() => return unsafe { self.near_fits_avx2(n, out) },
            _ => {}
        }
        self.near_fits_portable(n, out)
    }

    #[inline(always)]
    fn near_fits_in(&self, n: Near<'_>, out: &mut [(u32, f64)], simd: Simd) -> f64 {
        let slot = |k: usize| n.idx[k] as usize;
        self.circle_fits(n.i, n.r, n.u, n.j.iter().copied(), Some(n.j), simd, slot, n.start, out)
    }

    fn near_fits_portable(&self, n: Near<'_>, out: &mut [(u32, f64)]) -> f64 {
        self.near_fits_in(n, out, Simd::Portable)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn near_fits_avx2(&self, n: Near<'_>, out: &mut [(u32, f64)]) -> f64 {
        self.near_fits_in(n, out, Simd::Avx2)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f")]
    unsafe fn near_fits_avx512(&self, n: Near<'_>, out: &mut [(u32, f64)]) -> f64 {
        self.near_fits_in(n, out, Simd::Avx512)
    }

    /// The MLS fits of `circle_row` over `cands` (I first), whose k-th member is candidate `slot(k)` of
    /// the row at `out[start..]`; returns the circle mean of u·e_k (0 without u). `slice`, the same
    /// candidates as a slice if there is one, lets the circle points be fitted eight at a time
    /// ([`Mls::shapes_batch8`]: the same sums in the same order as one point at a time); `simd` is the build
    /// those batched fits and the centre fits run in ([`Mls::centre_shapes_in`]).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn circle_fits<C>(
        &self,
        i: usize,
        r: f64,
        u: Option<&[[f64; 2]]>,
        cands: C,
        slice: Option<&[u32]>,
        simd: Simd,
        slot: impl Fn(usize) -> usize,
        start: usize,
        out: &mut [(u32, f64)],
    ) -> f64
    where
        C: Iterator<Item = u32> + Clone,
    {
        let xi = self.pos[i];
        let n_theta = self.opts.n_theta;
        let inv_n = 1.0 / n_theta as f64;
        let mut normal_mean = 0.0;
        let mut k0 = 0;
        if let Some(cs) = slice {
            // the shape functions of one batch, written by `shapes_batch` before they are read
            let mut phi_buf = [const { MaybeUninit::<[f64; BATCH]>::uninit() }; NEAR_MAX];
            while k0 + BATCH <= n_theta {
                let dirs = &self.dirs[k0..k0 + BATCH];
                let ex: [f64; BATCH] = std::array::from_fn(|p| dirs[p][0]);
                let ey: [f64; BATCH] = std::array::from_fn(|p| dirs[p][1]);
                let xs: [f64; BATCH] = std::array::from_fn(|p| xi[0] + r * ex[p]);
                let ys: [f64; BATCH] = std::array::from_fn(|p| xi[1] + r * ey[p]);
                let (fits, phi) = self.opts.mls.shapes_batch8(simd, &xs, &ys, self.pos, cs, &mut phi_buf);
                // The sums of the one-point-at-a-time loop below, in its order for each accumulator: every
                // slot takes its points in turn (a point without support adds an exact zero), and the owner
                // I (slot 0) takes 1/N_θ for a point with no candidate in its support, where that point's
                // turn comes.
                let mut un = [0.0; BATCH];
                for (k, ph) in phi.iter().enumerate() {
                    let s = slot(k);
                    let o = &mut out[start + s].1;
                    for p in 0..BATCH {
                        *o += if s == 0 && fits[p] == MlsFit::Empty { inv_n } else { inv_n * ph[p] };
                    }
                    if let Some(u) = u {
                        let uj = u[cs[k] as usize];
                        for p in 0..BATCH {
                            un[p] += ph[p] * (uj[0] * ex[p] + uj[1] * ey[p]);
                        }
                    }
                }
                for p in 0..BATCH {
                    if fits[p] == MlsFit::Empty {
                        if let Some(u) = u {
                            un[p] = u[i][0] * ex[p] + u[i][1] * ey[p];
                        }
                    }
                    normal_mean += inv_n * un[p];
                }
                k0 += BATCH;
            }
        }
        for e in &self.dirs[k0..n_theta] {
            let x = [xi[0] + r * e[0], xi[1] + r * e[1]];
            let mut un = 0.0;
            let fit = self.opts.mls.for_each_shape(x, self.pos, cands.clone(), |idx, j, phi| {
                out[start + slot(idx)].1 += inv_n * phi;
                if let Some(u) = u {
                    let uj = u[j as usize];
                    un += phi * (uj[0] * e[0] + uj[1] * e[1]);
                }
            });
            if fit == MlsFit::Empty {
                out[start].1 += inv_n;
                if let Some(u) = u {
                    un = u[i][0] * e[0] + u[i][1] * e[1];
                }
            }
            normal_mean += inv_n * un;
        }
        if let (Some(c), Some(cs), CentreTerm::Mls) = (self.stabilisation_weight(r), slice, self.opts.centre)
        {
            // both fits at x_I from one pass ([`Mls::centre_shapes_in`]), added in the order of the two below
            let (mut stab, mut own) = ([0.0; NEAR_MAX], [0.0; NEAR_MAX]);
            let (stab_full, fit) =
                self.opts.mls.centre_shapes_in(simd, xi, self.pos, cs, &mut stab, &mut own);
            if stab_full {
                for (k, v) in stab[..cs.len()].iter().enumerate() {
                    out[start + slot(k)].1 += c * v;
                }
                out[start].1 -= c;
            }
            for (k, v) in own[..cs.len()].iter().enumerate() {
                out[start + slot(k)].1 -= v;
            }
            if fit == MlsFit::Empty {
                out[start].1 -= 1.0;
            }
            return normal_mean;
        }
        if let Some(c) = self.stabilisation_weight(r) {
            if self.stabilisation_fit(xi, cands.clone(), |idx, _, phi| out[start + slot(idx)].1 += c * phi) {
                out[start].1 -= c;
            }
        }
        let centre_nodal = match self.opts.centre {
            CentreTerm::Nodal => true,
            CentreTerm::Mls => {
                let fit = self.opts.mls.for_each_shape(xi, self.pos, cands, |idx, _, phi| {
                    out[start + slot(idx)].1 -= phi;
                });
                fit == MlsFit::Empty
            }
        };
        if centre_nodal {
            out[start].1 -= 1.0;
        }
        normal_mean
    }

    /// Append the row of the Laplacian estimator (4/R_I²) A_IJ at i (1/m², diagonal first).
    pub fn rankine_laplacian_row(&self, i: usize, out: &mut Vec<(u32, f64)>) {
        let start = out.len();
        let r = self.rankine_circle_row(i, out);
        let scale = 4.0 / (r * r);
        for e in &mut out[start..] {
            e.1 *= scale;
        }
    }

    fn circle_mean_minus_centre_at(&self, i: usize, r: f64, f: &[f64]) -> f64 {
        let xi = self.pos[i];
        let mut mean = 0.0;
        for e in &self.dirs[..self.opts.n_theta] {
            let x = [xi[0] + r * e[0], xi[1] + r * e[1]];
            let mut v = 0.0;
            let fit = self
                .opts
                .mls
                .for_each_shape(x, self.pos, self.candidates(i), |_, j, phi| v += phi * f[j as usize]);
            mean += if fit == MlsFit::Empty { f[i] } else { v };
        }
        mean /= self.opts.n_theta as f64;
        let centre = match self.opts.centre {
            CentreTerm::Nodal => f[i],
            CentreTerm::Mls => {
                let mut v = 0.0;
                let fit = self
                    .opts
                    .mls
                    .for_each_shape(xi, self.pos, self.candidates(i), |_, j, phi| v += phi * f[j as usize]);
                if fit == MlsFit::Empty {
                    f[i]
                } else {
                    v
                }
            }
        };
        let mut stab = 0.0;
        if let Some(c) = self.stabilisation_weight(r) {
            let mut v = 0.0;
            if self.stabilisation_fit(xi, self.candidates(i), |_, j, phi| v += phi * f[j as usize]) {
                stab = c * (v - f[i]);
            }
        }
        mean - centre + stab
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_diagonal_once, Cloud};
    use super::*;
    use crate::core::mls::MlsWeight;

    fn settings(s: f64) -> Vec<RankineOptions> {
        let mut v = Vec::new();
        for basis in [MlsBasis::Linear, MlsBasis::Quadratic] {
            for weight in [MlsWeight::Quartic, MlsWeight::Gaussian] {
                for centre in [CentreTerm::Mls, CentreTerm::Nodal] {
                    for n_theta in [4, 8, 16] {
                        let mls = Mls::new(basis, weight, 2.5 * s);
                        v.push(RankineOptions {
                            mls,
                            n_theta,
                            c_r: 0.5,
                            spacing: s,
                            centre,
                            stabilisation: 0.0,
                        });
                    }
                }
            }
        }
        v
    }

    /// The rows and velocity terms with the circle points fitted eight at a time, in every vector build this
    /// processor runs, are those of the one-point fits bit for bit, for every setting (N_θ = 4 has no batch
    /// of eight, 16 has two), with and without the stabilisation term, on a disordered cloud with edges.
    #[test]
    fn batched_rows_are_the_one_point_rows() {
        let cloud = Cloud::new(30, 1.2, 17);
        let u: Vec<[f64; 2]> = cloud.pos.iter().map(|p| [(5.0 * p[1]).sin(), p[0] * p[0] - 0.3]).collect();
        let builds: Vec<Simd> =
            [Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().filter(|b| b.available()).collect();
        let (mut one, mut many) = (Vec::new(), Vec::new());
        let mut rows = 0;
        for base in settings(cloud.s) {
            for stabilisation in [0.0, 2.0] {
                let opts = RankineOptions { stabilisation, ..base };
                let op = RankineOperator::new(
                    &cloud.pos,
                    &cloud.nbrs,
                    &cloud.include,
                    cloud.kernel.support(),
                    opts,
                );
                for i in 0..cloud.pos.len() {
                    one.clear();
                    let a = op.circle_row_in(i, Some(&u), &mut one, None);
                    assert_eq!(a.0.to_bits(), op.radius(i).to_bits(), "R_I of the row's own pass, i = {i}");
                    for &b in &builds {
                        many.clear();
                        let c = op.circle_row_in(i, Some(&u), &mut many, Some(b));
                        assert_eq!(
                            (a.0.to_bits(), a.1.to_bits()),
                            (c.0.to_bits(), c.1.to_bits()),
                            "{b:?} {opts:?} i = {i}"
                        );
                        assert_eq!(one.len(), many.len(), "{b:?} {opts:?} i = {i}");
                        for (x, y) in one.iter().zip(&many) {
                            assert!(
                                x.0 == y.0 && x.1.to_bits() == y.1.to_bits(),
                                "{b:?} {opts:?} i = {i}: {x:?} {y:?}"
                            );
                        }
                    }
                    rows += 1;
                }
            }
        }
        assert!(rows > 0 && !builds.is_empty());
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn rows_sum_to_zero_equal_apply_and_reproduce_linear_fields() {
        let cloud = Cloud::new(30, 1.2, 31);
        let s = cloud.s;
        let lin: Vec<f64> = cloud.pos.iter().map(|p| 1.3 - 2.0 * p[0] + 0.7 * p[1]).collect();
        let wavy: Vec<f64> = cloud.pos.iter().map(|p| (4.0 * p[0]).sin() + (3.0 * p[1]).cos()).collect();
        let mut row = Vec::new();
        let (mut worst_sum, mut worst_lin) = ([0.0f64; 2], [0.0f64; 2]);
        let mut interior = vec![false; cloud.pos.len()];
        cloud.interior().for_each(|i| interior[i] = true);
        for opts in settings(s) {
            let op =
                RankineOperator::new(&cloud.pos, &cloud.nbrs, &cloud.include, cloud.kernel.support(), opts);
            for i in 0..cloud.pos.len() {
                row.clear();
                let r = op.rankine_circle_row(i, &mut row);
                assert_diagonal_once(i, &row);
                assert!(r > 0.0 && r <= 0.5 * s * (1.0 + 1e-15));
                let sum: f64 = row.iter().map(|e| e.1).sum();
                // Σ_J Φ_J = 1 at every point (partition of unity), so the row sums to 0 up to the round-off
                // of the MLS solve, ~ε·cond(A): cond(A) ≲ 1e2 for the 3×3 basis, but the 6×6 quadratic one
                // reaches ~1e5 on the one-sided stencils at the cloud's edges (measured max printed below).
                let bound = if opts.mls.basis == MlsBasis::Linear { 1e-13 } else { 1e-10 };
                worst_sum[(opts.mls.basis == MlsBasis::Quadratic) as usize] =
                    worst_sum[(opts.mls.basis == MlsBasis::Quadratic) as usize].max(sum.abs());
                assert!(sum.abs() < bound, "{opts:?} i = {i}: row sum {sum}");
                // row vs apply: the apply form sums Φ_J f_J at each point (|Φ| = O(1), |f| ≤ 2) and then
                // cancels mean against centre, so its round-off is ~1e-16 · Σ|Φ f| ≲ 1e-14 absolute; the row
                // entries themselves are small (O(R²/r_w²)), so the check is absolute, 1e-13.
                let diff = op.circle_mean_minus_centre(i, &wavy)
                    - row.iter().map(|&(j, c)| c * wavy[j as usize]).sum::<f64>();
                assert!(diff.abs() < 1e-13, "{opts:?} i = {i}: row vs apply {diff}");
                if opts.centre == CentreTerm::Mls && interior[i] {
                    // both bases reproduce linear f at every point, so ⟨p^h⟩ − p^h(x_I) = 0 up to the
                    // MLS round-off ε·cond(A)·|f| (|f| = O(3)); same bounds as the row sums above, ×10.
                    // Only particles ≥ 2h from the edge: nearer, a circle point outside the cloud can have
                    // fewer than 7 neighbours within r_w and fall back to Shepard (not linear-exact), by design.
                    let e = op.circle_mean_minus_centre(i, &lin).abs();
                    worst_lin[(opts.mls.basis == MlsBasis::Quadratic) as usize] =
                        worst_lin[(opts.mls.basis == MlsBasis::Quadratic) as usize].max(e);
                    assert!(e < 10.0 * bound, "{opts:?} i = {i}: linear field {e}");
                }
            }
            // Laplacian-scaled row: 4/R² times the circle row; the same 1e-13 absolute bound times 4/R²
            for i in [100, 465] {
                row.clear();
                op.rankine_laplacian_row(i, &mut row);
                let r = op.radius(i);
                let diff = op.rankine_laplacian(i, &wavy)
                    - row.iter().map(|&(j, c)| c * wavy[j as usize]).sum::<f64>();
                assert!(diff.abs() < 1e-13 * 4.0 / (r * r), "i = {i}: {diff}");
            }
        }
        println!("max |row sum|: linear MLS {:.1e}, quadratic MLS {:.1e}", worst_sum[0], worst_sum[1]);
        println!(
            "max linear-field residual: linear MLS {:.1e}, quadratic MLS {:.1e}",
            worst_lin[0], worst_lin[1]
        );
    }

    #[test]
    fn stabilisation_vanishes_on_quadratics_and_penalises_the_particle_scale() {
        // The term θ (R/r_w)² (p^h_q(x_I) − p_I) is zero for every quadratic field wherever the quadratic
        // fit is full, and zero for every linear field wherever the linear fallback is: so the stabilised
        // row keeps the zero row sum, linear exactness everywhere (hydrostatics) and, with the quadratic
        // basis, quadratic exactness; and it adds exactly θ (R/r_w)² (Φ^q_I(x_I) − 1) < 0 to the diagonal.
        let cloud = Cloud::new(30, 1.2, 17);
        let s = cloud.s;
        let lin: Vec<f64> = cloud.pos.iter().map(|p| 1.3 - 2.0 * p[0] + 0.7 * p[1]).collect();
        let quad: Vec<f64> =
            cloud.pos.iter().map(|p| 2.0 * p[0] * p[0] - p[0] * p[1] + p[1] * p[1] + p[0] - 0.5).collect();
        let mut interior = vec![false; cloud.pos.len()];
        cloud.interior().for_each(|i| interior[i] = true);
        let theta = 1.7;
        let (mut row0, mut row1) = (Vec::new(), Vec::new());
        for basis in [MlsBasis::Linear, MlsBasis::Quadratic] {
            let mls = Mls::new(basis, MlsWeight::Quartic, 2.5 * s);
            let plain = RankineOptions {
                mls,
                n_theta: 8,
                c_r: 0.5,
                spacing: s,
                centre: CentreTerm::Mls,
                stabilisation: 0.0,
            };
            let stab = RankineOptions { stabilisation: theta, ..plain };
            let list = cloud.kernel.support();
            let op0 = RankineOperator::new(&cloud.pos, &cloud.nbrs, &cloud.include, list, plain);
            let op1 = RankineOperator::new(&cloud.pos, &cloud.nbrs, &cloud.include, list, stab);
            let q = Mls::new(MlsBasis::Quadratic, MlsWeight::Quartic, 2.5 * s);
            let (mut worst_sum, mut worst_lin, mut worst_quad, mut penalised) = (0.0f64, 0.0f64, 0.0f64, 0);
            for i in 0..cloud.pos.len() {
                row0.clear();
                row1.clear();
                let r = op0.rankine_circle_row(i, &mut row0);
                assert_eq!(op1.rankine_circle_row(i, &mut row1), r);
                assert_diagonal_once(i, &row1);
                let sum: f64 = row1.iter().map(|e| e.1).sum();
                worst_sum = worst_sum.max(sum.abs());
                let apply =
                    |row: &[(u32, f64)], f: &[f64]| row.iter().map(|&(j, a)| a * f[j as usize]).sum::<f64>();
                // the stabilised row minus the plain one, applied: only the stabilisation term
                let dl = apply(&row1, &lin) - apply(&row0, &lin);
                let dq = apply(&row1, &quad) - apply(&row0, &quad);
                let cands: Vec<u32> =
                    std::iter::once(i as u32).chain(cloud.nbrs.of(i).iter().copied()).collect();
                let mut phi_ii = None;
                let fit =
                    q.for_each_full_shape(cloud.pos[i], &cloud.pos, cands.iter().copied(), |_, j, phi| {
                        if j as usize == i {
                            phi_ii = Some(phi);
                        }
                    });
                let c = theta * (r / (2.5 * s)).powi(2);
                // the diagonal moves by c(Φ^q_I − 1) where the quadratic fit is full (checked on interior
                // particles, where it always is); Φ^q_I < 1, so the row gains diagonal weight
                if interior[i] {
                    assert_eq!(fit, MlsFit::Full, "i = {i}");
                    let want = c * (phi_ii.unwrap() - 1.0);
                    assert!(want < 0.0);
                    assert!((row1[0].1 - row0[0].1 - want).abs() < 1e-14, "i = {i}");
                    penalised += 1;
                    worst_quad = worst_quad.max(dq.abs() / c);
                }
                // linear fields: zero wherever either fit is full, i.e. wherever there is a term at all
                worst_lin = worst_lin.max(dl.abs() / c);
                // apply form = row form with the term
                let diff = op1.circle_mean_minus_centre(i, &quad) - apply(&row1, &quad);
                assert!(diff.abs() < 1e-13, "i = {i}: row vs apply {diff}");
            }
            println!(
                "{basis:?}: max |row sum| {worst_sum:.1e}; stabilisation on linear f {worst_lin:.1e}, on \
                 quadratic f {worst_quad:.1e} (over c); {penalised} interior rows penalised"
            );
            // the fits' round-off ε·cond(A)·|f|, |f| = O(3): cond ≲ 1e5 for the 6×6 fit at the edges
            assert!(worst_sum < 1e-10, "{basis:?}: row sum {worst_sum}");
            assert!(worst_lin < 1e-10 && worst_quad < 1e-10, "{basis:?}: {worst_lin} {worst_quad}");
            assert!(penalised > 0);
        }
    }

    #[test]
    fn stabilisation_strengthens_the_checkerboard() {
        // on a regular lattice the checkerboard p = (−1)^(i+j) is the mode the circle mean of the linear MLS
        // field barely sees; the stabilisation adds θ(4/r_w²)(p^h_q − p_I) to its symbol, which has the
        // sign of the Laplacian's: the stabilised row must hold it at least 3× more strongly (θ = 2), and
        // the long-wave symbol (k s = 0.1π) must not move by more than 1 %
        let n = 30;
        let s = 1.0 / n as f64;
        let pos: Vec<[f64; 2]> =
            (0..n * n).map(|k| [((k % n) as f64 + 0.5) * s, ((k / n) as f64 + 0.5) * s]).collect();
        let kernel = crate::core::kernel::CubicSpline::from_spacing(s, 1.8);
        let mut grid = crate::core::neighbours::CellGrid::new([0.0, 0.0], [1.0, 1.0], kernel.support());
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, kernel.support(), &mut nbrs);
        let include = vec![true; pos.len()];
        let mls = Mls::new(MlsBasis::Linear, MlsWeight::Quartic, 2.5 * s);
        let plain = RankineOptions {
            mls,
            n_theta: 8,
            c_r: 0.5,
            spacing: s,
            centre: CentreTerm::Mls,
            stabilisation: 0.0,
        };
        let i = n * (n / 2) + n / 2;
        let symbol = |opts: RankineOptions, k: [f64; 2]| {
            let op = RankineOperator::new(&pos, &nbrs, &include, kernel.support(), opts);
            let f: Vec<f64> =
                pos.iter().map(|x| (k[0] * (x[0] - pos[i][0]) + k[1] * (x[1] - pos[i][1])).cos()).collect();
            op.rankine_laplacian(i, &f) * s * s
        };
        let pi = std::f64::consts::PI;
        let chk = [pi / s, pi / s];
        let (l0, l1) = (symbol(plain, chk), symbol(RankineOptions { stabilisation: 2.0, ..plain }, chk));
        let long = [0.1 * pi / s, 0.0];
        let (g0, g1) = (symbol(plain, long), symbol(RankineOptions { stabilisation: 2.0, ..plain }, long));
        println!("checkerboard λs²: {l0:.3} → {l1:.3}; k s = 0.1π: {g0:.4} → {g1:.4} (exact −0.0987)");
        assert!(l0 < 0.0 && l1 < 3.0 * l0, "{l0} {l1}");
        assert!(((g1 - g0) / g0).abs() < 0.01, "{g0} {g1}");
    }

    #[test]
    fn quadratic_mls_is_exact_for_quadratic_fields() {
        // with the 6-term basis p^h = p for quadratics, and the 8-point circle mean of (x−x_I)ᵀH(x−x_I)/2
        // is exactly R²·trH/4, so (4/R²)(⟨p⟩ − p_I) = tr H = 6. Round-off: p^h carries ~1e-14 (6×6 solve,
        // |f| = O(5)); 4/R² reaches ~1e6 when d_min ≈ 0.1 s at k = 1.2 (R ≈ 0.05 s, s = 1/30), so 1e-6.
        let cloud = Cloud::new(30, 1.2, 12);
        let s = cloud.s;
        let f: Vec<f64> =
            cloud.pos.iter().map(|p| 2.0 * p[0] * p[0] - p[0] * p[1] + p[1] * p[1] + p[0]).collect();
        let mls = Mls::new(MlsBasis::Quadratic, MlsWeight::Quartic, 2.5 * s);
        let opts = RankineOptions {
            mls,
            n_theta: 8,
            c_r: 0.5,
            spacing: s,
            centre: CentreTerm::Mls,
            stabilisation: 0.0,
        };
        let op = RankineOperator::new(&cloud.pos, &cloud.nbrs, &cloud.include, cloud.kernel.support(), opts);
        for i in cloud.interior() {
            let l = op.rankine_laplacian(i, &f);
            assert!((l - 6.0).abs() < 1e-6, "i = {i}: {l}");
        }
    }
}
