//! The time loop: advance a system with a method for a fixed number of steps, record probes
//! every `output_every` steps and snapshots at requested steps, and total the phase times.
//!
//! The loop itself allocates only when it records (output buffers are reserved up front);
//! a diverging step ends the run with its error and keeps what was recorded before it.
//! Imports core only.

use std::time::Instant;

use super::method::{Method, StepInfo};
use super::probes::{Probe, Series, Snapshot};
use super::system::{StepError, System};

/// How long and how often.
#[derive(Debug, Clone, PartialEq)]
pub struct RunControl {
    /// Time step (s).
    pub dt: f64,
    /// Number of steps.
    pub n_steps: u64,
    /// Record probes every this many steps (and at step 0 and the last step).
    pub output_every: u64,
    /// Steps at which to take snapshots (sorted).
    pub snapshot_steps: Vec<u64>,
}

/// Phase totals over a run (s), and solver statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTotals {
    /// Wall time of the whole loop.
    pub wall: f64,
    /// Neighbour search.
    pub neighbours: f64,
    /// Interactions or matrix assembly.
    pub assembly: f64,
    /// Linear solve.
    pub solve: f64,
    /// Everything else (wall − the three above).
    pub rest: f64,
    /// Sum of linear-solver iterations.
    pub solver_iterations: u64,
    /// Largest relative residual of any solve.
    pub max_residual: f64,
    /// Sparse LU solves taken after an iterative failure.
    pub lu_fallbacks: u64,
    /// Steps whose pressure system was rebuilt with the fallback rows.
    pub row_fallback_steps: u64,
}

impl PhaseTotals {
    fn add(&mut self, s: &StepInfo) {
        self.neighbours += s.t_neighbours;
        self.assembly += s.t_assembly;
        self.solve += s.t_solve;
        self.solver_iterations += s.solver_iterations as u64;
        self.max_residual = self.max_residual.max(s.residual);
        self.lu_fallbacks += s.lu_fallbacks as u64;
        self.row_fallback_steps += s.row_fallback as u64;
    }
}

/// What a run produced.
#[derive(Debug, Clone, Default)]
pub struct RunOutput {
    /// Probe series.
    pub series: Series,
    /// Snapshots, in time order.
    pub snapshots: Vec<Snapshot>,
    /// Steps completed.
    pub steps: u64,
    /// Phase split.
    pub totals: PhaseTotals,
    /// Why the run stopped early, if it did.
    pub error: Option<StepError>,
}

/// Advance `sys` with `method` as `ctl` says. `progress(step, t_tilde)` is called after every
/// step; it is cheap to call and should rate-limit itself.
pub fn run(
    sys: &mut System,
    method: &mut dyn Method,
    probes: &[Probe],
    ctl: &RunControl,
    progress: &mut dyn FnMut(u64, f64),
) -> RunOutput {
    let mut out = RunOutput { series: Series::new(probes), ..Default::default() };
    let rows = (ctl.n_steps / ctl.output_every.max(1) + 2) as usize;
    out.series.step.reserve(rows);
    out.series.t_tilde.reserve(rows);
    for v in &mut out.series.values {
        v.reserve(rows);
    }
    let start = Instant::now();
    if let Err(e) = method.prepare(sys).and_then(|_| sys.check(method.checks_density())) {
        out.error = Some(e);
        return out;
    }
    out.series.record(probes, &sys.particles, sys.s, 0, sys.t_tilde());
    let mut next_snap = 0;
    while next_snap < ctl.snapshot_steps.len() && ctl.snapshot_steps[next_snap] == 0 {
        out.snapshots.push(Snapshot::take(&sys.particles, 0, sys.t_tilde()));
        next_snap += 1;
    }
    for k in 1..=ctl.n_steps {
        sys.step = k;
        let info = method.step(sys, ctl.dt).and_then(|info| {
            sys.t = k as f64 * ctl.dt;
            sys.check(method.checks_density()).map(|_| info)
        });
        match info {
            Ok(info) => out.totals.add(&info),
            Err(e) => {
                out.error = Some(e);
                break;
            }
        }
        out.steps = k;
        if k % ctl.output_every.max(1) == 0 || k == ctl.n_steps {
            out.series.record(probes, &sys.particles, sys.s, k, sys.t_tilde());
        }
        while next_snap < ctl.snapshot_steps.len() && ctl.snapshot_steps[next_snap] <= k {
            out.snapshots.push(Snapshot::take(&sys.particles, k, sys.t_tilde()));
            next_snap += 1;
        }
        progress(k, sys.t_tilde());
    }
    out.totals.wall = start.elapsed().as_secs_f64();
    out.totals.rest =
        (out.totals.wall - out.totals.neighbours - out.totals.assembly - out.totals.solve).max(0.0);
    out
}
