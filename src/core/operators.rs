//! Ma's gradient approximation, docs/method.md §7 (Appendix A, Eqs. A1–A6), for wall Neumann rows (§8.2).
//!
//! With Δ_J = x_J − x_I, r_J = |Δ_J|, w_J = quartic(r_J/r_e) (r_e = 2h default) and S_αβ = Σ_J w_J Δ_α Δ_β/r_J²:
//! Γ^x_IJ = w_J (S_yy Δx_J − S_xy Δy_J)/(r_J² D), Γ^y_IJ = w_J (S_xx Δy_J − S_xy Δx_J)/(r_J² D), D = S_xx S_yy − S_xy²,
//! ∇p_I = Σ_J Γ_IJ (p_J − p_I) and ∂p/∂n = Σ_J (n·Γ_IJ)(p_J − p_I). Exact for linear p when D ≠ 0, one-sided
//! stencils included. Fewer than 3 neighbours: S_xy is dropped (A3/A4 guard).

use crate::core::mls::quartic_spline;
use crate::core::neighbours::NeighbourList;

/// Relative threshold on D / (S_xx S_yy) below which the stencil is treated as degenerate (collinear).
pub const MIN_RELATIVE_DETERMINANT: f64 = 1e-12;

/// Ma's gradient over a particle set.
#[derive(Debug, Clone, Copy)]
pub struct MaGradient<'a> {
    /// Positions (m).
    pub pos: &'a [[f64; 2]],
    /// Neighbour lists (radius ≥ r_e).
    pub nbrs: &'a NeighbourList,
    /// `include[j] == false` leaves j out (dummy particles).
    pub include: &'a [bool],
    /// Weight support r_e (m), 2h by default.
    pub re: f64,
}

/// S sums of particle I and the number of neighbours used.
#[derive(Debug, Clone, Copy)]
struct Stencil {
    sxx: f64,
    syy: f64,
    sxy: f64,
    det: f64,
}

impl<'a> MaGradient<'a> {
    /// Ma's gradient with r_e = 2h for smoothing length `h` (m).
    pub fn new(pos: &'a [[f64; 2]], nbrs: &'a NeighbourList, include: &'a [bool], h: f64) -> Self {
        assert!(pos.len() == include.len() && nbrs.len() == pos.len());
        Self { pos, nbrs, include, re: 2.0 * h }
    }

    /// Call g(j, Δ, w/r²) for every included neighbour with 0 < r < r_e.
    #[inline]
    fn for_each_neighbour(&self, i: usize, mut g: impl FnMut(u32, [f64; 2], f64)) {
        let xi = self.pos[i];
        for &j in self.nbrs.of(i) {
            if !self.include[j as usize] {
                continue;
            }
            let p = self.pos[j as usize];
            let d = [p[0] - xi[0], p[1] - xi[1]];
            let r2 = d[0] * d[0] + d[1] * d[1];
            if r2 <= 0.0 {
                continue;
            }
            let w = quartic_spline(r2.sqrt() / self.re);
            if w > 0.0 {
                g(j, d, w / r2);
            }
        }
    }

    /// S sums with the A3/A4 guard; None for a degenerate stencil (D ≤ 1e-12 S_xx S_yy or no neighbour).
    fn stencil(&self, i: usize) -> Option<Stencil> {
        let (mut sxx, mut syy, mut sxy, mut n) = (0.0, 0.0, 0.0, 0usize);
        self.for_each_neighbour(i, |_, d, wr| {
            sxx += wr * d[0] * d[0];
            syy += wr * d[1] * d[1];
            sxy += wr * d[0] * d[1];
            n += 1;
        });
        if n < 3 {
            sxy = 0.0;
        }
        let det = sxx * syy - sxy * sxy;
        if !(det > MIN_RELATIVE_DETERMINANT * sxx * syy && det > 0.0) {
            return None;
        }
        Some(Stencil { sxx, syy, sxy, det })
    }

    /// (Γ^x_IJ, Γ^y_IJ) of one neighbour (1/m).
    #[inline]
    fn coefficient(st: &Stencil, d: [f64; 2], wr: f64) -> [f64; 2] {
        let inv = wr / st.det;
        [inv * (st.syy * d[0] - st.sxy * d[1]), inv * (st.sxx * d[1] - st.sxy * d[0])]
    }

    /// ∇p at particle i (units of p per m), A3/A4; zero for a degenerate stencil.
    pub fn gradient(&self, i: usize, p: &[f64]) -> [f64; 2] {
        let Some(st) = self.stencil(i) else { return [0.0; 2] };
        let pi = p[i];
        let mut g = [0.0; 2];
        self.for_each_neighbour(i, |j, d, wr| {
            let c = Self::coefficient(&st, d, wr);
            let dp = p[j as usize] - pi;
            g[0] += c[0] * dp;
            g[1] += c[1] * dp;
        });
        g
    }

