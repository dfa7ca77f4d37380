//! WCSPH gives the same numbers run after run and for any thread count (issue 2): its pair
//! loop sweeps fixed blocks of particles, each with its own accumulators, reduced in a fixed
//! order. The builds of the pair loop (portable, AVX2, AVX-512) differ only by rounding. The
//! projection methods and ISPH_R too (issues 5, 6): per-particle loops and fixed-order sums.

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::method::Method;
use isphr::core::particles::Particles;
use isphr::methods::isph_r::{IsphR, IsphRParams};
use isphr::methods::projection::{CoarseCorrectionParam, Projection, ProjectionParams, SolverChoice};
use isphr::methods::wcsph::{Simd, Wcsph, WcsphParams};

/// The dam break at M = 800 after `steps` WCSPH steps on `threads` threads with build `simd`.
fn run(threads: usize, simd: Simd, steps: u64) -> Particles {
    let case = DamBreak {
        params: DamBreakParams { particles: 800, wall_offset: WallOffset::Lattice, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    let dt = 0.000313 * setup.physics.t_ref();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sys = setup.system(threads);
        let mut method = Wcsph::new(WcsphParams::default()).with_simd(simd);
        method.prepare(&mut sys).unwrap();
        for k in 1..=steps {
            sys.step = k;
            method.step(&mut sys, dt).unwrap();
            sys.t = k as f64 * dt;
            sys.check(true).unwrap();
        }
        sys.particles
    })
}

/// Every position, velocity, density and pressure as bits.
fn bits(p: &Particles) -> Vec<u64> {
    let mut v = Vec::new();
    for i in 0..p.len() {
        v.extend([p.pos[i][0], p.pos[i][1], p.vel[i][0], p.vel[i][1], p.rho[i], p.p[i]].map(f64::to_bits));
    }
    v
}

#[test]
fn two_runs_on_two_threads_are_bit_identical() {
    let simd = Simd::detect();
    let (a, b) = (run(2, simd, 300), run(2, simd, 300));
    assert!(bits(&a) == bits(&b), "two runs on 2 threads differ");
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let simd = Simd::detect();
    let (a, b) = (run(1, simd, 300), run(2, simd, 300));
    assert!(bits(&a) == bits(&b), "1 and 2 threads differ");
    // and the column has moved, so the comparison means something
    let moved = a.vel.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
    assert!(moved > 0.2, "largest speed {moved} m/s");
}

#[test]
fn pair_loop_builds_agree_to_rounding() {
    let s = (0.5f64 * 1.0 / 800.0).sqrt();
    let portable = run(1, Simd::Portable, 300);
    for simd in [Simd::Avx2, Simd::Avx512] {
        if !simd.available() {
            continue;
        }
        let p = run(1, simd, 300);
        let dx = (0..p.len())
            .map(|i| (p.pos[i][0] - portable.pos[i][0]).abs().max((p.pos[i][1] - portable.pos[i][1]).abs()))
            .fold(0.0, f64::max);
        eprintln!("{simd:?} against portable after 300 steps: largest position difference {:.2e} s", dx / s);
        // measured 9e-15 s here: rounding, which a real difference of the terms would exceed by far
        assert!(dx < 1e-9 * s, "{simd:?}: positions differ by {dx} m");
    }
}

/// The closed-tank dam break at M = 800 after `steps` steps of a projection method (`cisph2` or `isph_r`,
/// α = 0, BiCGSTAB + ILU(0); `cisph2_blocks`: CISPH2 with ILU(0) in 2 blocks; `cisph2_milu`: the same
/// relaxed to MILU(0.8); `cisph2_coarse`: BiCGSTAB with Jacobi and the coarse correction, as in Table 1) on
/// `threads` threads.
fn run_projection(method: &str, threads: usize, steps: u64) -> Particles {
    let case = DamBreak { params: DamBreakParams { particles: 800, top_wall: true, ..Default::default() } };
    let setup = case.setup().unwrap();
    let pp = ProjectionParams { alpha: 0.0, ..Default::default() };
    let (mut method, dt_tilde): (Box<dyn Method>, f64) = match method {
        "cisph2_blocks" => (Box::new(Projection::cisph2(ProjectionParams { ilu_blocks: 2, ..pp })), 0.002),
        "cisph2_milu" => {
            let milu = ProjectionParams { ilu_blocks: 2, ilu_modified: 0.8, ..pp };
            (Box::new(Projection::cisph2(milu)), 0.002)
        }
        "cisph2_coarse" => {
            let coarse = ProjectionParams {
                solver: SolverChoice::BicgstabJacobi,
                coarse_correction: CoarseCorrectionParam::CoarseFirst,
                ..pp
            };
            (Box::new(Projection::cisph2(coarse)), 0.002)
        }
        "isph_r" => (Box::new(IsphR::new(IsphRParams { projection: pp, ..Default::default() })), 0.008),
        _ => (Box::new(Projection::cisph2(pp)), 0.002),
    };
    let dt = dt_tilde * setup.physics.t_ref();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sys = setup.system(threads);
        method.prepare(&mut sys).unwrap();
        for k in 1..=steps {
            sys.step = k;
            method.step(&mut sys, dt).unwrap();
            sys.t = k as f64 * dt;
            sys.check(method.checks_density()).unwrap();
        }
        sys.particles
    })
}

#[test]
fn projection_methods_give_the_same_bits_on_one_and_two_threads() {
    // parallel flags, rows (sorted and merged per block), correction and matrix–vector products in fixed
    // blocks: the system, its solve and the step are the same whatever the split
    // `ilu_blocks: 2`: the two blocks are factored and applied on two threads, or one after the other
    for (method, steps) in
        [("cisph2", 60), ("isph_r", 30), ("cisph2_blocks", 60), ("cisph2_milu", 60), ("cisph2_coarse", 60)]
    {
        let (a, b, c) = (
            run_projection(method, 1, steps),
            run_projection(method, 2, steps),
            run_projection(method, 2, steps),
        );
        assert!(bits(&a) == bits(&b), "{method}: 1 and 2 threads differ");
        assert!(bits(&b) == bits(&c), "{method}: two runs on 2 threads differ");
        let moved = a.vel.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
        assert!(moved > 0.2, "{method}: largest speed {moved} m/s");
    }
}
