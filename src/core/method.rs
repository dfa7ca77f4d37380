//! The interface between the time loop and a method: advance a `System` by one step of Δt
//! and report the phase times and solver statistics (docs/method.md §3, §4). The methods
//! themselves live in `crate::methods`; core names none of them. Imports core only.

use super::system::{StepError, System};

/// What one step did, for the summary's phase split.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    /// Linear-solver iterations (0 for explicit methods or a direct solve).
    pub solver_iterations: u32,
    /// Relative residual of the pressure solve (0 for explicit methods).
    pub residual: f64,
    /// Seconds spent in the neighbour search.
    pub t_neighbours: f64,
    /// Seconds spent on particle interactions or matrix assembly.
    pub t_assembly: f64,
    /// Seconds spent in the linear solve.
    pub t_solve: f64,
    /// Sparse LU solves taken after the iterative solver failed (`fallback_lu`).
    pub lu_fallbacks: u32,
    /// Whether the step's pressure system was rebuilt with the fallback rows after its own rows failed to
    /// solve (ISPH_R's `fallback_isph_rows`).
    pub row_fallback: bool,
}

/// A time-stepping scheme.
pub trait Method: Send {
    /// Name used in experiment files and results.
    fn name(&self) -> &'static str;
    /// Size the workspace and set the initial state (e.g. pressure from density). Called once.
    fn prepare(&mut self, sys: &mut System) -> Result<(), StepError>;
    /// Advance by `dt` seconds; the method rebuilds the neighbour lists when it needs them.
    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError>;
    /// Whether the divergence guard checks density against [0.5, 2]·ρ0.
    fn checks_density(&self) -> bool {
        true
    }
}
