//! Cases: geometry, body force, probes and references of each benchmark, and the metrics
//! that turn probe series into error numbers (docs/method.md §12). Imports core only.

pub mod dam_break;
pub mod error_measures;
pub mod laplacian_patch;
pub mod patch_test;
pub mod reference;
pub mod sloshing;
pub mod sloshing_analytic;
pub mod still_water;
pub mod tank;

use crate::core::body_force::BodyForce;
use crate::core::particles::Particles;
use crate::core::probes::{Probe, Series};
use crate::core::system::Physics;

/// Everything a job needs from its case to start.
#[derive(Debug, Clone)]
pub struct CaseSetup {
    /// Particles at t = 0, pressure set hydrostatically where there is water above.
    pub particles: Particles,
    /// Particle spacing s (m).
    pub s: f64,
    /// h / s.
    pub h_over_s: f64,
    /// Physical constants and the reference length of the time scaling.
    pub physics: Physics,
    /// g_eff(t).
    pub body_force: BodyForce,
    /// Box that fluid must stay in (m).
    pub domain: ([f64; 2], [f64; 2]),
    /// What to record.
    pub probes: Vec<Probe>,
}

impl CaseSetup {
    /// The system at t = 0 for this set-up (kernel h = h_over_s·s), with `threads` inside a step.
    pub fn system(&self, threads: usize) -> crate::core::system::System {
        let kernel = crate::core::kernel::CubicSpline::from_spacing(self.s, self.h_over_s);
        crate::core::system::System::new(
            self.particles.clone(),
            kernel,
            self.s,
            self.physics,
            self.body_force,
            self.domain,
            threads,
        )
    }
}

/// A named scalar result, e.g. an error against a reference.
pub type Metric = (String, f64);

/// A reference curve drawn beside a probe.
#[derive(Debug, Clone, PartialEq)]
pub struct Overlay {
    /// The probe (series column) it belongs to.
    pub probe: String,
    /// Legend text with the citation.
    pub label: String,
    /// Points (t~, value) in the probe's scaling.
    pub points: Vec<(f64, f64)>,
    /// Drawn as a line (a dense analytic solution) rather than as markers (measured data).
    pub line: bool,
}

/// A benchmark case.
pub trait Case: Send + Sync {
    /// Name used in experiment files.
    fn name(&self) -> &'static str;
    /// Build the initial state.
    fn setup(&self) -> Result<CaseSetup, CaseError>;
    /// Error numbers from a finished (or partial) probe series.
    fn metrics(&self, series: &Series) -> Vec<Metric>;
    /// Reference data for the figures.
    fn overlays(&self) -> Vec<Overlay> {
        Vec::new()
    }
    /// The case's own run length in t~, when it is a case parameter (the sloshing cases); the
    /// experiment's `t_end` must then be left out. None: `t_end` sets it.
    fn duration(&self) -> Option<f64> {
        None
    }
    /// Columns computed from a finished probe series and stored beside the probes in it
    /// (e.g. an analytic solution at the recorded times); none by default.
    fn reference_columns(&self, _series: &Series) -> Vec<(String, Vec<f64>)> {
        Vec::new()
    }
    /// What t~ means for this case, for axis labels.
    fn time_label(&self) -> &'static str {
        "t~"
    }
    /// The pressure scale of its probes and snapshots (Pa) and its name, for colour bars.
    fn pressure_scale(&self) -> (f64, &'static str) {
        (1000.0, "p (kPa)")
    }
    /// Check the parameters without running (default: build the set-up).
    fn validate(&self) -> Result<(), CaseError> {
        self.setup().map(|_| ())
    }
    /// Cases without a time loop (the patch test) evaluate here; None for the others.
    fn evaluate(&self) -> Option<Result<StaticOutput, CaseError>> {
        None
    }
}

/// The result of a case without a time loop.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticOutput {
    /// What stands in for the method in results (e.g. the operator name).
    pub label: String,
    /// Error numbers.
    pub metrics: Vec<Metric>,
    /// Particles used.
    pub particles: usize,
    /// Particle spacing s.
    pub s: f64,
    /// Per-particle tables (name, values), stored as `values.parquet`.
    pub columns: Vec<(String, Vec<f64>)>,
}

/// A case's parameters do not give a valid set-up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaseError {
    /// A particle count that no lattice gives.
    #[error("{m} particles give no integer lattice for this geometry (nearest: {below}, {above})")]
    NoLattice { m: usize, below: usize, above: usize },
    /// Any other invalid parameter.
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
}

/// The lattice for `m` fluid particles in a `width × height` block whose walls sit at whole
/// spacings `extents` (e.g. tank width and height): the spacing and cell counts, or the nearest
/// valid counts below and above.
pub fn lattice_for(
    m: usize,
    width: f64,
    height: f64,
    extents: &[f64],
) -> Result<(f64, usize, usize), CaseError> {
    let valid = |n: usize| -> Option<(f64, usize, usize)> {
        let s = width / n as f64;
        let ny = tank::whole_cells(height, s)?;
        extents.iter().all(|&e| tank::whole_cells(e, s).is_some()).then_some((s, n, ny))
    };
    for n in 1..=4096 {
        if let Some((s, nx, ny)) = valid(n) {
            if nx * ny == m {
                return Ok((s, nx, ny));
            }
        }
    }
    let counts: Vec<usize> = (1..=4096).filter_map(valid).map(|(_, nx, ny)| nx * ny).collect();
    let below = counts.iter().copied().filter(|&c| c < m).max().unwrap_or(0);
    let above = counts.iter().copied().filter(|&c| c > m).min().unwrap_or(0);
    Err(CaseError::NoLattice { m, below, above })
}
