//! Validations of the methods on their cases, in the release profile (`make test`).
//! Each test says which docs/method.md section it checks and why its tolerance is what it is.

mod common;
use common::run_case;

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::error_measures::elevation_error;
use isphr::cases::sloshing::{SloshingSmall, SloshingSmallParams};
use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::tank::{set_hydrostatic_pressure, FluidBlock, Tank, WallOffset};
use isphr::cases::Case;
use isphr::core::body_force::BodyForce;
use isphr::core::kernel::CubicSpline;
use isphr::core::method::Method;
use isphr::core::particles::Kind;
use isphr::core::system::{Physics, System};
use isphr::core::time_loop::{run, RunControl, RunOutput};
use isphr::methods::wcsph::{Wcsph, WcsphParams};

/// Still water, 1 m × 0.5 m, 2 s of physical time (issue 2): bottom pressure within 3 % of
/// ρgd, no fluid particle moves more than 0.1 s, the surface row stays flat within 0.1 s.
#[test]
fn wcsph_still_water_stays_at_rest() {
    // h/s = 1.3: at h/s ≥ 1.5 the square lattice of the cubic spline rearranges (measured at
    // M = 800: at 1.5 the largest displacement grows from 0.02 s at t = 0.7 s to 0.9 s at 1.4 s
    // and 1.06 s at 2 s; at 1.8 the bottom fluid row slides along the wall row below it, 0.014 s at t = 0.9 s, 0.41 s
    // at t = 2 s, while the surface stays flat within 0.02 s; Thomas & Couchman's kernel
    // gradient, flat inside q < 2/3, does not stop it: 0.49 s), so WCSPH at rest is tested where
    // the lattice is stable
    let case = StillWater {
        params: StillWaterParams {
            particles: 800,
            h_over_s: 1.3,
            wall_offset: WallOffset::Lattice,
            ..Default::default()
        },
    };
    let setup = case.setup().unwrap();
    let t_ref = setup.physics.t_ref();
    let t_end = 2.0 / t_ref;
    // dt~ = 0.001 (CFL c0·dt/h = 0.16 at M = 800): stable and 3× cheaper than the paper's 0.000313
    let (_, out) = run_case(&setup, &mut Wcsph::new(WcsphParams::default()), 0.001, t_end, 50, 2);
    assert!(out.error.is_none(), "{:?}", out.error);
    let m = case.metrics(&out.series);
    let get = |k: &str| m.iter().find(|x| x.0 == k).unwrap().1;
    let disp = get("max_displacement_over_s");
    let spread = get("max_surface_spread_over_s");
    // average the bottom pressure over the last 0.5 s to remove the acoustic ripple
    let pw = out.series.column(StillWater::P_WALL).unwrap();
    let tail = &pw[pw.len() * 3 / 4..];
    let p_wall = tail.iter().sum::<f64>() / tail.len() as f64;
    let pf = out.series.column(StillWater::P_FLUID).unwrap();
    let tail = &pf[pf.len() * 3 / 4..];
    let p_fluid = tail.iter().sum::<f64>() / tail.len() as f64;
    eprintln!("still water WCSPH: max displacement {disp:.4} s, surface spread {spread:.4} s, p_wall/ρgd {p_wall:.4}, p_fluid/hydrostatic {p_fluid:.4}");
    assert!(disp < 0.1, "a fluid particle moved {disp} s");
    assert!(spread < 0.1, "surface spread {spread} s");
    // the lattice layout puts the bottom wall row s/2 below the bed: hydrostatic there is
    // ρg(d + s/2) = 1.025 ρgd at M = 800
    assert!((p_wall - 1.0).abs() < 0.03, "bottom wall pressure {p_wall} ρgd");
    assert!((p_fluid - 1.0).abs() < 0.03, "bottom fluid row pressure {p_fluid} of hydrostatic");
}

