//! ISPH_R (docs/method.md §6) on the still tank, in the release profile: the hydrostatic exactness of
//! §14.3 and the neighbour-radius check; and dam break A at the paper's step with α = 0.1. Each test prints what it measured and says why its tolerance is
//! what it is.

mod common;
use common::{hydrostatic_max_error, run_case};

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::method::Method;
use isphr::core::system::StepError;
use isphr::methods::isph_r::{IsphR, IsphRParams};

fn still_tank(particles: usize, h_over_s: f64) -> StillWater {
    StillWater {
        params: StillWaterParams {
            particles,
            h_over_s,
            wall_offset: WallOffset::OnWall,
            ..Default::default()
        },
    }
}

/// Largest |p − ρg(y_s − y)| / (ρ g d) over the particles with a pressure unknown and the free-surface
/// particles after one ISPH_R solve at rest at the paper's dt~ = 0.008, y_s the height of the flagged top
/// row at r* (as `hydrostatic_error` of tests/projection.rs for the other methods).
fn hydrostatic_error(params: &str) -> (f64, usize) {
    let case = still_tank(800, 1.8);
    let setup = case.setup().unwrap();
    let mut sys = setup.system(2);
    let params: IsphRParams = serde_yaml::from_str(params).unwrap();
    let mut m = IsphR::new(params);
    m.prepare(&mut sys).unwrap();
    let dt = 0.008 * setup.physics.t_ref();
    let proj = m.projection_mut().expect("prepared");
    proj.predict_and_solve(&mut sys, dt).unwrap();
    let unknowns = proj.last_solve().unknowns;
    (hydrostatic_max_error(&sys, case.params.rho0, case.params.g, case.params.depth), unknowns)
}

/// §14.3: with α = 0 the ISPH_R rows (zero row sums, exact for linear p with either MLS basis, and a
/// right-hand side that vanishes for the uniform u* = Δt g of the first step), Ma's wall rows (exact for
/// linear p) and p = 0 on the flat surface row admit the hydrostatic solution exactly, with every wet wall on
/// its Neumann row (`wall_surface: none`; the default p = 0 on the wall particles beside the surface is a
/// boundary condition of its own). Sparse LU, because exactness is algebraic; BiCGSTAB + ILU(0) at the
/// default rtol 1e-10 is reported beside (its error is the tolerance).
#[test]
fn hydrostatic_single_solve() {
    let (err_it, _) = hydrostatic_error("{alpha: 0.0, solver: bicgstab_ilu0, wall_surface: none}");
    eprintln!("ISPH_R hydrostatic single solve, BiCGSTAB + ILU(0) at rtol 1e-10: {err_it:.3e}");
    for extra in [
        "",
        ", mls_basis: quadratic",
        ", mls_weight: gaussian",
        ", n_theta: 4",
        ", ri_factor: 0.9",
        ", stabilisation: 2.0",
        ", stabilisation: 2.0, mls_basis: quadratic",
    ] {
        let (err, unknowns) =
            hydrostatic_error(&format!("{{alpha: 0.0, solver: sparse_lu, wall_surface: none{extra}}}"));
        eprintln!(
            "ISPH_R hydrostatic single solve{extra}: max |p − ρg(y_s − y)|/ρgd = {err:.3e} ({unknowns} unknowns)"
        );
        // round-off of an LU solve whose rows have ~40 entries of size O(1): 1e-8 is §14.3's bound
        assert!(err < 1e-8, "{extra}: {err}");
    }
}

