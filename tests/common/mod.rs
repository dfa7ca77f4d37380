//! Helpers shared by the integration tests.

use isphr::cases::CaseSetup;
use isphr::core::method::Method;
use isphr::core::system::System;
use isphr::core::time_loop::{run, RunControl, RunOutput};

/// Run a case's set-up with `method` at time step `dt_tilde` to `t_end` (both in t~), recording
/// probes every `output_every` steps; returns the final system and the run's output.
#[allow(dead_code)]
pub fn run_case(
    setup: &CaseSetup,
    method: &mut dyn Method,
    dt_tilde: f64,
    t_end: f64,
    output_every: u64,
    threads: usize,
) -> (System, RunOutput) {
    let mut sys = setup.system(threads);
    let n_steps = (t_end / dt_tilde).round() as u64;
    let ctl =
        RunControl { dt: dt_tilde * setup.physics.t_ref(), n_steps, output_every, snapshot_steps: vec![] };
    let out = run(&mut sys, method, &setup.probes, &ctl, &mut |_, _| {});
    (sys, out)
}

/// Largest |p − ρg(y_s − y)| / (ρ g d) over the fluid and wall particles after a pressure solve at rest,
/// y_s the height of the flagged top row (asserted flat); dry wall particles more than 2h above it (no
/// unknown, p = 0) are skipped.
#[allow(dead_code)]
pub fn hydrostatic_max_error(sys: &System, rho0: f64, g: f64, d: f64) -> f64 {
    use isphr::core::particles::Kind;
    let p = &sys.particles;
    let tops: Vec<f64> = (0..p.len()).filter(|&i| p.free_surface[i]).map(|i| p.pos[i][1]).collect();
    let ys = tops.iter().sum::<f64>() / tops.len() as f64;
    assert!(tops.iter().all(|y| (y - ys).abs() < 1e-12), "the flagged particles are one flat row");
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        if p.kind[i] == Kind::Dummy {
            continue;
        }
        if p.kind[i] == Kind::Wall && p.p[i] == 0.0 && p.pos[i][1] > ys + 2.0 * sys.kernel.h {
            continue; // dry wall particle: no unknown
        }
        worst = worst.max((p.p[i] - rho0 * g * (ys - p.pos[i][1])).abs() / (rho0 * g * d));
    }
    worst
}