    /// Append the gradient row at i: (i, −Σ_J Γ_IJ) first, then (J, Γ_IJ) (1/m). Returns false, pushing
    /// nothing, for a degenerate stencil.
    pub fn gradient_row(&self, i: usize, out: &mut Vec<(u32, [f64; 2])>) -> bool {
        let Some(st) = self.stencil(i) else { return false };
        let start = out.len();
        out.push((i as u32, [0.0; 2]));
        let mut diag = [0.0; 2];
        self.for_each_neighbour(i, |j, d, wr| {
            let c = Self::coefficient(&st, d, wr);
            diag[0] -= c[0];
            diag[1] -= c[1];
            out.push((j, c));
        });
        out[start].1 = diag;
        true
    }

    /// S_nn / S_tt of the stencil at i: its second moment Σ w/r² (Δ·n)² across the unit normal `n` over
    /// the one along it (t ⊥ n). Small when the included neighbours lie nearly on the line through i along
    /// t (a wall particle that sees its own wall and only a few fluid particles far off it), where the
    /// normal derivative's coefficients grow as 1/S_nn. None for a degenerate stencil.
    pub fn normal_moment_ratio(&self, i: usize, n: [f64; 2]) -> Option<f64> {
        let st = self.stencil(i)?;
        let s_nn = n[0] * n[0] * st.sxx + 2.0 * n[0] * n[1] * st.sxy + n[1] * n[1] * st.syy;
        let s_tt = n[1] * n[1] * st.sxx - 2.0 * n[0] * n[1] * st.sxy + n[0] * n[0] * st.syy;
        Some(s_nn / s_tt)
    }

    /// ∂p/∂n at i for the unit normal `n` (A5/A6), units of p per m; zero for a degenerate stencil.
    pub fn normal_derivative(&self, i: usize, n: [f64; 2], p: &[f64]) -> f64 {
        let g = self.gradient(i, p);
        n[0] * g[0] + n[1] * g[1]
    }

