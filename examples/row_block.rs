//! The ISPH_R pressure rows of a group of particles at one step: run CASE with `isph_r` to step K, then
//! print, for each listed particle, its row of the last pressure system (diagonal, the off-diagonal entries
//! by particle, the right-hand side, the solution) and, for the group, the smallest and largest singular
//! values of the row-scaled block that couples the listed unknowns among themselves, with the singular
//! vector of the smallest:
//! `cargo run --release --example row_block -- CASE 'CASE_YAML' 'ISPH_R_YAML' DT_TILDE K 'i j k …'`.
//! For the violent-tank failure of docs/experiments.md: `row_block sloshing_violent '{particles: 2880,
//! periods: 4.0}' '{…}' 0.008 5723 '794 1327 1456 1612 1818 2538'`.
use isphr::core::method::Method;
use isphr::experiment::registry;
use isphr::methods::isph_r::{IsphR, IsphRParams};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize| a.get(i).cloned().expect("usage: CASE CASE_YAML ISPH_R_YAML DT_TILDE K 'ids'");
    let (case, _) = registry::case_and_method(
        &arg(1),
        serde_yaml::from_str(&arg(2)).unwrap(),
        "isph_r",
        &serde_yaml::from_str(&arg(3)).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{}: {}", e.path, e.message));
    let params: IsphRParams = serde_yaml::from_str(&arg(3)).unwrap();
    let dt_tilde: f64 = arg(4).parse().unwrap();
    let k_stop: u64 = arg(5).parse().unwrap();
    let ids: Vec<usize> = arg(6).split_whitespace().map(|v| v.parse().unwrap()).collect();
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    let mut m = IsphR::new(params);
    m.prepare(&mut sys).unwrap();
    let dt = dt_tilde * setup.physics.t_ref();
    let rho_g_l = setup.physics.rho0 * setup.physics.g * setup.physics.l_ref;
    for k in 1..=k_stop {
        sys.step = k;
        let r = m.step(&mut sys, dt);
        sys.t = k as f64 * dt;
        if let Err(e) = r {
            println!("step {k}: {e}");
            break;
        }
    }
    let proj = m.projection().expect("isph_r has a projection step");
    let (a, b, x, unknowns) = proj.last_system();
    let p = &sys.particles;
    // row of each listed particle
    let row_of = |i: usize| unknowns.iter().position(|&u| u as usize == i);
    let mut rows = Vec::new();
    for &i in &ids {
        let Some(r) = row_of(i) else {
            println!("particle {i}: no unknown (free surface or dry)");
            continue;
        };
        rows.push(r);
        let (cols, vals) = a.row(r);
        let d = cols.iter().zip(vals).find(|(&c, _)| c == r).map_or(0.0, |(_, &v)| v);
        let off: f64 = cols.iter().zip(vals).filter(|(&c, _)| c != r).map(|(_, v)| v.abs()).sum();
        println!(
            "particle {i} row {r} at ({:.4}, {:.4}) {:?} fs {}: diag {d:.3e}, Σ|off|/|diag| {:.2}, b {:.3e}, \
             p {:.2} ρgL",
            p.pos[i][0],
            p.pos[i][1],
            p.kind[i],
            p.free_surface[i],
            off / d.abs(),
            b[r],
            x[r] / rho_g_l
        );
        let mut entries: Vec<(usize, f64)> = cols.iter().zip(vals).map(|(&c, &v)| (c, v)).collect();
        entries.sort_by(|u, w| w.1.abs().total_cmp(&u.1.abs()));
        for (c, v) in entries.iter().take(12) {
            let j = unknowns[*c] as usize;
            println!(
                "    {j:5} ({:.4}, {:.4}) {:?} {:+.3} of diag, p {:.2} ρgL",
                p.pos[j][0],
                p.pos[j][1],
                p.kind[j],
                v / d,
                x[*c] / rho_g_l
            );
        }
    }
    // the block among the listed rows, each row scaled by its largest entry (the solver's scaling)
    let n = rows.len();
    let mut blk = vec![vec![0.0; n]; n];
    for (bi, &r) in rows.iter().enumerate() {
        let (cols, vals) = a.row(r);
        let scale = vals.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for (&c, &v) in cols.iter().zip(vals) {
            if let Some(bj) = rows.iter().position(|&q| q == c) {
                blk[bi][bj] = v / scale;
            }
        }
    }
    // singular values from the eigenvalues of BᵀB (Jacobi rotations; n is small)
    let mut g = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..n {
            g[i][j] = (0..n).map(|k| blk[k][i] * blk[k][j]).sum();
        }
    }
    let mut v = vec![vec![0.0; n]; n];
    for (i, vi) in v.iter_mut().enumerate() {
        vi[i] = 1.0;
    }
    for _ in 0..100 {
        for pi in 0..n {
            for qi in pi + 1..n {
                if g[pi][qi].abs() < 1e-300 {
                    continue;
                }
                let theta = 0.5 * (2.0 * g[pi][qi]).atan2(g[qi][qi] - g[pi][pi]);
                let (c, s) = (theta.cos(), theta.sin());
                for k in 0..n {
                    let (gkp, gkq) = (g[k][pi], g[k][qi]);
                    g[k][pi] = c * gkp - s * gkq;
                    g[k][qi] = s * gkp + c * gkq;
                }
                for k in 0..n {
                    let (gpk, gqk) = (g[pi][k], g[qi][k]);
                    g[pi][k] = c * gpk - s * gqk;
                    g[qi][k] = s * gpk + c * gqk;
                }
                for vk in v.iter_mut() {
                    let (vp, vq) = (vk[pi], vk[qi]);
                    vk[pi] = c * vp - s * vq;
                    vk[qi] = s * vp + c * vq;
                }
            }
        }
    }
    let mut sv: Vec<(f64, usize)> = (0..n).map(|i| (g[i][i].max(0.0).sqrt(), i)).collect();
    sv.sort_by(|u, w| u.0.total_cmp(&w.0));
    if let (Some(lo), Some(hi)) = (sv.first(), sv.last()) {
        println!("block of {n} rows (row-scaled): σ_min {:.3e}, σ_max {:.3e}", lo.0, hi.0);
        let vec: Vec<String> = (0..n).map(|k| format!("{}:{:+.2}", unknowns[rows[k]], v[k][lo.1])).collect();
        println!("  σ_min vector: {}", vec.join(" "));
    }
}
