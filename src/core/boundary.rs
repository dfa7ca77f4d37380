//! Wall conditions of the projection methods (docs/method.md §8): the Neumann rows (26) with Ma's
//! gradient (§7, §8.2), the dummy-particle pressure extrapolation (§8.3) and the velocity condition (§8.4).
//!
//! Wall particles carry pressure unknowns; a wall particle is *wet* when a fluid particle lies within 2h
//! and Ma's stencil (fluid and wall neighbours, no dummies) is non-degenerate. Dry wall particles get
//! p = 0 and no row. Free-surface particles are known (p = 0) columns and are dropped from every row.
//! Imports core only.

use super::neighbours::NeighbourList;
use super::operators::MaGradient;
use super::particles::Kind;

/// Whether wall particle `i` carries an unknown: some fluid particle lies within the list's radius and
/// Ma's stencil is non-degenerate (so its normal-derivative row exists), with S_nn / S_tt at least
/// `min_normal_moment` ([`MaGradient::normal_moment_ratio`]; 0 accepts every such stencil).
pub fn wall_is_wet(
    ma: &MaGradient,
    kind: &[Kind],
    nbrs: &NeighbourList,
    i: usize,
    normal: [f64; 2],
    min_normal_moment: f64,
) -> bool {
    nbrs.of(i).iter().any(|&j| kind[j as usize] == Kind::Fluid)
        && ma.normal_moment_ratio(i, normal).is_some_and(|r| r >= min_normal_moment)
}

/// Push the Neumann row (26b) of wall particle `i` into `out` as (particle, coefficient), diagonal first:
/// A_II = −Σ_J Γ_IJ, A_IJ = Γ_IJ with Γ_IJ = n·(Γ^x, Γ^y)_IJ (1/m), and return the right-hand side
/// B_I = ρ0 n·[(u*_I − u^n_I)/Δt − U̇_I] (Pa/m). Returns None for a degenerate stencil (nothing pushed).
#[allow(clippy::too_many_arguments)]
pub fn wall_neumann_row(
    ma: &MaGradient,
    i: usize,
    normal: [f64; 2],
    u_star: [f64; 2],
    u_n: [f64; 2],
    wall_accel: [f64; 2],
    rho0: f64,
    dt: f64,
    out: &mut Vec<(u32, f64)>,
) -> Option<f64> {
    if !ma.normal_derivative_row(i, normal, out) {
        return None;
    }
    let a = [(u_star[0] - u_n[0]) / dt - wall_accel[0], (u_star[1] - u_n[1]) / dt - wall_accel[1]];
    Some(rho0 * (normal[0] * a[0] + normal[1] * a[1]))
}

/// For every dummy particle, its nearest wall particle (§8.3), by brute force over the walls (dummies and
/// walls never move in the computational frame, so this is done once). Entries for non-dummies are
/// `u32::MAX`.
pub fn nearest_wall_of_dummies(pos: &[[f64; 2]], kind: &[Kind]) -> Vec<u32> {
    let walls: Vec<usize> = (0..pos.len()).filter(|&i| kind[i] == Kind::Wall).collect();
    (0..pos.len())
        .map(|d| {
            if kind[d] != Kind::Dummy {
                return u32::MAX;
            }
            let mut best = (f64::INFINITY, u32::MAX);
            for &w in &walls {
                let (dx, dy) = (pos[d][0] - pos[w][0], pos[d][1] - pos[w][1]);
                let r2 = dx * dx + dy * dy;
                // strict: the first wall at the smallest distance wins, so ties resolve by index
                if r2 < best.0 {
                    best = (r2, w as u32);
                }
            }
            best.1
        })
        .collect()
}

/// Dummy pressures (§8.3): p_d = p_w + ρ0 (g_eff − U̇)·(r_d − r_w), w the nearest wall particle.
pub fn extrapolate_dummy_pressure(
    pos: &[[f64; 2]],
    nearest_wall: &[u32],
    accel: [f64; 2],
    rho0: f64,
    p: &mut [f64],
) {
    for d in 0..pos.len() {
        let w = nearest_wall[d];
        if w == u32::MAX {
            continue;
        }
        let w = w as usize;
        let dr = [pos[d][0] - pos[w][0], pos[d][1] - pos[w][1]];
        p[d] = p[w] + rho0 * (accel[0] * dr[0] + accel[1] * dr[1]);
    }
}