fn dam_break_front_error(m: usize) -> (f64, usize, RunOutput) {
    let case = DamBreak {
        params: DamBreakParams { particles: m, wall_offset: WallOffset::Lattice, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    // to t~ = 1.3 (T = 2.6), past the last reference point used (T ≤ 2.5)
    let (_, out) = run_case(&setup, &mut Wcsph::new(WcsphParams::default()), 0.000313, 1.3, 16, 2);
    assert!(out.error.is_none(), "{:?}", out.error);
    let metrics = case.metrics(&out.series);
    let err = metrics.iter().find(|x| x.0 == "front_error_martin_moyce").unwrap().1;
    let n = metrics.iter().find(|x| x.0 == "front_error_points").unwrap().1 as usize;
    (err, n, out)
}

/// Dam break against Martin & Moyce (§12.1): mean relative front error over 0.5 ≤ T ≤ 2.5.
#[test]
fn wcsph_dam_break_front_against_martin_moyce() {
    // Measured on this code (2026-12-13, AVX-512 pair loop, `dry_walls_push: false`): 0.0527 at
    // M = 800, 0.0298 at M = 3200 (plain dynamic boundary particles gave 0.0550 and 0.0275, the
    // portable build 0.0586 and 0.0266: summation order and fused multiply–adds move the front by
    // a fraction of a spacing). The band of ±0.01 absorbs such changes of
    // rounding, and any real change of the front shows. The paper's WCSPH front leads
    // the experiment slightly; both stay well inside the 10 % a good WCSPH reaches.
    for &(m, measured) in &[(800usize, 0.0527), (3200, 0.0298)] {
        let (err, n, _) = dam_break_front_error(m);
        eprintln!("dam break WCSPH M = {m}: front error {err:.4} over {n} points");
        assert_eq!(n, 8, "the 8 Martin & Moyce points with 0.5 ≤ T ≤ 2.5 are all covered");
        assert!((err - measured).abs() < 0.01, "front error {err}, measured before {measured}");
        assert!(err < 0.10, "front error {err}");
    }
}

/// A symmetric two-column collapse stays mirror-symmetric within 1e-6·s for 200 steps.
#[test]
fn wcsph_two_column_collapse_stays_symmetric() {
    let s = 0.025;
    let tank = Tank {
        width: 2.0,
        height: 2.0,
        top_wall: true,
        s,
        dummy_layers: 2,
        wall_offset: WallOffset::Lattice,
    };
    let blocks = [
        FluidBlock { origin: [0.0, 0.0], nx: 16, ny: 32 },
        FluidBlock { origin: [2.0 - 16.0 * s, 0.0], nx: 16, ny: 32 },
    ];
    let (mut particles, _) = tank.build(&blocks, 1000.0);
    set_hydrostatic_pressure(&mut particles, 1000.0, 9.81, |x| (x <= 0.4 || x >= 1.6).then_some(0.8));
    // mirror partner of every particle by position
    let n = particles.len();
    let key = |p: [f64; 2]| ((p[0] / s * 2.0).round() as i64, (p[1] / s * 2.0).round() as i64);
    let mut index = std::collections::HashMap::new();
    for i in 0..n {
        index.insert(key(particles.pos[i]), i);
    }
    let mirror: Vec<usize> =
        (0..n).map(|i| index[&key([2.0 - particles.pos[i][0], particles.pos[i][1]])]).collect();
    let physics = Physics { rho0: 1000.0, g: 9.81, nu: 1e-6, l_ref: 0.8 };
    let kernel = CubicSpline::from_spacing(s, 1.8);
    let mut sys =
        System::new(particles, kernel, s, physics, BodyForce::Constant([0.0, -9.81]), tank.domain(), 1);
    let mut method = Wcsph::new(WcsphParams::default());
    let ctl = RunControl {
        dt: 0.000313 * physics.t_ref(),
        n_steps: 200,
        output_every: 200,
        snapshot_steps: vec![],
    };
    let out = run(&mut sys, &mut method, &[], &ctl, &mut |_, _| {});
    assert!(out.error.is_none());
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for i in 0..n {
        if sys.particles.kind[i] != Kind::Fluid {
            continue;
        }
        let (a, b) = (sys.particles.pos[i], sys.particles.pos[mirror[i]]);
        worst = worst.max((a[0] - (2.0 - b[0])).abs()).max((a[1] - b[1]).abs());
        moved = moved.max((sys.particles.vel[i][0]).abs());
    }
    eprintln!("two-column collapse: asymmetry {:.3e} s after 200 steps (max |u| {moved:.3} m/s)", worst / s);
    assert!(moved > 0.01, "the columns should have started to collapse");
    assert!(worst < 1e-6 * s, "asymmetry {worst} m");
}

fn sloshing(particles: usize, a0_over_d: f64, h_over_s: f64) -> SloshingSmall {
    SloshingSmall {
        params: SloshingSmallParams {
            particles,
            a0_over_d,
            h_over_s,
            wall_offset: WallOffset::Lattice,
            ..Default::default()
        },
    }
}

/// The swaying frame with a0 = 0 (§12.4, issue 7): the sloshing case must then be the still tank.
/// Bitwise: g_eff = (−a0ω² cos ωt, −g) = (−0, −g) adds nothing, so the run equals the same set-up
/// with the constant body force (0, −g). And it stays at rest like the still-water case.
#[test]
fn wcsph_swaying_frame_with_zero_amplitude_is_the_still_tank() {
    // h/s = 1.3 as in `wcsph_still_water_stays_at_rest` (the square lattice rearranges at h/s ≥ 1.5)
    let case = sloshing(288, 0.0, 1.3);
    let setup = case.setup().unwrap();
    assert!(matches!(setup.body_force, BodyForce::Sway { a0, .. } if a0 == 0.0));
    let mut still = setup.clone();
    still.body_force = BodyForce::Constant([0.0, -9.81]);
    // t~ = 2 at dt~ = 0.001 (CFL c0·dt/h = 31.3 m/s · 0.226 ms / 0.054 m = 0.13)
    let (a, out_a) = run_case(&setup, &mut Wcsph::new(WcsphParams::default()), 0.001, 2.0, 100, 1);
    let (b, out_b) = run_case(&still, &mut Wcsph::new(WcsphParams::default()), 0.001, 2.0, 100, 1);
    assert!(out_a.error.is_none() && out_b.error.is_none(), "{:?} {:?}", out_a.error, out_b.error);
    assert_eq!(a.particles.pos, b.particles.pos, "a0 = 0 must reproduce the still tank exactly");
    assert_eq!(out_a.series, out_b.series);
    let s = setup.s;
    let mut disp: f64 = 0.0;
    let mut speed: f64 = 0.0;
    for i in 0..a.particles.len() {
        if a.particles.kind[i] == Kind::Fluid {
            let (x, x0) = (a.particles.pos[i], setup.particles.pos[i]);
            disp = disp.max((x[0] - x0[0]).hypot(x[1] - x0[1]));
            speed = speed.max(a.particles.vel[i][0].hypot(a.particles.vel[i][1]));
        }
    }
    let eta = out_a.series.column(SloshingSmall::ETA).unwrap();
    let eta_max = eta.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "sloshing tank, a0 = 0, M = 288, t~ = 2: max displacement {:.4} s, max |u| {speed:.2e} m/s, max |η|/d {eta_max:.2e}",
        disp / s
    );
    // the still-water bounds (0.1 s) and a velocity far below the forced one (a0ω ≈ 2e-3 m/s)
    assert!(disp < 0.1 * s, "a fluid particle moved {} s", disp / s);
    assert!(speed < 2e-3, "max |u| = {speed} m/s");
}

/// Small-amplitude sloshing against linear theory (§12.4, §13), WCSPH at M = 288 over the first
/// 1.5 forcing periods (t~ ≤ 10, where η_a reaches its first trough, −3.9e-3 d at t~ ≈ 10).
#[test]
fn wcsph_small_sloshing_follows_linear_theory() {
    // the case's h/s = 1.8; dt~ = 0.001 (CFL c0·dt/h = 31.3 m/s · 0.226 ms / 0.075 m = 0.094), 3.2×
    // cheaper than the paper's 0.000313
    let (dt, t_end) = (0.001, 10.0);
    let forced = sloshing(288, 0.001, 1.8);
    let rest = sloshing(288, 0.0, 1.8);
    let (_, out) =
        run_case(&forced.setup().unwrap(), &mut Wcsph::new(WcsphParams::default()), dt, t_end, 10, 2);
    let (_, still) =
        run_case(&rest.setup().unwrap(), &mut Wcsph::new(WcsphParams::default()), dt, t_end, 10, 2);
    assert!(out.error.is_none() && still.error.is_none(), "{:?} {:?}", out.error, still.error);
    let t = &out.series.t_tilde;
    let eta = out.series.column(SloshingSmall::ETA).unwrap();
    let eta_still = still.series.column(SloshingSmall::ETA).unwrap();
    let a = forced.analytic_eta_over_d(t);
    let e_raw = elevation_error(eta, &a, 1.0);
    let response: Vec<f64> = eta.iter().zip(eta_still).map(|(f, s)| f - s).collect();
    let e_resp = elevation_error(&response, &a, 1.0);
    let e_zero = elevation_error(&vec![0.0; a.len()], &a, 1.0);
    let e_still = elevation_error(eta_still, &vec![0.0; a.len()], 1.0);
    let m = forced.metrics(&out.series);
    let get = |k: &str| m.iter().find(|x| x.0 == k).unwrap().1;
    let e_metric = get("e_r_eta");
    let e_quarter = get("e_r_eta_quarter");
    let aq = forced.analytic_eta_at(6.5 / 24.0, t);
    let eq_zero = elevation_error(&vec![0.0; aq.len()], &aq, 1.0);
    let eq = out.series.column(SloshingSmall::ETA_QUARTER).unwrap();
    let eq_still = still.series.column(SloshingSmall::ETA_QUARTER).unwrap();
    let eq_drift = elevation_error(eq_still, &vec![0.0; aq.len()], 1.0);
    let corr = |x: &[f64], y: &[f64]| {
        let n = x.len() as f64;
        let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
        let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
        let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
        let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
        sxy / (sxx * syy).sqrt()
    };
    let (c_wall, c_quarter) = (corr(eta, &a), corr(eq, &aq));
    eprintln!(
        "sloshing WCSPH M = 288, t~ ≤ 10: wall column E_rη {e_raw:.3e} (summary {e_metric:.3e}), still-tank drift \
         {e_still:.3e}, forced − still {e_resp:.3e}, η = 0 would give {e_zero:.3e}, correlation {c_wall:.3}; \
         quarter column E {e_quarter:.3e}, still drift {eq_drift:.3e}, η = 0 would give {eq_zero:.3e}, correlation {c_quarter:.3}"
    );
    assert_eq!(e_metric, e_raw);
    // Measured (2026-12-13, with `dry_walls_push: false`, the default): wall column E_rη 1.463e-3,
    // still-tank drift alone 3.34e-4, η = 0 would give 1.475e-3, correlation with theory 0.262;
    // quarter column E 4.98e-4 (η = 0: 8.85e-4, drift alone 2.9e-5), correlation 0.948. With plain
    // dynamic boundary particles (`dry_walls_push: true`) the wall column's surface particle sank next
    // to the dry wall particles above it, pushed down by its own pressure: E_rη 5.195e-3, of which
    // the still-tank drift 5.059e-3; quarter column 6.28e-4, correlation 0.909. At M = 288 the wall
    // signal (≤ 4e-3 d) is 5 % of a spacing, and the wall column does not follow theory yet in the
    // first 1.5 periods; away from the wall the surface does, in phase and shape: the frame, the
    // forcing and the analytic solution agree.
    assert!(c_quarter > 0.85, "quarter column correlation with theory {c_quarter}");
    assert!(e_quarter < 0.8 * eq_zero, "quarter column E {e_quarter} vs {eq_zero} for η = 0");
    // the wall-column value as measured, ±5 %: a regression band for changes of the method or probe
    assert!((e_raw / 1.463e-3 - 1.0).abs() < 0.05, "wall column E_rη {e_raw}");
    assert!((e_still / 3.338e-4 - 1.0).abs() < 0.05, "still-tank drift {e_still}");
}

/// The dry-wall rule of WCSPH (`dry_walls_push`, §3 walls [C]): a fluid particle at pressure
/// p_i below a boundary particle at p = 0, no gravity, at rest. With plain dynamic boundary
/// particles the pair pushes it away with its own pressure, a_i = −m_j (p_i/ρi²) ∇_i W_ij
/// exactly; with the default the dry particle takes no part of p_i and exerts nothing.
#[test]
fn wcsph_dry_wall_pushes_only_when_asked() {
    let (s, rho0, p_i) = (0.01, 1000.0, 500.0);
    let kernel = CubicSpline::from_spacing(s, 1.8);
    let physics = Physics { rho0, g: 9.81, nu: 1e-6, l_ref: 0.5 };
    let accel = |push: bool| {
        let mut p = isphr::core::particles::Particles::with_capacity(2);
        p.push(Kind::Fluid, [0.0, 0.0], rho0, rho0 * s * s, [0.0; 2]);
        p.push(Kind::Wall, [0.0, s], rho0, rho0 * s * s, [0.0, -1.0]);
        p.p[0] = p_i;
        let mut sys = System::new(
            p,
            kernel,
            s,
            physics,
            BodyForce::Constant([0.0, 0.0]),
            ([-0.1, -0.1], [0.1, 0.1]),
            1,
        );
        let mut m = Wcsph::new(WcsphParams { dry_walls_push: push, ..Default::default() });
        m.prepare(&mut sys).unwrap();
        let (rho_i, m_j) = (sys.particles.rho[0], sys.particles.mass[1]);
        assert_eq!(sys.particles.p[1], 0.0, "the wall particle is dry");
        let dt = 1e-7;
        sys.step = 1;
        m.step(&mut sys, dt).unwrap();
        let a = [sys.particles.vel[0][0] / dt, sys.particles.vel[0][1] / dt];
        // the exact pair force of (4a) with p_j = 0: r_ij = (0, −s)
        let f = kernel.grad_factor(s);
        let exact_y = -m_j * sys.particles.p[0] / (rho_i * rho_i) * f * (-s);
        (a, exact_y)
    };
    let (a, exact_y) = accel(true);
    assert!(exact_y < 0.0, "the dry particle above pushes down");
    assert_eq!(a[0], 0.0);
    assert!((a[1] / exact_y - 1.0).abs() < 1e-6, "a_y = {} against {exact_y}", a[1]);
    let (a, _) = accel(false);
    assert_eq!(a, [0.0, 0.0], "the dry particle exerts nothing");
}
