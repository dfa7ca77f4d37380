//! The time loop allocates nothing once warm (issue 2): a counting global allocator, in its own
//! test binary so that it sees only this test.

use std::alloc::{GlobalAlloc, Layout, System as SysAlloc};
use std::sync::atomic::{AtomicUsize, Ordering};

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::kernel::CubicSpline;
use isphr::core::method::Method;
use isphr::core::system::System;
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

#[test]
fn wcsph_steps_allocate_nothing_once_warm() {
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