    /// Append the normal-derivative row at i: (i, −Σ_J Γ_IJ), then (J, Γ_IJ = n·(Γ^x, Γ^y)_IJ) (1/m).
    /// Returns false, pushing nothing, for a degenerate stencil.
    pub fn normal_derivative_row(&self, i: usize, n: [f64; 2], out: &mut Vec<(u32, f64)>) -> bool {
        let Some(st) = self.stencil(i) else { return false };
        let start = out.len();
        out.push((i as u32, 0.0));
        let mut diag = 0.0;
        self.for_each_neighbour(i, |j, d, wr| {
            let c = Self::coefficient(&st, d, wr);
            let cn = n[0] * c[0] + n[1] * c[1];
            diag -= cn;
            out.push((j, cn));
        });
        out[start].1 = diag;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::neighbours::CellGrid;
    use crate::core::rng::SplitMix64;

    /// Disordered particles on [0,1]×[0,1] (k = 1.2, s = 1/25) plus a flat wall row at y = 0; fluid
    /// particles sit at y > 0, so wall particles see a one-sided (upper half) stencil.
    fn wall_setup(seed: u64) -> (Vec<[f64; 2]>, NeighbourList, Vec<usize>, f64) {
        let n = 25;
        let s = 1.0 / n as f64;
        let mut rng = SplitMix64::new(seed);
        let mut pos = Vec::new();
        for iy in 0..n {
            for ix in 0..n {
                let ux = rng.next_f64();
                let uy = rng.next_f64();
                pos.push([
                    (ix as f64 + 0.5 + 1.2 * (ux - 0.5)) * s,
                    (iy as f64 + 0.5 + 0.9 * (uy - 0.5)) * s,
                ]);
            }
        }
        let mut wall = Vec::new();
        for ix in 0..n {
            wall.push(pos.len());
            pos.push([(ix as f64 + 0.5) * s, 0.0]);
        }
        let h = 1.8 * s;
        let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], 2.0 * h);
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, 2.0 * h, &mut nbrs);
        (pos, nbrs, wall, h)
    }

    /// S_nn / S_tt against the sums by hand: a wall particle at the origin with normal (0, 1), four wall
    /// neighbours along x at ±s, ±2s and one fluid particle at (0, s): S_nn = w(s), S_tt = 2 w(s) + 2 w(2s)
    /// (w the quartic spline at r/r_e, times r²/r²). Turned by 30° the ratio is the same; with the fluid
    /// particle moved out of the stencil, it is degenerate.
    #[test]
    fn normal_moment_ratio_of_a_wall_that_sees_one_fluid_particle() {
        let s = 0.01;
        let h = 1.8 * s;
        let w = |r: f64| quartic_spline(r / (2.0 * h));
        let expected = w(s) / (2.0 * w(s) + 2.0 * w(2.0 * s));
        for angle in [0.0f64, 30.0f64.to_radians()] {
            let (c, sn) = (angle.cos(), angle.sin());
            let rot = |p: [f64; 2]| [c * p[0] - sn * p[1] + 0.5, sn * p[0] + c * p[1] + 0.5];
            let local = [[0.0, 0.0], [s, 0.0], [-s, 0.0], [2.0 * s, 0.0], [-2.0 * s, 0.0], [0.0, s]];
            let pos: Vec<[f64; 2]> = local.iter().map(|&p| rot(p)).collect();
            let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], 2.0 * h);
            let mut nbrs = NeighbourList::default();
            grid.build(&pos, 2.0 * h, &mut nbrs);
            let n = [-sn, c];
            let include = vec![true; pos.len()];
            let ma = MaGradient::new(&pos, &nbrs, &include, h);
            let ratio = ma.normal_moment_ratio(0, n).unwrap();
            assert!((ratio - expected).abs() <= 1e-12 * expected, "{angle}: {ratio} against {expected}");
            let mut without = include.clone();
            without[5] = false;
            let ma = MaGradient::new(&pos, &nbrs, &without, h);
            assert_eq!(ma.normal_moment_ratio(0, n), None);
        }
    }

    #[test]
    fn exact_for_linear_fields_including_one_sided_wall_stencils() {
        let (pos, nbrs, wall, h) = wall_setup(6);
        let include = vec![true; pos.len()];
        let ma = MaGradient::new(&pos, &nbrs, &include, h);
        let p: Vec<f64> = pos.iter().map(|x| 3.0 - 1.25 * x[0] + 9.81 * x[1]).collect();
        // A1/A2 are satisfied exactly by linear p: the only error is round-off in a 2×2 solve with
        // O(10) values, so 1e-10 absolute on a gradient of O(10).
        for i in 0..pos.len() {
            let g = ma.gradient(i, &p);
            assert!((g[0] + 1.25).abs() < 1e-10 && (g[1] - 9.81).abs() < 1e-10, "i = {i}: {g:?}");
        }
        let mut row = Vec::new();
        for &i in &wall {
            // every wall neighbour lies at y ≥ 0: truly one-sided
            assert!(nbrs.of(i).iter().all(|&j| pos[j as usize][1] >= 0.0));
            row.clear();
            assert!(ma.normal_derivative_row(i, [0.0, 1.0], &mut row));
            let from_row: f64 = row.iter().map(|&(j, c)| c * p[j as usize]).sum();
            assert!((from_row - 9.81).abs() < 1e-9, "wall {i}: ∂p/∂n = {from_row}");
            assert!((ma.normal_derivative(i, [0.0, 1.0], &p) - 9.81).abs() < 1e-10);
        }
    }

    #[test]
    fn rows_equal_apply_forms() {
        let (pos, nbrs, _, h) = wall_setup(8);
        let include = vec![true; pos.len()];
        let ma = MaGradient::new(&pos, &nbrs, &include, h);
        let p: Vec<f64> = pos.iter().map(|x| (3.0 * x[0]).sin() * (2.0 * x[1] + 0.3).cos()).collect();
        let n = [0.6, 0.8];
        let (mut grow, mut nrow) = (Vec::new(), Vec::new());
        for i in 0..pos.len() {
            grow.clear();
            nrow.clear();
            assert!(ma.gradient_row(i, &mut grow) && ma.normal_derivative_row(i, n, &mut nrow));
            assert_eq!(grow[0].0 as usize, i);
            let g = ma.gradient(i, &p);
            let (mut gx, mut gy, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0);
            for &(j, c) in &grow {
                gx += c[0] * p[j as usize];
                gy += c[1] * p[j as usize];
                sx += (c[0] * p[j as usize]).abs();
                sy += (c[1] * p[j as usize]).abs();
            }
            // same products in a different order: ulps of Σ|terms|
            assert!((gx - g[0]).abs() < 1e-13 * sx && (gy - g[1]).abs() < 1e-13 * sy);
            let dn: f64 = nrow.iter().map(|&(j, c)| c * p[j as usize]).sum();
            let sn: f64 = nrow.iter().map(|&(j, c)| (c * p[j as usize]).abs()).sum();
            assert!((dn - ma.normal_derivative(i, n, &p)).abs() < 1e-13 * sn);
            let sum: f64 = nrow.iter().map(|e| e.1).sum();
            assert!(sum.abs() < 1e-13 * nrow.iter().map(|e| e.1.abs()).sum::<f64>());
        }
    }

    #[test]
    fn two_neighbour_guard_and_degenerate_stencils() {
        // I at the origin with neighbours on the axes: S_xy is dropped (n < 3), gradient still exact
        let pos = [[0.0, 0.0], [0.1, 0.0], [0.0, 0.05], [5.0, 5.0]];
        let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], 0.3);
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, 0.3, &mut nbrs);
        let include = [true; 4];
        let ma = MaGradient { pos: &pos, nbrs: &nbrs, include: &include, re: 0.3 };
        let p: Vec<f64> = pos.iter().map(|x| 2.0 * x[0] - 7.0 * x[1]).collect();
        let g = ma.gradient(0, &p);
        assert!((g[0] - 2.0).abs() < 1e-12 && (g[1] + 7.0).abs() < 1e-12, "{g:?}");
        // isolated particle: degenerate, nothing pushed
        let mut row = Vec::new();
        assert!(!ma.normal_derivative_row(3, [0.0, 1.0], &mut row) && row.is_empty());
        assert_eq!(ma.gradient(3, &p), [0.0, 0.0]);
    }
}
