//! Projection-step timing: dam break B (closed tank) at M particles with ISPH, CISPH2 or ISPH_R (α = 0),
//! `steps` steps at the method's paper time step, then the last pressure system solved `reps` more times
//! from the previous pressure (reps = 0: the phase split only). Prints the phase split per step and the
//! solver's cost per solve.
//!
//! cargo run --release --example projection_bench -- [method=cisph2] [M=7200] [steps=20] [threads=2]
//! [reps=5]
//!
//! Environment: REUSE=k (`preconditioner_reuse_steps`), ILU_BLOCKS=b (`ilu_blocks`), MILU=ω (`ilu_modified`),
//! SHIFT=1 (Lind et al.'s shifting, as in the benchmark files), STAB=θ (ISPH_R's `stabilisation`), EVERY=k
//! (iterations per solve over each k steps), SOLVER=jacobi|none (BiCGSTAB with Jacobi or no preconditioner
//! in place of ILU(0)), COARSE=mode and COARSE_STRENGTH=s (`coarse_correction`, `coarse_strength`), ORDER
//! (below).

use std::time::Instant;

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::Case;
use isphr::core::linear_solver::{LinearSolver, Preconditioner, SolverKind, SolverParams};
use isphr::core::method::Method;
use isphr::methods::isph_r::{IsphR, IsphRParams};
use isphr::methods::projection::CoarseCorrectionParam;
use isphr::methods::projection::{Projection, ProjectionParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let method = args.get(1).cloned().unwrap_or_else(|| "cisph2".into());
    let arg = |k: usize, d: usize| args.get(k).map(|s| s.parse().unwrap()).unwrap_or(d);
    let (m, steps, threads, reps) = (arg(2, 7200), arg(3, 20) as u64, arg(4, 2), arg(5, 5));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| run(&method, m, steps, threads, reps));
}

/// ILU_BLOCKS=b: ILU(0) in b diagonal blocks (`ilu_blocks`), default 1.
fn ilu_blocks() -> u32 {
    std::env::var("ILU_BLOCKS").ok().map_or(1, |v| v.parse().expect("ILU_BLOCKS: a count"))
}

/// MILU=ω: the relaxed modified ILU(0) (`ilu_modified`), default 0 (plain ILU(0)).
fn ilu_modified() -> f64 {
    std::env::var("MILU").ok().map_or(0.0, |v| v.parse().expect("MILU: a number in [0, 1]"))
}

/// COARSE=off|additive|fine_first|coarse_first (`coarse_correction`), default off.
fn coarse() -> CoarseCorrectionParam {
    match std::env::var("COARSE").as_deref() {
        Err(_) | Ok("off") => CoarseCorrectionParam::Off,
        Ok("additive") => CoarseCorrectionParam::Additive,
        Ok("fine_first") => CoarseCorrectionParam::FineFirst,
        Ok("coarse_first") => CoarseCorrectionParam::CoarseFirst,
        Ok(v) => panic!("COARSE: off, additive, fine_first or coarse_first, not {v}"),
    }
}

/// COARSE_STRENGTH=s (`coarse_strength`), default that of `ProjectionParams`.
fn coarse_strength() -> f64 {
    std::env::var("COARSE_STRENGTH").ok().map_or(ProjectionParams::default().coarse_strength, |v| {
        v.parse().expect("COARSE_STRENGTH: a number")
    })
}