/// The circle points and their MLS fits must lie inside the neighbour lists (radius 2h): r_w + c_R s ≤ 2h.
/// With h = 1.3 s (2h = 2.6 s) and the default r_w = 2.5 s, c_R = 0.5 they do not, and `prepare` refuses.
#[test]
fn neighbour_radius_must_cover_the_stencil() {
    let setup = still_tank(800, 1.3).setup().unwrap();
    let mut sys = setup.system(1);
    let mut m = IsphR::new(IsphRParams::default());
    match m.prepare(&mut sys) {
        Err(StepError::Setup { reason }) => {
            eprintln!("{reason}");
            assert!(reason.contains("2.5 + 0.5 = 3 exceeds 2h/s = 2.6"), "{reason}");
        }
        other => panic!("expected a setup error, got {other:?}"),
    }
    // r_w = 2.0 s fits (2.5 ≤ 2.6)
    let params: IsphRParams = serde_yaml::from_str("{rw_over_s: 2.0}").unwrap();
    let mut m = IsphR::new(params);
    assert!(m.prepare(&mut sys).is_ok());
}

/// Dam break A (§12.1), M = 800, at the paper's dt~ = 0.008 to t~ = 3 with the paper's α = 0.1, each
/// particle's t = 0 summation density as the α reference (`alpha_ref: initial_sum`) and the other keys at
/// their defaults (R_I factor 0.5). With α = 0 the same run fails at t~ = 1.62 (experiments/
/// dam_break_a_isph_r.yaml), and with α = 0.1 and ρ0 as the reference it does not start; this one
/// completes (measured front error 0.1715 over the Martin & Moyce window; 0.1133 with the correction
/// gradient `sph_symmetric`, the default before 2026-12-13). With `density_correction: position` it
/// completed too (0.1246, `sph_symmetric`); at R_I factor 0.7 and 0.9 only the one-equation reading does
/// (docs/experiments.md).
#[test]
fn dam_break_a_alpha_initial_sum_completes() {
    for (correction, want) in [("velocity", 0.1715)] {
        let case = DamBreak {
            params: DamBreakParams { particles: 800, wall_offset: WallOffset::OnWall, ..Default::default() },
        };
        let setup = case.setup().unwrap();
        let params: IsphRParams = serde_yaml::from_str(&format!(
            "{{alpha: 0.1, alpha_ref: initial_sum, density_correction: {correction}}}"
        ))
        .unwrap();
        let mut m = IsphR::new(params);
        let (_, out) = run_case(&setup, &mut m, 0.008, 3.0, 5, 2);
        let metrics = case.metrics(&out.series);
        let err = metrics.iter().find(|x| x.0 == "front_error_martin_moyce").unwrap().1;
        eprintln!(
            "ISPH_R dam break M = 800, α = 0.1 initial_sum {correction}: front error {err:.4}, {} steps, \
             error {:?}, wall {:.2} s",
            out.steps, out.error, out.totals.wall
        );
        assert!(out.error.is_none(), "{correction}: {:?}", out.error);
        // deterministic; ±0.01 absorbs summation-order changes only
        assert!((err - want).abs() < 0.01, "{correction}: front error {err}, measured before {want}");
    }
}

