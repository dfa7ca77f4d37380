//! Validations of the projection methods ISPH, CISPH1 and CISPH2 (docs/method.md §4–§10) on the still
//! tank and the dam break, in the release profile. Each test prints what it measured and says why its
//! tolerance is what it is.

mod common;
use common::{hydrostatic_max_error, run_case};

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::method::Method;
use isphr::methods::projection::{Projection, ProjectionParams};

const METHODS: [&str; 3] = ["isph", "cisph1", "cisph2"];

fn make(name: &str, params: ProjectionParams) -> Projection {
    match name {
        "isph" => Projection::isph(params),
        "cisph1" => Projection::cisph1(params),
        "cisph2" => Projection::cisph2(params),
        _ => unreachable!(),
    }
}

fn still_tank(particles: usize) -> StillWater {
    StillWater {
        params: StillWaterParams {
            particles,
            h_over_s: 1.8,
            wall_offset: WallOffset::OnWall,
            ..Default::default()
        },
    }
}

/// Largest |p − ρg(y_s − y)| / (ρ g d) over the particles with a pressure unknown and the free-surface
/// particles after one solve at rest with α = 0, y_s the height of the flagged top row at r*. Every wet
/// wall carries its Neumann row (`wall_surface: none`): the default p = 0 on the wall particles beside the
/// surface (`density`) is a boundary condition of its own, not exact for linear p (1.75e-1 with CISPH2).
fn hydrostatic_error(name: &str, solver: &str) -> (f64, usize) {
    let (err, unknowns, _) = hydrostatic_solve(name, &format!("solver: {solver}"));
    (err, unknowns)
}

/// [`hydrostatic_error`] with the method's keys `extra` (YAML), and the pressures.
fn hydrostatic_solve(name: &str, extra: &str) -> (f64, usize, Vec<f64>) {
    let case = still_tank(800);
    let setup = case.setup().unwrap();
    let mut sys = setup.system(2);
    let params: ProjectionParams =
        serde_yaml::from_str(&format!("{{alpha: 0.0, wall_surface: none, {extra}}}")).unwrap();
    let mut m = make(name, params);
    m.prepare(&mut sys).unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    m.predict_and_solve(&mut sys, dt).unwrap();
    let err = hydrostatic_max_error(&sys, case.params.rho0, case.params.g, case.params.depth);
    (err, m.last_solve().unknowns, sys.particles.p.clone())
}

/// `ilu_blocks`: with the unknowns numbered left to right and ILU(0) in 3 blocks, BiCGSTAB still solves
/// the hydrostatic system (CISPH2, exact for linear p): the same unknowns, and the pressure of every
/// particle within the solver tolerance of the one-block solve (rtol 1e-10 relative to ‖B‖).
#[test]
fn hydrostatic_single_solve_with_ilu_in_blocks() {
    let (err_1, unknowns_1, p_1) = hydrostatic_solve("cisph2", "solver: bicgstab_ilu0");
    let (err_3, unknowns_3, p_3) = hydrostatic_solve("cisph2", "solver: bicgstab_ilu0, ilu_blocks: 3");
    eprintln!("hydrostatic single solve cisph2, ILU(0) in 1 / 3 blocks: {err_1:.3e} / {err_3:.3e}");
    assert_eq!(unknowns_1, unknowns_3);
    // §14.3's bound, as for the one-block solve (1.4e-10) and LU
    assert!(err_3 < 1e-8, "{err_3}");
    let p_bottom = p_1.iter().fold(0.0f64, |m, &p| m.max(p.abs()));
    let diff = p_1.iter().zip(&p_3).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
    eprintln!("largest difference {:.3e} of the bottom pressure", diff / p_bottom);
    assert!(diff <= 1e-8 * p_bottom, "largest difference {diff:e} Pa against {p_bottom:e} Pa");
}

/// `ilu_modified`: BiCGSTAB with MILU(ω) in place of ILU(0) solves the hydrostatic system (CISPH2) to the
/// same tolerance, in one block and in two: the same unknowns and every pressure within the solver
/// tolerance of the ILU(0) solve (rtol 1e-10 relative to ‖B‖).
#[test]
fn hydrostatic_single_solve_with_modified_ilu() {
    let (_, unknowns_0, p_0) = hydrostatic_solve("cisph2", "solver: bicgstab_ilu0");
    let p_bottom = p_0.iter().fold(0.0f64, |m, &p| m.max(p.abs()));
    for extra in ["ilu_modified: 0.8", "ilu_modified: 1.0", "ilu_modified: 0.8, ilu_blocks: 2"] {
        let (err, unknowns, p) = hydrostatic_solve("cisph2", &format!("solver: bicgstab_ilu0, {extra}"));
        let diff = p_0.iter().zip(&p).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
        eprintln!(
            "hydrostatic single solve cisph2, {extra}: {err:.3e}, {:.3e} of p_bottom from ILU(0)",
            diff / p_bottom
        );
        assert_eq!(unknowns, unknowns_0);
        assert!(err < 1e-8, "{extra}: {err}");
        assert!(diff <= 1e-8 * p_bottom, "{extra}: largest difference {diff:e} Pa against {p_bottom:e} Pa");
    }
}

/// `coarse_correction`: BiCGSTAB with the two-level preconditioner (over Jacobi, as in Table 1, and over
/// ILU(0)) solves the hydrostatic systems of ISPH and CISPH2 to the same tolerance: the same unknowns and
/// every pressure within the solver tolerance of the ILU(0) solve; CISPH2's exact rows keep §14.3's bound.
#[test]
fn hydrostatic_single_solve_with_coarse_correction() {
    for name in ["isph", "cisph2"] {
        let (_, unknowns_0, p_0) = hydrostatic_solve(name, "solver: bicgstab_ilu0");
        let p_bottom = p_0.iter().fold(0.0f64, |m, &p| m.max(p.abs()));
        for extra in [
            "solver: bicgstab_jacobi, coarse_correction: coarse_first",
            "solver: bicgstab_jacobi, coarse_correction: coarse_first, coarse_strength: 0.1",
            "solver: bicgstab_ilu0, coarse_correction: additive",
            "solver: bicgstab_ilu0, coarse_correction: fine_first, ilu_blocks: 2",
        ] {
            let (err, unknowns, p) = hydrostatic_solve(name, extra);
            let diff = p_0.iter().zip(&p).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
            eprintln!(
                "hydrostatic single solve {name}, {extra}: {err:.3e}, {:.3e} of p_bottom from ILU(0)",
                diff / p_bottom
            );
            assert_eq!(unknowns, unknowns_0);
            if name == "cisph2" {
                assert!(err < 1e-8, "{extra}: {err}");
            }
            assert!(
                diff <= 1e-8 * p_bottom,
                "{name}, {extra}: largest difference {diff:e} Pa against {p_bottom:e} Pa"
            );
        }
    }
}