fn run(method: &str, m: usize, steps: u64, threads: usize, reps: usize) {
    let case = DamBreak { params: DamBreakParams { particles: m, top_wall: true, ..Default::default() } };
    let setup = case.setup().unwrap();
    let mut sys = setup.system(threads);
    // REUSE=k: keep the preconditioner up to k steps (`preconditioner_reuse_steps`)
    let reuse = std::env::var("REUSE").ok().map_or(1, |v| v.parse().expect("REUSE: a step count"));
    // ILU_BLOCKS=b: ILU(0) in b diagonal blocks (`ilu_blocks`)
    let blocks = ilu_blocks();
    let pp = ProjectionParams {
        alpha: 0.0,
        preconditioner_reuse_steps: reuse,
        ilu_blocks: blocks,
        ilu_modified: ilu_modified(),
        coarse_correction: coarse(),
        coarse_strength: coarse_strength(),
        solver: match std::env::var("SOLVER").as_deref() {
            Ok("jacobi") => isphr::methods::projection::SolverChoice::BicgstabJacobi,
            Ok("none") => isphr::methods::projection::SolverChoice::Bicgstab,
            _ => isphr::methods::projection::SolverChoice::BicgstabIlu0,
        },
        // SHIFT=1: Lind et al.'s particle shifting, as in experiments/bench_projection.yaml
        shifting: if std::env::var("SHIFT").is_ok_and(|v| v == "1") {
            isphr::methods::projection::Shifting::Lind2012
        } else {
            isphr::methods::projection::Shifting::None
        },
        ..Default::default()
    };
    // EVERY=k: print the iterations per solve over each k steps
    let every: u64 = std::env::var("EVERY").ok().map_or(0, |v| v.parse().expect("EVERY: a step count"));
    let mut it_window = 0u64;
    let mut proj = if method == "isph" { Projection::isph(pp) } else { Projection::cisph2(pp) };
    // STAB=θ: ISPH_R's row stabilisation (`stabilisation`, 2 in the benchmark files; default 0)
    let stabilisation = std::env::var("STAB").ok().map_or(0.0, |v| v.parse().expect("STAB: a number"));
    let rankine = isphr::methods::isph_r::RankineParams { stabilisation, ..Default::default() };
    let mut isphr = IsphR::new(IsphRParams { projection: pp, rankine });
    let is_r = method == "isph_r";
    let dt_tilde = if is_r { 0.008 } else { 0.002 };
    let dt = dt_tilde * setup.physics.t_ref();
    if is_r { isphr.prepare(&mut sys) } else { proj.prepare(&mut sys) }.unwrap();
    let (mut tn, mut ta, mut ts, mut it) = (0.0, 0.0, 0.0, 0u64);
    let t0 = Instant::now();
    let mut done = 0;
    let mut p_prev = sys.particles.p.clone();
    // how often the pressure system keeps the last step's sparsity pattern (then a symbolic factorisation
    // or an ILU structure could carry over)
    let (mut last_pattern, mut same_pattern) = ((Vec::new(), Vec::new()), 0u64);
    for k in 1..=steps {
        sys.step = k;
        p_prev.copy_from_slice(&sys.particles.p);
        match if is_r { isphr.step(&mut sys, dt) } else { proj.step(&mut sys, dt) } {
            Ok(info) => {
                tn += info.t_neighbours;
                ta += info.t_assembly;
                ts += info.t_solve;
                it += info.solver_iterations as u64;
                it_window += info.solver_iterations as u64;
                if every > 0 && k % every == 0 {
                    println!(
                        "steps {}..{k}: {:.1} iterations/solve",
                        k + 1 - every,
                        it_window as f64 / every as f64
                    );
                    it_window = 0;
                }
            }
            Err(e) => {
                println!("step {k}: {e}");
                break;
            }
        }
        sys.t = k as f64 * dt;
        done = k;
        let a = if is_r { isphr.projection().unwrap() } else { &proj }.last_system().0;
        if last_pattern.0 == a.row_offsets() && last_pattern.1 == a.col_indices() {
            same_pattern += 1;
        }
        last_pattern = (a.row_offsets().to_vec(), a.col_indices().to_vec());
    }
    let wall = t0.elapsed().as_secs_f64();
    println!("pattern unchanged from the step before in {same_pattern} of {done} steps");
    let builds = if is_r { isphr.projection().unwrap() } else { &proj }.preconditioner_builds();
    println!("preconditioners built: {builds} in {done} steps");
    let digest = sys.particles.pos.iter().chain(&sys.particles.vel).fold(0u64, |h, v| {
        (h ^ v[0].to_bits()).rotate_left(7).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ v[1].to_bits()
    });
    let p_max = sys.particles.p.iter().fold(0.0f64, |m, &v| m.max(v.abs()));
    println!("state digest {digest:016x}, max |p| {p_max:.6e}");
    let per = |t: f64| 1e3 * t / done.max(1) as f64;
    println!(
        "{method} M = {m}, {threads} threads: {done} steps, {:.1} ms/step: neighbours {:.1}, assembly {:.1}, \
         solve {:.1}, rest {:.1}; {:.1} iterations/solve",
        per(wall),
        per(tn),
        per(ta),
        per(ts),
        per(wall - tn - ta - ts),
        it as f64 / done.max(1) as f64
    );
    let proj: &Projection = match method {
        "isph_r" => isphr.projection().unwrap(),
        _ => &proj,
    };
    let (a, b, x, unknowns) = proj.last_system();
    let x0: Vec<f64> = unknowns.iter().map(|&i| p_prev[i as usize]).collect();
    println!(
        "system: {} unknowns, {} entries ({:.1} per row)",
        a.n_rows(),
        a.nnz(),
        a.nnz() as f64 / a.n_rows() as f64
    );
    if std::env::var("KERNELS").is_ok() {
        kernels(a, reps);
    }
    if let Ok(order) = std::env::var("ORDER") {
        reorder_trial(a, b, &x0, unknowns, &sys.particles.pos, &sys.particles.kind, &order);
    }
    if reps == 0 {
        // the phase split only (the solver kernels and re-solves need reps ≥ 1)
        return;
    }
    let mut solver = LinearSolver::new();
    solver.set_parallel(threads > 1);
    let k = solver.kernel_timings(a, 20 * reps);
    println!(
        "kernels (best of {}): scaling {:.3} ms, ilu(0) factor {:.3} ms, apply {:.3} ms, DA·u {:.3} ms, \
         coarse space build {:.3} ms, coarse step {:.3} ms",
        20 * reps,
        1e3 * k[0],
        1e3 * k[1],
        1e3 * k[2],
        1e3 * k[3],
        1e3 * k[4],
        1e3 * k[5]
    );
    for (name, kind) in [
        ("bicgstab+ilu0", SolverKind::Bicgstab { preconditioner: Preconditioner::Ilu0 }),
        ("bicgstab+jacobi", SolverKind::Bicgstab { preconditioner: Preconditioner::Jacobi }),
    ] {
        let sp = SolverParams {
            kind,
            rtol: 1e-10,
            max_iters: 1000,
            row_scaling: true,
            reuse_preconditioner: false,
            ilu_blocks: ilu_blocks(),
            ilu_modified: ilu_modified(),
            coarse_correction: coarse().into(),
            coarse_strength: coarse_strength(),
        };
        let mut best = f64::INFINITY;
        let mut info = None;
        let mut diff = 0.0f64;
        for _ in 0..reps {
            let mut xs = x0.clone();
            let t = Instant::now();
            let r = solver.solve(a, b, &mut xs, &sp);
            best = best.min(t.elapsed().as_secs_f64());
            diff = xs.iter().zip(x).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
            info = Some(r);
        }
        println!("{name}: best {:.2} ms, {:?}, max |x - x_run| {diff:.3e}", 1e3 * best, info.unwrap());
    }
}