/// The swaying frame with a0 = 0 (issue 7: "a still tank in the moving frame stays still") for ISPH_R
/// with the options that run the small-amplitude sloshing (`pressure_gradient: corrected`, `surface_walls:
/// absent`, α = 0): every row, wall stencil and gradient is then exact for the hydrostatic state, so the
/// tank stays at rest to round-off. M = 288 to t~ = 10 at the paper's dt~ = 0.008 (1250 steps; measured
/// 2026-12-14: largest displacement 8.7e-11 s, |η| 3.9e-13 d; at M = 800 over t~ = 50, |η| ≤ 4.5e-11 d).
/// The bounds, 1e-6 s and 1e-9 d, are far above round-off and far below what the sway would give
/// (a0 = 0.001 d is 0.012 s at this M, η up to 4.5e-3 d). With a0 = 0 the frame's acceleration term is
/// zero: this checks the swaying body force's path, not its value (the WCSPH test checks it bitwise).
#[test]
fn swaying_frame_with_zero_amplitude_stays_at_rest() {
    use isphr::cases::sloshing::{SloshingSmall, SloshingSmallParams};
    use isphr::core::body_force::BodyForce;
    use isphr::core::particles::Kind;
    let case = SloshingSmall {
        params: SloshingSmallParams { particles: 288, a0_over_d: 0.0, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    assert!(matches!(setup.body_force, BodyForce::Sway { a0, .. } if a0 == 0.0));
    let params: IsphRParams =
        serde_yaml::from_str("{alpha: 0.0, pressure_gradient: corrected, surface_walls: absent}").unwrap();
    let (sys, out) = run_case(&setup, &mut IsphR::new(params), 0.008, 10.0, 25, 1);
    assert!(out.error.is_none(), "{:?}", out.error);
    let s = setup.s;
    let p = &sys.particles;
    let disp = (0..p.len())
        .filter(|&i| p.kind[i] == Kind::Fluid)
        .map(|i| (p.pos[i][0] - setup.particles.pos[i][0]).hypot(p.pos[i][1] - setup.particles.pos[i][1]))
        .fold(0.0, f64::max);
    let eta = out.series.column(SloshingSmall::ETA).unwrap();
    let eta_max = eta.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "ISPH_R, swaying frame with a0 = 0, M = 288, t~ = 10: max displacement {:.3e} s, max |η|/d {eta_max:.3e}",
        disp / s
    );
    assert!(disp < 1e-6 * s, "a fluid particle moved {} s", disp / s);
    assert!(eta_max < 1e-9, "|η|/d reached {eta_max}");
}

/// Small sloshing (§12.4), ISPH_R at M = 288 to t~ = 20: the wall column follows linear theory as closely as
/// the quarter column once the wall particles at and above the water level carry p = 0 (`wall_surface:
/// above_fluid`) and are left out of the free-surface census (`fs_wall_directions: neumann`). With the
/// density rule the wall particle at y = d (ρ*/ρ0 = 0.94) keeps a Neumann row and extrapolates a pressure
/// into the corner; with either rule but the full census the top particle next to the wall is not
/// flagged. Measured 2026-12-14 (E_rη of the case's metrics, wall / quarter column): above_fluid + neumann
/// 1.52e-4 / 1.23e-4, above_fluid + all 9.47e-4 / 2.40e-4, density + all (the earlier configuration)
/// 2.43e-3 / 4.1e-4. Bounds: for the new rules the wall within 1.5× the interior and below the paper's
/// headline level 10^−3.4; each of the other two at least 3× its interior (this pins the earlier
/// behaviour on purpose: it is what the new rules are measured against).
#[test]
fn sloshing_wall_column_follows_theory_with_the_water_level_wall_at_zero() {
    use isphr::cases::sloshing::{SloshingSmall, SloshingSmallParams};
    let case = SloshingSmall {
        params: SloshingSmallParams {
            particles: 288,
            duration: 20.0,
            wall_offset: WallOffset::OnWall,
            ..Default::default()
        },
    };
    let setup = case.setup().unwrap();
    let errors = |extra: &str| {
        let yaml = format!("{{alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, {extra}}}");
        let params: IsphRParams = serde_yaml::from_str(&yaml).unwrap();
        let (_, out) = run_case(&setup, &mut IsphR::new(params), 0.008, 20.0, 1, 1);
        assert!(out.error.is_none(), "{extra}: {:?}", out.error);
        let m = case.metrics(&out.series);
        let get = |k: &str| m.iter().find(|x| x.0 == k).unwrap().1;
        (get("e_r_eta"), get("e_r_eta_quarter"))
    };
    let (wall, quarter) = errors("wall_surface: above_fluid, fs_wall_directions: neumann");
    let (wall1, quarter1) = errors("wall_surface: above_fluid, fs_wall_directions: all");
    let (wall0, quarter0) = errors("wall_surface: density, fs_wall_directions: all");
    eprintln!(
        "sloshing ISPH_R M = 288 to t~ = 20, E_rη wall / quarter: above_fluid + neumann {wall:.3e} / {quarter:.3e}, \
         above_fluid + all {wall1:.3e} / {quarter1:.3e}, density + all {wall0:.3e} / {quarter0:.3e}"
    );
    assert!(wall <= 1.5 * quarter, "the wall column does not follow theory: {wall} against {quarter}");
    assert!(wall < 10f64.powf(-3.4), "E_rη = {wall}");
    assert!(wall1 >= 3.0 * quarter1, "without the census mask the wall column follows theory too");
    assert!(wall0 >= 3.0 * quarter0, "the earlier rule no longer shows the sinking wall column");
}

/// The ISPH_R job of `experiments/sloshing_small.yaml` at M = 288, read from the file (its resolved case and
/// method parameters, wall rules, θ = 2 and particle shifting), run over the file's whole duration t~ = 50 at
/// its dt~: it finishes, and its wall-column error is below the paper's headline level 10^−3.4, which is
/// what the file's headline tables rest on. Measured 2026-12-25: E_rη 1.81e-4 at the wall column, 1.27e-4
/// at the quarter column (docs/experiments.md, "ISPH_R's break-up in the small sloshing").
#[test]
fn sloshing_small_experiment_isph_r_reaches_the_headline_level_at_m288() {
    use isphr::experiment::{registry, spec};
    let exp = spec::parse(include_str!("../experiments/sloshing_small.yaml"), "sloshing_small.yaml").unwrap();
    let job = exp
        .jobs
        .iter()
        .find(|j| {
            j.method == "isph_r" && j.case_params.get("particles").and_then(|v| v.as_u64()) == Some(288)
        })
        .expect("an ISPH_R job at M = 288");
    let (case, mut method) =
        registry::case_and_method(&job.case, job.case_params.clone(), &job.method, &job.method_params)
            .unwrap_or_else(|e| panic!("{}: {}", e.path, e.message));
    let setup = case.setup().unwrap();
    let (_, out) = run_case(&setup, method.as_mut(), job.dt_tilde, job.t_end, 1, 1);
    assert!(out.error.is_none(), "{:?}", out.error);
    let m = case.metrics(&out.series);
    let get = |k: &str| m.iter().find(|x| x.0 == k).unwrap().1;
    let (wall, quarter) = (get("e_r_eta"), get("e_r_eta_quarter"));
    eprintln!(
        "sloshing_small.yaml, ISPH_R at M = 288 to t~ = {}: E_rη wall {wall:.3e}, quarter {quarter:.3e}",
        job.t_end
    );
    assert!(wall < 10f64.powf(-3.4), "E_rη = {wall}");
}

/// `weak_row_ratio` (docs/experiments.md, "A Rankine row that does not hold its own pressure"): a Rankine
/// row whose off-diagonal entries outweigh its diagonal by more than the bound is replaced by ISPH's row
/// (20a) with ISPH's right-hand side. A bound below every row's ratio swaps every inner row, so after one
/// step from rest the pressure system is ISPH's entry for entry, and so is its solution. At the bound 10 no
/// row of the still tank is weak (their ratios are about 2.7), so the system is the plain ISPH_R one bit for
/// bit.
#[test]
fn weak_row_ratio_swaps_in_the_isph_row() {
    use isphr::methods::projection::{Projection, ProjectionParams};
    let case = still_tank(800, 1.8);
    let setup = case.setup().unwrap();
    let dt = 0.008 * setup.physics.t_ref();
    let base = "alpha: 0.0, solver: sparse_lu, wall_surface: none";
    let isph_r = |extra: &str| {
        let mut sys = setup.system(1);
        let params: IsphRParams = serde_yaml::from_str(&format!("{{{base}{extra}}}")).unwrap();
        let mut m = IsphR::new(params);
        m.prepare(&mut sys).unwrap();
        let proj = m.projection_mut().expect("prepared");
        proj.predict_and_solve(&mut sys, dt).unwrap();
        let (a, b, x, u) = proj.last_system();
        (a.clone(), b.to_vec(), x.to_vec(), u.to_vec())
    };
    let isph = {
        let mut sys = setup.system(1);
        let params: ProjectionParams = serde_yaml::from_str(&format!("{{{base}}}")).unwrap();
        let mut m = Projection::isph(params);
        m.prepare(&mut sys).unwrap();
        m.predict_and_solve(&mut sys, dt).unwrap();
        let (a, b, x, u) = m.last_system();
        (a.clone(), b.to_vec(), x.to_vec(), u.to_vec())
    };
    let plain = isph_r("");
    let all_swapped = isph_r(", weak_row_ratio: 1.0e-12");
    let at_ten = isph_r(", weak_row_ratio: 10.0");
    let same = |s: &(isphr::core::linear_solver::CsrMatrix, Vec<f64>, Vec<f64>, Vec<u32>),
                t: &(isphr::core::linear_solver::CsrMatrix, Vec<f64>, Vec<f64>, Vec<u32>)| {
        s.3 == t.3
            && s.0.row_offsets() == t.0.row_offsets()
            && s.0.col_indices() == t.0.col_indices()
            && s.0.values() == t.0.values()
            && s.1 == t.1
            && s.2 == t.2
    };
    eprintln!(
        "still tank, one step: {} unknowns; every row swapped equals ISPH: {}; bound 10 equals plain ISPH_R: \
         {}; plain ISPH_R equals ISPH: {}",
        plain.3.len(),
        same(&all_swapped, &isph),
        same(&at_ten, &plain),
        same(&plain, &isph)
    );
    // a bad bound, or the combination whose α solve would read swapped rows in the wrong scaling, is
    // refused; with α = 0 or the velocity correction the key is accepted
    for (yaml, key) in [
        ("{weak_row_ratio: -1.0}", "must be ≥ 0"),
        (
            "{weak_row_ratio: 10.0, alpha: 0.1, density_correction: position}",
            "weak_row_ratio: not with alpha > 0",
        ),
    ] {
        let err = serde_yaml::from_str::<IsphRParams>(yaml).expect_err(yaml).to_string();
        assert!(err.contains(key), "{yaml}: {err}");
    }
    for yaml in [
        "{weak_row_ratio: 10.0, alpha: 0.1, density_correction: velocity}",
        "{weak_row_ratio: 10.0, alpha: 0.0}",
    ] {
        serde_yaml::from_str::<IsphRParams>(yaml).expect(yaml);
    }
    assert!(same(&all_swapped, &isph));
    assert!(same(&at_ten, &plain));
    // the comparison can tell the two rows apart
    assert!(!same(&plain, &isph));
}

/// Inner rows that make a singular system (every inner row empty), with ISPH's rows as the fallback: the
/// mechanism behind ISPH_R's `fallback_isph_rows`.
struct EmptyRowsIsphFallback(isphr::core::laplacian::CorrectedOptions);

impl isphr::methods::projection::InnerRows for EmptyRowsIsphFallback {
    fn row(&self, _: &isphr::methods::projection::PpeContext, _: usize, _: &mut Vec<(u32, f64)>) -> f64 {
        0.0
    }
    fn has_fallback(&self) -> bool {
        true
    }
    fn fallback_row(
        &self,
        ctx: &isphr::methods::projection::PpeContext,
        i: usize,
        out: &mut Vec<(u32, f64)>,
    ) -> f64 {
        use isphr::methods::projection::SphRows;
        SphRows { laplacian: isphr::core::laplacian::Laplacian::Isph, options: self.0 }.row(ctx, i, out)
    }
}

#[test]
fn a_system_that_does_not_solve_is_rebuilt_with_the_fallback_rows() {
    use isphr::core::linear_solver::CsrMatrix;
    use isphr::methods::projection::{Projection, ProjectionParams};
    type System = (CsrMatrix, Vec<f64>, Vec<f64>, Vec<u32>);
    let same_system = |s: &System, t: &System| {
        s.3 == t.3
            && s.0.row_offsets() == t.0.row_offsets()
            && s.0.col_indices() == t.0.col_indices()
            && s.0.values() == t.0.values()
            && s.1 == t.1
    };
    let case = still_tank(800, 1.8);
    let setup = case.setup().unwrap();
    let dt = 0.008 * setup.physics.t_ref();
    let base = "alpha: 0.0, wall_surface: none";
    let params: ProjectionParams = serde_yaml::from_str(&format!("{{{base}}}")).unwrap();
    let isph = {
        let mut sys = setup.system(1);
        let mut m = Projection::isph(params);
        m.prepare(&mut sys).unwrap();
        m.predict_and_solve(&mut sys, dt).unwrap();
        let (a, b, x, u) = m.last_system();
        (a.clone(), b.to_vec(), x.to_vec(), u.to_vec())
    };

    // (1) the mechanism: a singular system of empty rows (ILU(0) and the LU fallback both fail) is rebuilt
    // with the fallback rows, and the step goes on with exactly ISPH's system and solution
    let mut sys = setup.system(1);
    let rows = EmptyRowsIsphFallback(params.corrected_options());
    let mut m = Projection::with_rows("empty", params, Box::new(rows));
    m.prepare(&mut sys).unwrap();
    let info = m.predict_and_solve(&mut sys, dt).expect("the fallback rows solve");
    let (a, b, x, u) = m.last_system();
    let rebuilt = (a.clone(), b.to_vec(), x.to_vec(), u.to_vec());
    eprintln!(
        "empty rows: row fallback {}, {} LU fallback(s), {} iterations; system is ISPH's: {}; largest |x − x_ISPH| \
         {:.3e}",
        info.row_fallback,
        info.lu_fallbacks,
        info.solver_iterations,
        same_system(&rebuilt, &isph),
        rebuilt.2.iter().zip(&isph.2).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
    );
    assert!(info.row_fallback && info.lu_fallbacks == 1 && m.row_fallbacks() == 1);
    assert!(same_system(&rebuilt, &isph));
    assert_eq!(rebuilt.2, isph.2, "the same system from the same start: the same solution");

    // (2) ISPH_R's key: an unreachable tolerance makes every solve fail, so the step reports both failures,
    // and the system left behind is the one rebuilt with ISPH's rows, entry for entry
    let unreachable = ", rtol: 1.0e-300, max_iters: 3";
    let mut sys = setup.system(1);
    let p: IsphRParams =
        serde_yaml::from_str(&format!("{{{base}{unreachable}, fallback_isph_rows: true}}")).unwrap();
    let mut r = IsphR::new(p);
    r.prepare(&mut sys).unwrap();
    let proj = r.projection_mut().expect("prepared");
    let err = proj.predict_and_solve(&mut sys, dt).expect_err("no solve meets 1e-300").to_string();
    let (a, b, x, u) = proj.last_system();
    let left = (a.clone(), b.to_vec(), x.to_vec(), u.to_vec());
    eprintln!("ISPH_R with an unreachable tolerance: {err}");
    assert!(err.contains("LU fallback") && err.contains("with the fallback rows"), "{err}");
    assert!(same_system(&left, &isph), "the system rebuilt with ISPH's rows is ISPH's");
    // without the key the step fails on ISPH_R's own system, which is not ISPH's
    let mut sys = setup.system(1);
    let p: IsphRParams = serde_yaml::from_str(&format!("{{{base}{unreachable}}}")).unwrap();
    let mut r = IsphR::new(p);
    r.prepare(&mut sys).unwrap();
    let proj = r.projection_mut().expect("prepared");
    let err = proj.predict_and_solve(&mut sys, dt).expect_err("no solve meets 1e-300").to_string();
    assert!(!err.contains("with the fallback rows"), "{err}");
    let (a, b, x, u) = proj.last_system();
    assert!(!same_system(&(a.clone(), b.to_vec(), x.to_vec(), u.to_vec()), &isph));

    // the combination whose α solve would read the right-hand side in the wrong scaling is refused
    let yaml = "{fallback_isph_rows: true, alpha: 0.1, density_correction: position}";
    let err = serde_yaml::from_str::<IsphRParams>(yaml).expect_err(yaml).to_string();
    assert!(err.contains("fallback_isph_rows: not with alpha > 0"), "{err}");
    serde_yaml::from_str::<IsphRParams>(
        "{fallback_isph_rows: true, alpha: 0.1, density_correction: velocity}",
    )
    .unwrap();
}
