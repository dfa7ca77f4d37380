//! Helpers shared by the integration tests.

use isphr::cases::CaseSetup;
use isphr::core::method::Method;
use isphr::core::system::System;
use isphr::core::time_loop::{run, RunControl, RunOutput};

/// Run a case's set-up with `method` at time step `dt_tilde` to `t_end` (both in t~), recording
/// probes every `output_every` steps; returns the final system and the run's output.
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