/// §14.3: with α = 0, rows exact for linear p (CISPH2's corrected Laplacian, Ma's wall rows) and p = 0 on
/// the flat surface row admit the hydrostatic solution exactly; ISPH (20a) and CISPH1 (kernel gradient)
/// are not exact for linear fields on truncated supports (surface, walls), so they are only reported and
/// held to their measured values. Solved by sparse LU (exactness is algebraic); the default BiCGSTAB at
/// rtol 1e-10 is reported beside (its error is the solver tolerance).
#[test]
fn hydrostatic_single_solve() {
    let errs: Vec<(&str, f64)> = METHODS
        .iter()
        .map(|&name| {
            let (err_it, _) = hydrostatic_error(name, "bicgstab_ilu0");
            eprintln!("hydrostatic single solve {name}, BiCGSTAB + ILU(0) at rtol 1e-10: {err_it:.3e}");
            let (err, unknowns) = hydrostatic_error(name, "sparse_lu");
            eprintln!("hydrostatic single solve {name}: max |p − ρg(y_s − y)|/ρgd = {err:.3e} ({unknowns} unknowns)");
            (name, err)
        })
        .collect();
    for (name, err) in errs {
        match name {
            // round-off of an LU solve with rows of ~40 entries of size 1/s²: 1e-8 is §14.3's bound
            "cisph2" => assert!(err < 1e-8, "{name}: {err}"),
            // measured 0.2703 (ISPH) and 0.2135 (CISPH1), both at the bottom corners where two truncated
            // supports meet; the band only absorbs summation-order changes
            "isph" => assert!((err - 0.2703).abs() < 0.005, "{name}: {err}"),
            _ => assert!((err - 0.2135).abs() < 0.005, "{name}: {err}"),
        }
    }
}

/// Still tank for 2 s (issue): no fluid particle moves more than 0.1 s, and the bottom wall pressure stays
/// within 2 % of the discrete hydrostatic value ρg(d − s/2) (the surface row, at d − s/2, carries p = 0;
/// against ρgd the value is 1 − s/(2d) = 0.975 at M = 800 by construction, reported beside).
fn still_tank_run(name: &str, params: ProjectionParams) -> bool {
    still_tank_run_on(still_tank(800), name, params)
}

/// [`still_tank_run`] on a given tank.
fn still_tank_run_on(case: StillWater, name: &str, params: ProjectionParams) -> bool {
    let setup = case.setup().unwrap();
    let t_end = 2.0 / setup.physics.t_ref();
    let s = setup.s;
    let d = case.params.depth;
    let mut m = make(name, params);
    let (sys, out) = run_case(&setup, &mut m, 0.002, t_end, 25, 2);
    let metrics = case.metrics(&out.series);
    let get = |k: &str| metrics.iter().find(|x| x.0 == k).unwrap().1;
    let disp = get("max_displacement_over_s");
    let pw = out.series.column(StillWater::P_WALL).unwrap();
    let tail = &pw[pw.len() * 3 / 4..];
    let p_wall = tail.iter().sum::<f64>() / tail.len() as f64;
    let discrete = p_wall / (1.0 - 0.5 * s / d);
    let outside_top = (0..sys.particles.len())
        .filter(|&i| sys.particles.free_surface[i] && sys.particles.pos[i][1] < d - 1.5 * s)
        .count();
    let flagged = sys.particles.free_surface.iter().filter(|&&f| f).count();
    eprintln!(
        "still tank {name}: {} steps, error {:?}, max displacement {disp:.4} s, p_wall/ρgd {p_wall:.4}, \
         p_wall/ρg(d − s/2) {discrete:.4}, flagged {flagged} (below the top row: {outside_top}), \
         solver iterations {}",
        out.steps, out.error, out.totals.solver_iterations
    );
    out.error.is_none() && disp < 0.1 && (discrete - 1.0).abs() < 0.02 && outside_top == 0
}

/// The combination that keeps the tank at rest: CISPH2 (exact for linear p, §14.3) with Ma's gradient in
/// the correction (exact for linear p too), every wet wall on a Neumann row (`wall_surface: none`) and an
/// exact solve. The paper's symmetric gradient lets the tank move (next test).
#[test]
fn still_tank_stays_at_rest_cisph2_ma_gradient() {
    let params: ProjectionParams = serde_yaml::from_str(
        "{alpha: 0.0, pressure_gradient: ma2007, wall_surface: none, solver: sparse_lu}",
    )
    .unwrap();
    assert!(still_tank_run("cisph2", params));
}