/// Velocity condition (24) as in §8.4 for fluid particle `i`: for every wall particle w among its neighbours
/// that the particle faces (tangential offset |(r_i − r_w)·t_w| ≤ s, t_w ⊥ n_w), with d = (r_i − r_w)·n_w,
/// a particle closer than `min_gap` (s/2) that moves towards the wall ((u_i − U_w)·n_w < 0) loses its normal
/// relative velocity and is put back to d = `min_gap`. Walls are taken in neighbour order, so at a corner
/// both walls act (the nearest wall particle alone would be the corner particle, whose bisector normal lets
/// a particle slide into the corner). A particle whose step from `from` (its position at the start of the
/// step) took it across the wall row (d < 0) is put back to `min_gap` too, but keeps its velocity when that
/// points away: x^{n+1} averages u^n and u^{n+1}, so a particle can cross the wall with a u^{n+1} that
/// already points away. (Putting back every particle whose step entered the s/2 band this way made ISPH_R
/// diverge in dam break A, α = 0.1, at step 310.) Particles moving away are otherwise left alone (jets must
/// be able to leave a wall). Returns true when it clamped.
#[allow(clippy::too_many_arguments)]
pub fn clamp_at_wall(
    i: usize,
    nbrs: &NeighbourList,
    kind: &[Kind],
    normal: &[[f64; 2]],
    wall_vel: &[[f64; 2]],
    pos_walls: &[[f64; 2]],
    min_gap: f64,
    from: [f64; 2],
    x: &mut [f64; 2],
    u: &mut [f64; 2],
) -> bool {
    let mut clamped = false;
    // one spacing of tangential reach (min_gap is s/2), so the wall particles next to a corner cover the
    // corner region too
    let reach = 2.0 * min_gap * (1.0 + 1e-9);
    for &j in nbrs.of(i) {
        let w = j as usize;
        if kind[w] != Kind::Wall {
            continue;
        }
        let n = normal[w];
        let rel = [x[0] - pos_walls[w][0], x[1] - pos_walls[w][1]];
        let tangential = (-rel[0] * n[1] + rel[1] * n[0]).abs();
        if tangential > reach {
            continue;
        }
        let d = rel[0] * n[0] + rel[1] * n[1];
        let un = (u[0] - wall_vel[w][0]) * n[0] + (u[1] - wall_vel[w][1]) * n[1];
        if d >= min_gap {
            continue;
        }
        // crossed the wall row itself on a step towards it
        let crossed = d < 0.0 && (x[0] - from[0]) * n[0] + (x[1] - from[1]) * n[1] < 0.0;
        if un < 0.0 {
            u[0] -= un * n[0];
            u[1] -= un * n[1];
        }
        if un < 0.0 || crossed {
            x[0] += (min_gap - d) * n[0];
            x[1] += (min_gap - d) * n[1];
            clamped = true;
        }
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::neighbours::CellGrid;

    /// A flat bottom wall row at y = 0, dummies below, a fluid lattice above at y = (j + 1/2)s.
    fn bed(s: f64) -> (Vec<[f64; 2]>, Vec<Kind>, Vec<[f64; 2]>) {
        let (mut pos, mut kind, mut normal) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..20 {
            for j in 0..6 {
                pos.push([(i as f64 + 0.5) * s, (j as f64 + 0.5) * s]);
                kind.push(Kind::Fluid);
                normal.push([0.0, 0.0]);
            }
            for l in 0..3 {
                pos.push([(i as f64 + 0.5) * s, -(l as f64) * s]);
                kind.push(if l == 0 { Kind::Wall } else { Kind::Dummy });
                normal.push(if l == 0 { [0.0, 1.0] } else { [0.0, 0.0] });
            }
        }
        (pos, kind, normal)
    }

    #[test]
    fn neumann_row_is_exact_for_hydrostatic_pressure() {
        let s = 0.05;
        let (pos, kind, normal) = bed(s);
        let h = 1.8 * s;
        let mut grid = CellGrid::new([-1.0, -1.0], [2.0, 2.0], 2.0 * h);
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, 2.0 * h, &mut nbrs);
        let include: Vec<bool> = kind.iter().map(|&k| k != Kind::Dummy).collect();
        let ma = MaGradient::new(&pos, &nbrs, &include, h);
        let (rho0, g) = (1000.0, 9.81);
        let p: Vec<f64> = pos.iter().map(|x| rho0 * g * (0.3 - x[1])).collect();
        let dt = 1e-3;
        let mut row = Vec::new();
        for i in (0..pos.len()).filter(|&i| kind[i] == Kind::Wall) {
            assert!(wall_is_wet(&ma, &kind, &nbrs, i, normal[i], 0.0));
            row.clear();
            let b =
                wall_neumann_row(&ma, i, normal[i], [0.0, -g * dt], [0.0, 0.0], [0.0; 2], rho0, dt, &mut row)
                    .unwrap();
            let lhs: f64 = row.iter().map(|&(j, c)| c * p[j as usize]).sum();
            assert!((lhs - b).abs() < 1e-9 * rho0 * g, "wall {i}: {lhs} vs {b}");
        }
        // dummies: the extrapolation continues the hydrostatic field exactly
        let nearest = nearest_wall_of_dummies(&pos, &kind);
        let mut q = p.clone();
        for d in 0..q.len() {
            if kind[d] == Kind::Dummy {
                q[d] = 0.0;
            }
        }
        extrapolate_dummy_pressure(&pos, &nearest, [0.0, -g], rho0, &mut q);
        for d in 0..q.len() {
            assert!((q[d] - p[d]).abs() < 1e-9 * rho0 * g, "dummy {d}");
        }
    }

    #[test]
    fn clamp_only_particles_moving_towards_the_wall() {
        let s = 0.05;
        let (pos, kind, normal) = bed(s);
        let mut grid = CellGrid::new([-1.0, -1.0], [2.0, 2.0], 3.6 * s);
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, 3.6 * s, &mut nbrs);
        let vel = vec![[0.0; 2]; pos.len()];
        let i = 5 * 9; // the bottom fluid particle of column 5
        assert_eq!(kind[i], Kind::Fluid);
        let at = |y: f64| [pos[i][0], y * s];
        let (mut x, mut u) = (at(0.2), [0.3, -1.0]);
        assert!(clamp_at_wall(i, &nbrs, &kind, &normal, &vel, &pos, 0.5 * s, at(0.2), &mut x, &mut u));
        assert!((x[1] - 0.5 * s).abs() < 1e-12 && u == [0.3, 0.0]);
        // moving away, and this step moved it away (or not at all): left alone
        let (mut x, mut u) = (at(0.2), [0.3, 1.0]);
        assert!(!clamp_at_wall(i, &nbrs, &kind, &normal, &vel, &pos, 0.5 * s, at(0.1), &mut x, &mut u));
        assert!(u == [0.3, 1.0] && x[1] == 0.2 * s);
        // moving away now, this step brought it closer than s/2 but not across the wall: left alone
        let (mut x, mut u) = (at(0.2), [0.3, 1.0]);
        assert!(!clamp_at_wall(i, &nbrs, &kind, &normal, &vel, &pos, 0.5 * s, at(0.6), &mut x, &mut u));
        // moving away now, but this step took it across the wall row: put back, velocity kept
        let (mut x, mut u) = (at(-0.1), [0.3, 1.0]);
        assert!(clamp_at_wall(i, &nbrs, &kind, &normal, &vel, &pos, 0.5 * s, at(0.6), &mut x, &mut u));
        assert!((x[1] - 0.5 * s).abs() < 1e-12 && u == [0.3, 1.0]);
    }
}
