//! The time loop allocates nothing once warm (issue 2; the projection methods and ISPH_R, issues 5 and 6):
//! a counting global allocator, in its own test binary so that it sees only these tests, which take one
//! lock so that none counts another's allocations.

use std::alloc::{GlobalAlloc, Layout, System as SysAlloc};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::sloshing::{SloshingSmall, SloshingSmallParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::kernel::CubicSpline;
use isphr::core::method::Method;
use isphr::core::system::System;
use isphr::methods::isph_r::{IsphR, IsphRParams, RankineParams};
use isphr::methods::projection::{
    CoarseCorrectionParam, FsWallDirections, PressureGradient, Projection, ProjectionParams, Shifting,
    SolverChoice, SurfaceWalls, WallSurface,
};
use isphr::methods::wcsph::{Wcsph, WcsphParams};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { SysAlloc.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { SysAlloc.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { SysAlloc.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Held by every test for its whole run: the counter is global.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn wcsph_steps_allocate_nothing_once_warm() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let case = DamBreak {
        params: DamBreakParams { particles: 800, wall_offset: WallOffset::Lattice, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    let kernel = CubicSpline::from_spacing(setup.s, setup.h_over_s);
    let mut sys =
        System::new(setup.particles, kernel, setup.s, setup.physics, setup.body_force, setup.domain, 1);
    let mut method = Wcsph::new(WcsphParams::default());
    method.prepare(&mut sys).unwrap();
    let dt = 0.000313 * setup.physics.t_ref();
    // warm-up: buffers reach their working sizes (the neighbour list grows as the column spreads
    // a little; 20 steps are more than it needs at the start of the collapse)
    for _ in 0..20 {
        method.step(&mut sys, dt).unwrap();
    }
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..100 {
        method.step(&mut sys, dt).unwrap();
        sys.check(true).unwrap();
    }
    let allocations = ALLOCATIONS.load(Ordering::SeqCst) - before;
    assert_eq!(allocations, 0, "{allocations} heap allocations in 100 warm steps");
}

/// Warm projection steps (BiCGSTAB + ILU(0), the default solver) of `method` on the closed-tank dam break
/// allocate nothing. Serial, as the WCSPH test; `steps_on_two_threads_allocate_nothing` runs
/// the parallel loops and the solver's joins.
fn projection_steps_allocate_nothing(method: &mut dyn Method, dt_tilde: f64, warm: usize, steps: usize) {
    let case = DamBreak { params: DamBreakParams { particles: 800, top_wall: true, ..Default::default() } };
    steps_on_case_allocate_nothing(method, &case, dt_tilde, warm, steps);
}

/// The same on any case, on one thread.
fn steps_on_case_allocate_nothing(
    method: &mut dyn Method,
    case: &dyn Case,
    dt_tilde: f64,
    warm: usize,
    steps: usize,
) {
    steps_on_threads_allocate_nothing(method, case, 1, dt_tilde, warm, steps);
}

/// The same on `threads` threads: the steps run inside a rayon pool of that size, as the runner runs a
/// job (`install`), so that the parallel loops and the solver's joins are the ones of a real run. (Called
/// from outside a pool, each parallel loop would inject its job into the pool's global queue, and that
/// queue allocates a block every 63 jobs: a cost of the test's set-up, not of the step.)
fn steps_on_threads_allocate_nothing(
    method: &mut dyn Method,
    case: &dyn Case,
    threads: usize,
    dt_tilde: f64,
    warm: usize,
    steps: usize,
) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = case.setup().unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let mut sys = setup.system(threads);
    method.prepare(&mut sys).unwrap();
    let dt = dt_tilde * setup.physics.t_ref();
    let allocations = pool.install(|| {
        // warm-up: the system and the assembly buffers reach their working sizes (ISPH_R's matrix still
        // grew once at step 28 of 60 with 20 warm steps: 40 are taken)
        for _ in 0..warm {
            method.step(&mut sys, dt).unwrap();
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..steps {
            method.step(&mut sys, dt).unwrap();
            sys.check(method.checks_density()).unwrap();
        }
        ALLOCATIONS.load(Ordering::SeqCst) - before
    });
    assert_eq!(
        allocations,
        0,
        "{} on {threads} threads: {allocations} heap allocations in {steps} warm steps",
        method.name()
    );
}

#[test]
fn steps_on_two_threads_allocate_nothing() {
    // the Table-1 configurations (experiments/table1.yaml) on the closed dam break, on two threads:
    // BiCGSTAB with Jacobi and the coarse correction; and CISPH2 with MILU(0.8) in two blocks, as before
    let case = DamBreak { params: DamBreakParams { particles: 800, top_wall: true, ..Default::default() } };
    let projection = ProjectionParams {
        alpha: 0.0,
        shifting: Shifting::Lind2012,
        solver: SolverChoice::BicgstabJacobi,
        coarse_correction: CoarseCorrectionParam::CoarseFirst,
        ..Default::default()
    };
    steps_on_threads_allocate_nothing(&mut Projection::cisph2(projection), &case, 2, 0.002, 30, 60);
    let milu = ProjectionParams {
        ilu_blocks: 2,
        ilu_modified: 0.8,
        ..ProjectionParams { alpha: 0.0, shifting: Shifting::Lind2012, ..Default::default() }
    };
    steps_on_threads_allocate_nothing(&mut Projection::cisph2(milu), &case, 2, 0.002, 30, 60);
    let params = IsphRParams {
        projection: ProjectionParams { collision_distance: 1.0, ..projection },
        rankine: RankineParams { stabilisation: 2.0, ..Default::default() },
    };
    steps_on_threads_allocate_nothing(&mut IsphR::new(params), &case, 2, 0.008, 40, 40);
    steps_on_threads_allocate_nothing(&mut Wcsph::new(WcsphParams::default()), &case, 2, 0.000313, 20, 100);
}

#[test]
fn cisph2_steps_allocate_nothing_once_warm() {
    let params = ProjectionParams { alpha: 0.0, ..Default::default() };
    projection_steps_allocate_nothing(&mut Projection::cisph2(params), 0.002, 30, 60);
    // with particle shifting, the α split's second solve, ILU(0) in blocks over unknowns numbered by x,
    // and the collision model
    let params = ProjectionParams {
        shifting: Shifting::Lind2012,
        shifting_tensile_r: 0.2,
        ilu_blocks: 2,
        collision_distance: 0.5,
        ..Default::default()
    };
    projection_steps_allocate_nothing(&mut Projection::cisph2(params), 0.002, 30, 60);
    // the small sloshing's configuration with the particle-scale gradient term, on its case, and with
    // the preconditioner kept across steps
    let params = ProjectionParams {
        alpha: 0.0,
        pressure_gradient: PressureGradient::Corrected,
        wall_surface: WallSurface::AboveFluid,
        surface_walls: SurfaceWalls::Absent,
        fs_wall_directions: FsWallDirections::Neumann,
        gradient_stabilisation: 1.0,
        preconditioner_reuse_steps: 10,
        ..Default::default()
    };
    let case = SloshingSmall {
        params: SloshingSmallParams { particles: 288, wall_offset: WallOffset::OnWall, ..Default::default() },
    };
    steps_on_case_allocate_nothing(&mut Projection::cisph2(params), &case, 0.002, 30, 60);
}

#[test]
fn isph_r_steps_allocate_nothing_once_warm() {
    let params = IsphRParams {
        projection: ProjectionParams { alpha: 0.0, ..Default::default() },
        ..Default::default()
    };
    projection_steps_allocate_nothing(&mut IsphR::new(params), 0.008, 40, 40);
    // every inner row swapped for ISPH's (`weak_row_ratio` below every row's ratio): the swap path
    let swapped =
        IsphRParams { rankine: RankineParams { weak_row_ratio: 1e-12, ..params.rankine }, ..params };
    projection_steps_allocate_nothing(&mut IsphR::new(swapped), 0.008, 40, 40);
    // the small sloshing's configuration, on its case (on the closed dam break the `above_fluid` walls
    // change as the water runs up, and the matrix still reaches new sizes after 80 steps)
    let params = IsphRParams {
        projection: ProjectionParams {
            alpha: 0.0,
            pressure_gradient: PressureGradient::Corrected,
            wall_surface: WallSurface::AboveFluid,
            surface_walls: SurfaceWalls::Absent,
            fs_wall_directions: FsWallDirections::Neumann,
            ..Default::default()
        },
        rankine: RankineParams { stabilisation: 2.0, ..Default::default() },
    };
    let case = SloshingSmall {
        params: SloshingSmallParams { particles: 288, wall_offset: WallOffset::OnWall, ..Default::default() },
    };
    steps_on_case_allocate_nothing(&mut IsphR::new(params), &case, 0.008, 40, 40);
}