/// Kernel timings on the last system (scratch experiment).
pub fn kernels(a: &isphr::core::linear_solver::CsrMatrix, reps: usize) {
    let n = a.n_rows();
    let (off, cols, vals) = (a.row_offsets(), a.col_indices(), a.values());
    let cols32: Vec<u32> = cols.iter().map(|&c| c as u32).collect();
    let u: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut w = vec![0.0; n];
    let time = |name: &str, f: &mut dyn FnMut()| {
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t = Instant::now();
            f();
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!("{name}: {:.3} ms", best * 1e3);
    };
    time("spmv usize", &mut || {
        for i in 0..n {
            let r = off[i]..off[i + 1];
            w[i] = cols[r.clone()].iter().zip(&vals[r]).map(|(&j, &v)| v * u[j]).sum();
        }
    });
    time("spmv u32", &mut || {
        for i in 0..n {
            let r = off[i]..off[i + 1];
            w[i] = cols32[r.clone()].iter().zip(&vals[r]).map(|(&j, &v)| v * u[j as usize]).sum();
        }
    });
    use rayon::prelude::*;
    time("spmv u32 par", &mut || {
        w.par_chunks_mut(512).enumerate().for_each(|(b, wc)| {
            for (k, o) in wc.iter_mut().enumerate() {
                let i = b * 512 + k;
                let r = off[i]..off[i + 1];
                *o = cols32[r.clone()].iter().zip(&vals[r]).map(|(&j, &v)| v * u[j as usize]).sum();
            }
        })
    });
    let cols16: Vec<u16> = cols.iter().map(|&c| c as u16).collect();
    time("spmv u16", &mut || {
        for i in 0..n {
            let r = off[i]..off[i + 1];
            w[i] = cols16[r.clone()].iter().zip(&vals[r]).map(|(&j, &v)| v * u[j as usize]).sum();
        }
    });
    let mut diag = vec![0usize; n];
    for i in 0..n {
        diag[i] = off[i] + cols[off[i]..off[i + 1]].binary_search(&i).unwrap();
    }
    let mut lu = vals.to_vec();
    let mut pos = vec![usize::MAX; n];
    time("ilu0 factor", &mut || {
        lu.copy_from_slice(vals);
        for i in 0..n {
            let row = off[i]..off[i + 1];
            for k in row.clone() {
                pos[cols[k]] = k;
            }
            for k in off[i]..diag[i] {
                let c = cols[k];
                let l = lu[k] / lu[diag[c]];
                lu[k] = l;
                for m in diag[c] + 1..off[c + 1] {
                    let q = pos[cols[m]];
                    if q != usize::MAX {
                        lu[q] -= l * lu[m];
                    }
                }
            }
            for k in row {
                pos[cols[k]] = usize::MAX;
            }
        }
    });
    let mut z = vec![0.0; n];
    time("ilu apply usize", &mut || {
        for i in 0..n {
            z[i] = u[i] - (off[i]..diag[i]).map(|k| lu[k] * z[cols[k]]).sum::<f64>();
        }
        for i in (0..n).rev() {
            let s: f64 = (diag[i] + 1..off[i + 1]).map(|k| lu[k] * z[cols[k]]).sum();
            z[i] = (z[i] - s) / lu[diag[i]];
        }
    });
    let z_ref = z.clone();
    // split L / U, u32, interleaved
    let mut l_ent: Vec<(u32, f64)> = Vec::new();
    let mut l_off = vec![0u32];
    for i in 0..n {
        for k in off[i]..diag[i] {
            l_ent.push((cols[k] as u32, lu[k]));
        }
        l_off.push(l_ent.len() as u32);
    }
    let mut u_ent: Vec<(u32, f64)> = Vec::new();
    let mut u_off = vec![0u32];
    let mut u_diag = vec![0.0; n];
    for i in (0..n).rev() {
        for k in diag[i] + 1..off[i + 1] {
            u_ent.push((cols[k] as u32, lu[k]));
        }
        u_off.push(u_ent.len() as u32);
        u_diag[i] = lu[diag[i]];
    }
    time("ilu apply split u32", &mut || {
        for i in 0..n {
            let r = l_off[i] as usize..l_off[i + 1] as usize;
            z[i] = u[i] - l_ent[r].iter().map(|&(c, v)| v * z[c as usize]).sum::<f64>();
        }
        for (q, i) in (0..n).rev().enumerate() {
            let r = u_off[q] as usize..u_off[q + 1] as usize;
            let s: f64 = u_ent[r].iter().map(|&(c, v)| v * z[c as usize]).sum();
            z[i] = (z[i] - s) / u_diag[i];
        }
    });
    let d = z.iter().zip(&z_ref).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    println!("split apply differs by {d:e}");
}