/// The contact line of the still tank after one step (CISPH2, α = 0, sparse LU, the default
/// `wall_surface: density`): the wet wall particles above the water (ρ*/ρ0 ≤ 0.9) take p = 0, which no
/// linear pressure gives, and every row and gradient sum that reaches them reads it (`surface_walls: zero`):
/// the hydrostatic state is not a solution and the fluid next to the walls moves at once. With
/// `surface_walls: absent` no row, stencil or gradient reads them, and with a gradient exact for linear p
/// (`ma2007`, `corrected`) the still tank is a fixed point of the step to round-off. The bound 1e-9 m/s is
/// round-off of an LU solve (measured ~1e-13); the `zero` speeds are printed beside.
#[test]
fn still_tank_first_step_exact_with_surface_walls_absent() {
    let case = still_tank(800);
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let max_speed = |yaml: &str| {
        let mut sys = setup.system(1);
        let params: ProjectionParams = serde_yaml::from_str(yaml).unwrap();
        let mut m = make("cisph2", params);
        m.prepare(&mut sys).unwrap();
        sys.step = 1;
        m.step(&mut sys, dt).unwrap();
        let p = &sys.particles;
        (0..p.len())
            .filter(|&i| p.kind[i] == isphr::core::particles::Kind::Fluid)
            .map(|i| p.vel[i][0].hypot(p.vel[i][1]))
            .fold(0.0, f64::max)
    };
    for gradient in ["ma2007", "corrected"] {
        let base = format!("alpha: 0.0, solver: sparse_lu, pressure_gradient: {gradient}");
        let zero = max_speed(&format!("{{{base}}}"));
        let absent = max_speed(&format!("{{{base}, surface_walls: absent}}"));
        // the particle-scale gradient term is zero for linear p: the fixed point stays one
        let stabilised =
            max_speed(&format!("{{{base}, surface_walls: absent, gradient_stabilisation: 1.0}}"));
        eprintln!(
            "still tank, one step, CISPH2 {gradient}: max |u| {zero:.3e} (zero), {absent:.3e} (absent), \
             {stabilised:.3e} (absent, gradient_stabilisation 1) m/s"
        );
        assert!(absent < 1e-9, "{gradient}: {absent} m/s");
        assert!(stabilised < 1e-9, "{gradient}, gradient_stabilisation: {stabilised} m/s");
        assert!(zero > 1e3 * absent, "{gradient}: zero {zero}, absent {absent}");
    }
}

/// The step's own growth factor on small velocities (`core::step_modes`: power iteration, particles
/// frozen, no body force), CISPH2 with the corrected gradient on the M = 288 still tank. An exact projection
/// has eigenvalues in [0, 1] (1: the divergence-free fields). With the corrected gradient, which is exact
/// for linear p but not the adjoint of the divergence (4b) where the support is cut, a mode at the surface
/// grows by over 1 % per step, the same at every Δt (here 1.0162 after 600 iterations, largest beside a side
/// wall in the top row; with lattice walls it is in the row under the surface, vertical velocities
/// alternating from particle to particle; docs/experiments.md). The
/// term 2β (p_i − p̄_i) Σ_j V_j ∇_iW_ij of `gradient_stabilisation` restores the adjoint pair on such modes:
/// with β = 1 the largest factor is 1 to 1e-4 (measured 0.99996, approaching 1 from below as the
/// iteration settles on the divergence-free fields).
#[test]
fn step_growth_factor_of_the_still_tank_with_and_without_the_gradient_term() {
    use isphr::core::step_modes::StepModes;
    let case = still_tank(288);
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let factor = |beta: f64| {
        let mut sys = setup.system(1);
        let params: ProjectionParams = serde_yaml::from_str(&format!(
            "{{alpha: 0.0, pressure_gradient: corrected, wall_surface: none, gradient_stabilisation: {beta}}}"
        ))
        .unwrap();
        let mut m = make("cisph2", params);
        m.prepare(&mut sys).unwrap();
        let mut modes = StepModes::new(&mut sys, 7, 1e-9);
        let mut last = None;
        for _ in 0..600 {
            last = Some(modes.iterate(&mut m, &mut sys, dt).unwrap());
        }
        let f = last.unwrap();
        let x = modes.positions()[f.largest];
        eprintln!("β = {beta}: factor {:.6}, largest |u+| at ({:.4}, {:.4})", f.factor, x[0], x[1]);
        (f, x)
    };
    let (bare, at) = factor(0.0);
    assert!(bare.factor > 1.01 && bare.same_sign, "{bare:?}");
    // at the surface: in the top two rows (here the top row beside a side wall)
    let (s, d) = (setup.s, case.params.depth);
    assert!(at[1] > d - 2.0 * s, "mode at {at:?}");
    let (stabilised, _) = factor(1.0);
    assert!(stabilised.factor <= 1.0 + 1e-4, "{stabilised:?}");
}

/// With the gradient term CISPH2 holds the still tank for 2 s with the corrected gradient and the water
/// level wall rules of the sloshing runs (without it the mode above throws a particle up the wall near step
/// 1800; with it max |u| stays at round-off, 3.7e-13 m/s at 2 s).
#[test]
fn still_tank_stays_at_rest_cisph2_corrected_with_the_gradient_term() {
    let params: ProjectionParams = serde_yaml::from_str(
        "{alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, \
         fs_wall_directions: neumann, gradient_stabilisation: 1.0}",
    )
    .unwrap();
    assert!(still_tank_run("cisph2", params));
}

/// The defaults (α = 0 as in the experiments). Ignored because it fails (run with `cargo test --release
/// --test projection -- --ignored`): with the symmetric gradient of (4a) the spurious surface force of
/// §15 Q4 sets the tank moving for every method, and ISPH and CISPH1, whose Laplacians are not exact for
/// linear p at the surface and walls, move with every gradient form. With the paper's α = 0.1 as one
/// equation every method diverges within 50–1400 steps (the kernel-sum ρ* of the layers below the surface
/// is 6–30 % short of ρ0, and with `initial_sum` a √α growth remains); with `alpha_ref: initial_sum` and
/// `density_correction: position` they still move (ISPH 20.8 s, CISPH1 22.4 s, CISPH2 21.0 s of largest
/// displacement over 2 s with the other defaults; docs/experiments.md). With the water-level wall rules and
/// the gradient term, over both wall layouts and the dummy rows, ISPH moves 3.5–8.1 s and CISPH1 0.21 s at
/// best, steadily in time (`experiments/still_tank_isph_cisph1.yaml`; docs/experiments.md, "ISPH and
/// CISPH1 on the still tank: every option").
#[test]
#[ignore = "fails: the still tank moves with the default gradient (sph_difference: ISPH leaves at step 1018, CISPH1 1880, CISPH2 1353) as with sph_symmetric (issue 5)"]
fn still_tank_stays_at_rest() {
    let failures: Vec<&str> = METHODS
        .into_iter()
        .filter(|name| !still_tank_run(name, ProjectionParams { alpha: 0.0, ..Default::default() }))
        .collect();
    assert!(failures.is_empty(), "failed: {failures:?}");
}