/// ILU(0) iterations on the last system with its unknowns renumbered (scratch experiment): `rows` (row-major
/// by position, cells of 1 spacing), `cols` (column-major), `walls_first`, `reverse`.
fn reorder_trial(
    a: &isphr::core::linear_solver::CsrMatrix,
    b: &[f64],
    x0: &[f64],
    unknowns: &[u32],
    pos: &[[f64; 2]],
    kind: &[isphr::core::particles::Kind],
    order: &str,
) {
    use isphr::core::linear_solver::CsrMatrix;
    let n = a.n_rows();
    let mut perm: Vec<usize> = (0..n).collect(); // perm[new] = old
    let q = |k: usize| pos[unknowns[k] as usize];
    let s = 0.01; // a cell size below the spacing is enough to sort rows
    match order {
        "rows" => perm.sort_by(|&i, &j| {
            let (a, b) = (q(i), q(j));
            ((a[1] / s).floor(), a[0]).partial_cmp(&((b[1] / s).floor(), b[0])).unwrap()
        }),
        "cols" => perm.sort_by(|&i, &j| {
            let (a, b) = (q(i), q(j));
            ((a[0] / s).floor(), a[1]).partial_cmp(&((b[0] / s).floor(), b[1])).unwrap()
        }),
        "walls_first" => {
            perm.sort_by_key(|&i| kind[unknowns[i] as usize] != isphr::core::particles::Kind::Wall)
        }
        "reverse" => perm.reverse(),
        _ => {}
    }
    let mut inv = vec![0; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    let mut pa = CsrMatrix::new(n);
    for &old in &perm {
        let (cols, vals) = a.row(old);
        pa.push_row(cols.iter().zip(vals).map(|(&c, &v)| (inv[c], v)));
    }
    let pb: Vec<f64> = perm.iter().map(|&o| b[o]).collect();
    let px0: Vec<f64> = perm.iter().map(|&o| x0[o]).collect();
    let mut solver = LinearSolver::new();
    let sp = SolverParams {
        kind: SolverKind::Bicgstab { preconditioner: Preconditioner::Ilu0 },
        rtol: 1e-10,
        max_iters: 1000,
        row_scaling: true,
        reuse_preconditioner: false,
        ilu_blocks: ilu_blocks(),
        ilu_modified: ilu_modified(),
        ..Default::default()
    };
    for (name, m, rhs, guess) in [("as run", a, b, x0), (order, &pa, &pb[..], &px0[..])] {
        let mut x = guess.to_vec();
        let t = Instant::now();
        let r = solver.solve(m, rhs, &mut x, &sp);
        println!("order {name}: {:?} in {:.2} ms", r.map(|i| i.iterations), 1e3 * t.elapsed().as_secs_f64());
    }
}