/// §9 on the still tank: after the first step only the top row is flagged. The reconstructed rules lose
/// the top-left corner particle when the side walls rise above the surface (free_surface.rs notes), so the
/// count is nx − 1 of the nx top-row particles; with the walls above the water left out of the census
/// (`wall_surface: above_fluid`, `fs_wall_directions: neumann`) it is all nx.
#[test]
fn free_surface_still_tank_flags_only_the_top_row() {
    let case = still_tank(800);
    let setup = case.setup().unwrap();
    let s = setup.s;
    let nx = (case.params.width / s).round() as usize;
    let census = "wall_surface: above_fluid, fs_wall_directions: neumann";
    for (mode, extra) in [("zheng2012", ""), ("density_only", ""), ("zheng2012", census)] {
        let params: ProjectionParams =
            serde_yaml::from_str(&format!("{{fs_mode: {mode}, alpha: 0.0, {extra}}}"))
                .expect("parameters parse");
        let mut m = Projection::cisph2(params);
        let (sys, out) = run_case(&setup, &mut m, 0.002, 0.2, 10, 2);
        assert!(out.error.is_none());
        let p = &sys.particles;
        let top = case.params.depth - 0.5 * s;
        let in_top =
            (0..p.len()).filter(|&i| p.free_surface[i] && (p.pos[i][1] - top).abs() < 0.5 * s).count();
        let other =
            (0..p.len()).filter(|&i| p.free_surface[i] && (p.pos[i][1] - top).abs() >= 0.5 * s).count();
        eprintln!(
            "still tank free surface {mode} {extra}: {in_top} of {nx} top-row particles flagged, {other} elsewhere"
        );
        assert_eq!(other, 0, "{mode}: particles below the top row flagged");
        assert!(in_top >= nx - 2, "{mode}: top row lost");
        if !extra.is_empty() {
            assert_eq!(in_top, nx, "{extra}: a top-row particle next to a wall is not flagged");
        }
    }
}

/// Dam break B (§12.2) at M = 7200, first 6 steps of dt~ = 0.002 from rest with α = 0 and the other
/// defaults: the fluid within 3s of the bottom-left corner rests on two walls, so its speed must stay well
/// below the free-fall speed g·t_6 (0.038 m/s). With the symmetric gradient (4a) the `on_wall` rows give
/// the near-wall particles 5–7 g at step 1 (the term 2 p_i Σ V_j ∇W_ij/ρ0 of a pressure p_i ~ ρgH over a
/// layout whose kernel gradient sum is not zero near the walls); the corner-diagonal particle (1.5s, 1.5s)
/// then reached 1.33 m/s (ISPH; 0.19 at M = 3200) and ISPH left the tank there at step 16. The bound,
/// g·t_6/4, is 9× the value measured with the difference form and 1/140 of the faulty one.
#[test]
fn dam_break_corner_stays_quiet_from_rest() {
    use isphr::core::particles::Kind;
    let case = DamBreak {
        params: DamBreakParams { particles: 7200, wall_offset: WallOffset::OnWall, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let steps = 6;
    let free_fall = setup.physics.g * dt * steps as f64;
    for name in ["isph", "cisph2"] {
        let mut sys = setup.system(2);
        let mut m = make(name, ProjectionParams { alpha: 0.0, ..Default::default() });
        m.prepare(&mut sys).unwrap();
        let s = sys.s;
        let near: Vec<usize> = (0..sys.particles.len())
            .filter(|&i| {
                let [x, y] = sys.particles.pos[i];
                sys.particles.kind[i] == Kind::Fluid && x < 3.0 * s && y < 3.0 * s
            })
            .collect();
        assert_eq!(near.len(), 9);
        for k in 1..=steps {
            sys.step = k;
            m.step(&mut sys, dt).unwrap();
            sys.t = k as f64 * dt;
        }
        let umax =
            near.iter().map(|&i| sys.particles.vel[i][0].hypot(sys.particles.vel[i][1])).fold(0.0, f64::max);
        eprintln!("{name} M = 7200: max |u| within 3s of the corner after {steps} steps {umax:.2e} m/s (g·t = {free_fall:.3})");
        assert!(umax < 0.25 * free_fall, "{name}: {umax} m/s near the corner, free fall {free_fall}");
    }
}

/// Dam break A (§12.1) to t~ = 1.3, M = 800, against Martin & Moyce over 0.5 ≤ T ≤ 2.5, with α = 0 and
/// the other defaults (the runs reach t~ = 3 too: experiments/dam_break_a.yaml).
#[test]
fn dam_break_front_per_method() {
    // measured on this code; the runs are deterministic, ±0.01 absorbs only summation-order changes.
    // With `pressure_gradient: sph_symmetric` (the default before 2026-12-13) they were 0.0960, 0.0905,
    // 0.0901: that form's spurious wall force (see `dam_break_corner_stays_quiet_from_rest`) slowed the
    // front; the difference form's front runs ahead of Martin & Moyce (x/L 2.73 against 2.56 at t~ = 1)
    let measured: [(&str, f64); 3] = [("isph", 0.1670), ("cisph1", 0.1644), ("cisph2", 0.1648)];
    for (name, want) in measured {
        let case = DamBreak {
            params: DamBreakParams { particles: 800, wall_offset: WallOffset::OnWall, ..Default::default() },
        };
        let setup = case.setup().unwrap();
        // α = 0: the paper's α = 0.1 diverges in this reconstruction (see `still_tank_stays_at_rest`)
        let mut m = make(name, ProjectionParams { alpha: 0.0, ..Default::default() });
        let (_, out) = run_case(&setup, &mut m, 0.002, 1.3, 5, 2);
        let metrics = case.metrics(&out.series);
        let err = metrics.iter().find(|x| x.0 == "front_error_martin_moyce").unwrap().1;
        eprintln!(
            "dam break {name} M = 800: front error {err:.4}, {} steps, error {:?}, wall {:.2} s (solve {:.2} s)",
            out.steps, out.error, out.totals.wall, out.totals.solve
        );
        assert!(out.error.is_none(), "{name}: {:?}", out.error);
        if want.is_finite() {
            assert!((err - want).abs() < 0.01, "{name}: front error {err}, measured before {want}");
        }
    }
}

/// `density_correction: position` splits the solution of (19) into the part the divergence and wall terms
/// drive and the part the α source drives (a second solve with the same matrix). On a disturbed still tank
/// (every fluid particle moved by up to 0.1 s, so ρ* differs from its t = 0 value): the stored velocity
/// after one step equals that of the α = 0 step (the α part moves the particles only), the positions differ
/// from the α = 0 step by Δt²∇p_α/(2ρ0), and the total pressure equals that of the one-equation reading
/// (`velocity`). All three are exact up to the solve's round-off (sparse LU). The wall clamp is off, so
/// that the positions alone decide nothing.
#[test]
fn density_correction_position_splits_the_alpha_part() {
    use isphr::core::particles::Kind;
    let case = still_tank(288);
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let s = setup.s;
    let run = |yaml: &str| {
        let mut sys = setup.system(2);
        let params: ProjectionParams = serde_yaml::from_str(yaml).unwrap();
        let mut m = Projection::cisph2(params);
        m.prepare(&mut sys).unwrap();
        // a deterministic disturbance, after `prepare` took the t = 0 summation densities
        for i in 0..sys.particles.len() {
            if sys.particles.kind[i] == Kind::Fluid {
                let a = (i as f64 * 0.618_034).fract() - 0.5;
                let b = (i as f64 * 0.414_214).fract() - 0.5;
                sys.particles.pos[i][0] += 0.2 * s * a;
                sys.particles.pos[i][1] += 0.2 * s * b;
            }
        }
        m.step(&mut sys, dt).unwrap();
        sys
    };
    let base =
        "solver: sparse_lu, wall_surface: none, velocity_wall_condition: false, alpha_ref: initial_sum";
    let zero = run(&format!("{{alpha: 0.0, {base}}}"));
    let split = run(&format!("{{alpha: 0.1, density_correction: position, {base}}}"));
    let joint = run(&format!("{{alpha: 0.1, density_correction: velocity, {base}}}"));
    let fluid: Vec<usize> =
        (0..zero.particles.len()).filter(|&i| zero.particles.kind[i] == Kind::Fluid).collect();
    let max_over = |f: &dyn Fn(usize) -> f64| fluid.iter().map(|&i| f(i)).fold(0.0, f64::max);
    let (pz, ps, pj) = (&zero.particles, &split.particles, &joint.particles);
    let du_split = max_over(&|i| (ps.vel[i][0] - pz.vel[i][0]).hypot(ps.vel[i][1] - pz.vel[i][1]));
    let du_joint = max_over(&|i| (pj.vel[i][0] - pz.vel[i][0]).hypot(pj.vel[i][1] - pz.vel[i][1]));
    let u_scale = max_over(&|i| pz.vel[i][0].hypot(pz.vel[i][1]));
    let dx_split = max_over(&|i| (ps.pos[i][0] - pz.pos[i][0]).hypot(ps.pos[i][1] - pz.pos[i][1]));
    // r^{n+1} of the one-equation reading is r^n + Δt(u^n + u^{n+1})/2 with the same total pressure, so it
    // equals the split's r^{n+1}
    let dx_joint_split = max_over(&|i| (pj.pos[i][0] - ps.pos[i][0]).hypot(pj.pos[i][1] - ps.pos[i][1]));
    let p_scale = max_over(&|i| pj.p[i].abs());
    let dp = max_over(&|i| (pj.p[i] - ps.p[i]).abs());
    eprintln!(
        "split: |Δu| vs α = 0 {du_split:.3e} (one equation: {du_joint:.3e}; |u| up to {u_scale:.3e} m/s), \
         |Δr| vs α = 0 {:.3e} s, |Δr| vs one equation {dx_joint_split:.3e} m, |Δp| {dp:.3e} of {p_scale:.3e} Pa",
        dx_split / s
    );
    assert!(du_joint > 1e-3 * u_scale, "the disturbance gives the α term something to do");
    assert!(du_split < 1e-9 * du_joint.max(u_scale), "stored velocity is the α = 0 one");
    assert!(dx_split > 1e-6 * s, "the α part moves the particles");
    assert!(dx_joint_split < 1e-12, "same r^{{n+1}} as the one-equation reading");
    assert!(dp < 1e-9 * p_scale, "same total pressure");

    // sign of the α term against the code's Laplacian (rows ≈ +∇², negative diagonal): with ρ0 as the
    // reference, ∇²p_α = −α(ρ* − ρ0)/Δt² and p_α = 0 on the surface give Σ V (ρ* − ρ0) p_α =
    // (Δt²/α) Σ V |∇p_α|² > 0 (Green's identity): compressed particles get p_α > 0. p_α is the difference of
    // the α = 0.1 and α = 0 solutions on the same r*.
    let base0 = "solver: sparse_lu, wall_surface: none, velocity_wall_condition: false, alpha_ref: rho0";
    let zero0 = run(&format!("{{alpha: 0.0, {base0}}}"));
    let with0 = run(&format!("{{alpha: 0.1, {base0}}}"));
    let (pz, pw) = (&zero0.particles, &with0.particles);
    let inner: Vec<usize> = fluid.iter().copied().filter(|&i| !pz.free_surface[i]).collect();
    let rho0 = case.params.rho0;
    let work: f64 = inner.iter().map(|&i| (pz.rho[i] - rho0) * (pw.p[i] - pz.p[i])).sum();
    let norm = (inner.iter().map(|&i| (pz.rho[i] - rho0).powi(2)).sum::<f64>()
        * inner.iter().map(|&i| (pw.p[i] - pz.p[i]).powi(2)).sum::<f64>())
    .sqrt();
    eprintln!("Σ (ρ* − ρ0) p_α over {} inner particles: correlation {:.3}", inner.len(), work / norm);
    assert!(work > 0.0, "compressed particles must get a positive α pressure");
}

/// The paper's α = 0.1 on the still tank for 0.5 s (1108 steps), each particle's t = 0 summation density as
/// the reference (`alpha_ref: initial_sum`); CISPH2 with Ma's gradient, every wet wall on a Neumann row,
/// sparse LU, walls on the fluid's lattice (`wall_offset: lattice`, so the kernel sums next to the walls are
/// those of the interior). The one-equation reading (`velocity`) grows exponentially (at a rate ∝ √α, the
/// position mode of the α = 0 scheme coupled to the velocity); with `density_correction: position` the
/// largest speed stays at the level the α term's first steps set (measured 3.6e-8 m/s at M = 800). Not
/// held to 2 s: from about step 1500 a zig-zag mode in the first inner row under the surface row grows at
/// the α = 0 scheme's own rate (×10 per 369 steps, measured with α = 0 too, where it starts from
/// round-off and reaches only 1.2e-5 m/s by 2 s), docs/experiments.md.
#[test]
fn still_tank_alpha_position_split_removes_the_alpha_growth() {
    use isphr::core::particles::Kind;
    let speed = |correction: &str| {
        let params: ProjectionParams = serde_yaml::from_str(&format!(
            "{{alpha: 0.1, alpha_ref: initial_sum, density_correction: {correction}, \
             pressure_gradient: ma2007, wall_surface: none, solver: sparse_lu}}"
        ))
        .unwrap();
        let mut case = still_tank(288);
        case.params.wall_offset = WallOffset::Lattice;
        let setup = case.setup().unwrap();
        let mut m = make("cisph2", params);
        let t_end = 0.5 / setup.physics.t_ref();
        let (sys, out) = run_case(&setup, &mut m, 0.002, t_end, 50, 2);
        let p = &sys.particles;
        let u = (0..p.len())
            .filter(|&i| p.kind[i] == Kind::Fluid)
            .map(|i| p.vel[i][0].hypot(p.vel[i][1]))
            .fold(0.0, f64::max);
        eprintln!(
            "still tank α = 0.1 {correction}: {} steps, error {:?}, max |u| {u:.3e} m/s",
            out.steps, out.error
        );
        if out.error.is_some() {
            f64::INFINITY
        } else {
            u
        }
    };
    let split = speed("position");
    let joint = speed("velocity");
    // 1e-6 m/s is 1e-4 of the smallest speed the probes resolve (0.1 s in 2 s); the one-equation reading
    // is reported beside and must be the larger by two orders for the split to be what holds the tank
    assert!(split < 1e-6, "split: max |u| {split} m/s");
    assert!(joint > 100.0 * split, "one equation {joint} vs split {split}");
}

/// Dam break A (§12.1) to t~ = 1.3, M = 800, with the paper's α = 0.1 (`alpha_ref: initial_sum`,
/// `density_correction: position`, the other keys at their defaults). CISPH2 completes (with the former
/// `sph_symmetric` default and to t~ = 3, front error 0.111 against 0.090 with α = 0); the paper's literal reading (`alpha_ref: rho0`,
/// `velocity`) diverges at step 23, `off_near_fs` with `velocity` at step 13 (docs/experiments.md).
#[test]
fn dam_break_front_alpha_position_split() {
    // measured on this code (deterministic; ±0.01 absorbs summation-order changes only); 0.1114 with
    // `sph_symmetric`, the default before 2026-12-13
    let measured: [(&str, f64); 1] = [("cisph2", 0.1661)];
    for (name, want) in measured {
        let case = DamBreak {
            params: DamBreakParams { particles: 800, wall_offset: WallOffset::OnWall, ..Default::default() },
        };
        let setup = case.setup().unwrap();
        let params: ProjectionParams =
            serde_yaml::from_str("{alpha: 0.1, alpha_ref: initial_sum, density_correction: position}")
                .unwrap();
        let mut m = make(name, params);
        let (_, out) = run_case(&setup, &mut m, 0.002, 1.3, 5, 2);
        let metrics = case.metrics(&out.series);
        let err = metrics.iter().find(|x| x.0 == "front_error_martin_moyce").unwrap().1;
        eprintln!(
            "dam break {name} M = 800, α = 0.1 split: front error {err:.4}, {} steps, error {:?}, wall {:.2} s",
            out.steps, out.error, out.totals.wall
        );
        assert!(out.error.is_none(), "{name}: {:?}", out.error);
        if want.is_finite() {
            assert!((err - want).abs() < 0.01, "{name}: front error {err}, measured before {want}");
        }
    }
}

/// Dam break B (closed 2H × 2H tank) at M = 1800 to t~ = 4 with ISPH, α = 0: with particle shifting
/// (`shifting: lind2012`) the mean kernel-sum density ρ*/ρ0 of the inner (not free-surface) fluid stays
/// near 1 through the impact and the breaking; without it the fluid compresses steadily after the impact
/// (largest mean 1.13, against 1.03 with shifting). Checked every 25 steps. At M = 7200
/// the unshifted run leaves the tank at step 904 (docs/experiments.md), too long for a test.
// measured 1.0274 with shifting, 1.1295 without (2026-12-13); the bounds sit between them, each with room
// for summation-order changes, so the test checks the difference shifting makes, not a digit
const BOUND_SHIFTED: f64 = 1.05;
const BOUND_UNSHIFTED: f64 = 1.08;

#[test]
fn dam_break_b_shifting_keeps_the_fluid_from_compressing() {
    use isphr::core::particles::Kind;
    use isphr::methods::projection::Shifting;
    let case = DamBreak {
        params: DamBreakParams { particles: 1800, top_wall: true, tank_height: 2.0, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let mut worst = Vec::new();
    for shifting in [Shifting::Lind2012, Shifting::None] {
        let mut sys = setup.system(2);
        let mut m = make("isph", ProjectionParams { alpha: 0.0, shifting, ..Default::default() });
        m.prepare(&mut sys).unwrap();
        let mut max_mean: f64 = 0.0;
        for k in 1..=2000u64 {
            sys.step = k;
            m.step(&mut sys, dt).unwrap();
            sys.t = k as f64 * dt;
            sys.check(false).unwrap();
            if k % 25 == 0 {
                let p = &sys.particles;
                let inner: Vec<f64> = (0..p.len())
                    .filter(|&i| p.kind[i] == Kind::Fluid && !p.free_surface[i])
                    .map(|i| p.rho[i] / 1000.0)
                    .collect();
                max_mean = max_mean.max(inner.iter().sum::<f64>() / inner.len() as f64);
            }
        }
        eprintln!("dam break B M = 1800 ISPH {shifting:?}: largest mean inner ρ*/ρ0 {max_mean:.4}");
        worst.push(max_mean);
    }
    assert!(worst[0] < BOUND_SHIFTED, "with shifting: {}", worst[0]);
    assert!(worst[1] > BOUND_UNSHIFTED, "without shifting: {}", worst[1]);
}

/// The single solve of `hydrostatic_single_solve` with the dummy particles in the rows (`dummy_rows:
/// extrapolated`: p_d from the nearest wall unknown as §8.3 extrapolates it after the solve), on both wall
/// layouts. The full support removes the part of ISPH's and CISPH1's error that the truncation at the walls
/// makes; what is left comes from the truncation at the free surface, which no wall rule reaches. CISPH2
/// stays exact (its rows are exact for linear p on any support). Measured (ρgd): ISPH 0.281 → 0.0274 and
/// CISPH1 0.0918 → 0.00685 with `lattice` walls; with `on_wall` CISPH1 0.214 → 0.0306 but ISPH 0.270 →
/// 0.376, the s/2 gap between the wall row and the first fluid row being a layout its Laplacian is not
/// exact on either. The bound: at least 8× smaller on the uniform lattice.
#[test]
fn hydrostatic_single_solve_with_dummies_in_the_rows() {
    let solve = |name: &str, offset: WallOffset, dummies: &str| {
        let case = StillWater {
            params: StillWaterParams {
                particles: 800,
                h_over_s: 1.8,
                wall_offset: offset,
                ..Default::default()
            },
        };
        let setup = case.setup().unwrap();
        let mut sys = setup.system(1);
        let params: ProjectionParams = serde_yaml::from_str(&format!(
            "{{alpha: 0.0, solver: sparse_lu, wall_surface: none, dummy_rows: {dummies}}}"
        ))
        .unwrap();
        let mut m = make(name, params);
        m.prepare(&mut sys).unwrap();
        m.predict_and_solve(&mut sys, 0.002 * setup.physics.t_ref()).unwrap();
        hydrostatic_max_error(&sys, case.params.rho0, case.params.g, case.params.depth)
    };
    for offset in [WallOffset::OnWall, WallOffset::Lattice] {
        for name in METHODS {
            let (none, with) = (solve(name, offset, "none"), solve(name, offset, "extrapolated"));
            eprintln!("hydrostatic single solve {name} {offset:?}: {none:.3e} (dummy_rows none), {with:.3e} (extrapolated)");
            match (name, offset) {
                ("cisph2", _) => assert!(none < 1e-8 && with < 1e-8, "{name} {offset:?}: {none} {with}"),
                (_, WallOffset::Lattice) => assert!(with < none / 8.0, "{name}: {none} → {with}"),
                _ => {}
            }
        }
    }
}

/// One CISPH2 predict-and-solve on the M = 800 still tank by sparse LU with the method keys `keys` (YAML,
/// α = 0 and the solver added): the wall particles with an unknown, the largest |p − ρg(y_s − y)| / ρgd
/// over the unknowns and the surface row (y_s the surface row's height), the system after the step and
/// the free-surface flags before it.
fn still_tank_wall_rows(keys: &str) -> (Vec<usize>, f64, isphr::core::system::System, Vec<bool>) {
    still_tank_wall_rows_on(still_tank(800), keys)
}

/// [`still_tank_wall_rows`] on the still tank `case`.
fn still_tank_wall_rows_on(
    case: StillWater,
    keys: &str,
) -> (Vec<usize>, f64, isphr::core::system::System, Vec<bool>) {
    use isphr::core::particles::Kind;
    let setup = case.setup().unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let (rho0, g, d) = (case.params.rho0, case.params.g, case.params.depth);
    let mut sys = setup.system(1);
    let params: ProjectionParams =
        serde_yaml::from_str(&format!("{{alpha: 0.0, solver: sparse_lu, {keys}}}")).unwrap();
    let mut m = make("cisph2", params);
    m.prepare(&mut sys).unwrap();
    let flags_before = sys.particles.free_surface.clone();
    m.predict_and_solve(&mut sys, dt).unwrap();
    let unknowns: Vec<usize> = m.last_system().3.iter().map(|&i| i as usize).collect();
    let p = &sys.particles;
    let walls: Vec<usize> = unknowns.iter().copied().filter(|&i| p.kind[i] == Kind::Wall).collect();
    let ys = (0..p.len()).filter(|&i| p.free_surface[i]).map(|i| p.pos[i][1]).fold(f64::MIN, f64::max);
    let err = unknowns
        .iter()
        .copied()
        .chain((0..p.len()).filter(|&i| p.free_surface[i]))
        .map(|i| (p.p[i] - rho0 * g * (ys - p.pos[i][1])).abs() / (rho0 * g * d))
        .fold(0.0, f64::max);
    (walls, err, sys, flags_before)
}

/// `spray_walls_zero`: a wet wall particle whose fluid neighbours were all free-surface particles at the
/// last step takes p = 0 instead of a Neumann row. In the still tank with every wet wall in the rows
/// (`wall_surface: none`, `surface_walls: absent`), those are side-wall particles above the water that see
/// only the surface row. The rule must take exactly those out of the unknowns and leave the hydrostatic
/// solution (§14.3, CISPH2, LU) exact on the fluid and on the walls that keep their rows: under `absent`
/// no row reads a wall at p = 0.
#[test]
fn spray_walls_take_p_zero_and_keep_the_still_tank_exact() {
    use isphr::core::particles::Kind;
    let keys = |spray: bool| format!("wall_surface: none, surface_walls: absent, spray_walls_zero: {spray}");
    let (with_rows, err_rows, sys, flags) = still_tank_wall_rows(&keys(false));
    let (with_rule, err_rule, _, _) = still_tank_wall_rows(&keys(true));
    let p = &sys.particles;
    // the walls the rule is about: wet, every fluid neighbour flagged at the surface before the step
    let spray: Vec<usize> = with_rows
        .iter()
        .copied()
        .filter(|&w| sys.nbrs.of(w).iter().all(|&j| p.kind[j as usize] != Kind::Fluid || flags[j as usize]))
        .collect();
    eprintln!(
        "spray walls: {} wall unknowns without the rule, {} with it ({:?} see only surface particles); \
         hydrostatic error {err_rows:.3e} / {err_rule:.3e}",
        with_rows.len(),
        with_rule.len(),
        spray
    );
    assert!(!spray.is_empty(), "the still tank has side-wall particles that see only the surface row");
    let kept: Vec<usize> = with_rows.iter().copied().filter(|w| !spray.contains(w)).collect();
    assert_eq!(with_rule, kept, "the rule removes exactly the walls that see only surface particles");
    // both solves are exact to LU round-off (§14.3's 1e-8 bound, as in hydrostatic_single_solve)
    assert!(err_rows < 1e-8 && err_rule < 1e-8, "{err_rows} {err_rule}");
}

/// `wall_min_normal_moment`: a wet wall whose Ma stencil is nearly all along the wall (S_nn / S_tt below
/// the bound) takes p = 0 instead of a Neumann row. In the still tank with the water-level wall rules of
/// the sloshing cases (`wall_surface: above_fluid`, `surface_walls: absent`) at 0.1 it must leave every
/// wall row of the wetted walls in place, and the hydrostatic solution (§14.3, CISPH2, LU) exact.
#[test]
fn wall_min_normal_moment_keeps_the_still_tank_exact() {
    let keys = |bound: f64| {
        format!("wall_surface: above_fluid, surface_walls: absent, wall_min_normal_moment: {bound}")
    };
    let (walls_0, err_0, _, _) = still_tank_wall_rows(&keys(0.0));
    let (walls_1, err_1, _, _) = still_tank_wall_rows(&keys(0.1));
    eprintln!(
        "wall unknowns {} / {}, hydrostatic error {err_0:.3e} / {err_1:.3e} without / with 0.1",
        walls_0.len(),
        walls_1.len()
    );
    assert_eq!(walls_0, walls_1);
    assert!(err_1 < 1e-8, "{err_1}");
}

/// `wall_surface: above_fluid_below_roof`: a roof that the fluid touches keeps its Neumann rows, where
/// `above_fluid` puts every roof particle at p = 0 (no fluid lies above a roof). The still tank closed by a
/// roof 1.5 s above the top row (so the roof is wet), the top row held at the surface (`fs_mode: static`,
/// else the closed tank has no p = 0 anywhere), CISPH2 by LU. Under the new rule exactly the wet roof
/// particles gain a row, the side walls above the water stay at p = 0 as under `above_fluid`, and the
/// hydrostatic solution stays exact (§14.3: the roof's Neumann rows are exact for linear p).
#[test]
fn roof_walls_keep_their_rows_below_the_roof_rule() {
    use isphr::core::particles::Kind;
    let case = || {
        let mut c = still_tank(800);
        let s = (c.params.width * c.params.depth / 800.0).sqrt();
        c.params.top_wall = true;
        c.params.tank_height = c.params.depth + s;
        c
    };
    let keys = |rule: &str| format!("wall_surface: {rule}, surface_walls: absent, fs_mode: static");
    let (walls_a, err_a, sys, _) = still_tank_wall_rows_on(case(), &keys("above_fluid"));
    let (walls_r, err_r, _, _) = still_tank_wall_rows_on(case(), &keys("above_fluid_below_roof"));
    let p = &sys.particles;
    let roof_y = p
        .pos
        .iter()
        .zip(&p.kind)
        .filter(|(_, &k)| k == Kind::Wall)
        .map(|(x, _)| x[1])
        .fold(f64::MIN, f64::max);
    let is_roof = |w: usize| (p.pos[w][1] - roof_y).abs() < 1e-12;
    let wet_roof: Vec<usize> = (0..p.len())
        .filter(|&w| p.kind[w] == Kind::Wall && is_roof(w))
        .filter(|&w| sys.nbrs.of(w).iter().any(|&j| p.kind[j as usize] == Kind::Fluid))
        .collect();
    eprintln!(
        "wall unknowns above_fluid {} (roof {}), below_roof {} (roof {}); wet roof particles {}; hydrostatic \
         error {err_a:.3e} / {err_r:.3e}",
        walls_a.len(),
        walls_a.iter().filter(|&&w| is_roof(w)).count(),
        walls_r.len(),
        walls_r.iter().filter(|&&w| is_roof(w)).count(),
        wet_roof.len()
    );
    assert!(wet_roof.len() > 10, "the roof is wet along its length");
    assert!(walls_a.iter().all(|&w| !is_roof(w)), "above_fluid: no roof particle has a row");
    let mut expected: Vec<usize> = walls_a.iter().copied().chain(wet_roof.iter().copied()).collect();
    expected.sort_unstable();
    let mut got = walls_r.clone();
    got.sort_unstable();
    assert_eq!(got, expected, "below_roof: the rows of above_fluid and every wet roof particle");
    assert!(err_a < 1e-8 && err_r < 1e-8, "{err_a} {err_r}");
}
