//! The state one job advances: particles, kernel, neighbour lists, body force and clock,
//! and the divergence guard that stops a run cleanly (docs/method.md §1).
//!
//! A method reads and writes the particles through `System`; the neighbour lists are rebuilt
//! by `System::update_neighbours` into reused buffers. Imports core only.

use super::body_force::BodyForce;
use super::kernel::CubicSpline;
use super::neighbours::{CellGrid, NeighbourList};
use super::particles::{Kind, Particles};

/// Physical constants of a job.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// Reference density ρ0 (kg/m³).
    pub rho0: f64,
    /// Gravity magnitude g (m/s²), used for scalings.
    pub g: f64,
    /// Kinematic viscosity ν (m²/s).
    pub nu: f64,
    /// Reference length for the time scaling t~ = t·sqrt(g/L_ref) (m), e.g. H or d.
    pub l_ref: f64,
}

impl Physics {
    /// Time unit t_ref = sqrt(L_ref/g) (s); for the cavity (g = 0) the caller sets `l_ref/g` itself.
    pub fn t_ref(&self) -> f64 {
        (self.l_ref / self.g).sqrt()
    }
}

/// Why a run was stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A value left its admissible range.
    #[error(
        "diverged: {what} at particle {particle} (x = {x:.4}, y = {y:.4}) at step {step}, t~ = {t_tilde:.4}"
    )]
    Diverged { what: String, particle: usize, x: f64, y: f64, step: u64, t_tilde: f64 },
    /// The linear solver failed.
    #[error("pressure solve failed at step {step}, t~ = {t_tilde:.4}: {reason}")]
    Solver { reason: String, step: u64, t_tilde: f64 },
    /// The method cannot run on this system as configured (found in `prepare`, before any step).
    #[error("cannot start: {reason}")]
    Setup { reason: String },
}

/// One job's evolving state.
pub struct System {
    /// The particles.
    pub particles: Particles,
    /// The smoothing kernel.
    pub kernel: CubicSpline,
    /// Initial particle spacing s (m).
    pub s: f64,
    /// Physical constants.
    pub physics: Physics,
    /// g_eff(t).
    pub body_force: BodyForce,
    /// Time (s).
    pub t: f64,
    /// Steps taken.
    pub step: u64,
    /// Box that fluid particles must stay inside (m): the tank with its wall layers.
    pub domain: ([f64; 2], [f64; 2]),
    /// Neighbours within 2h at the last rebuild (`update_neighbours`). Methods that sweep
    /// cells themselves (WCSPH) leave it as it was built at creation.
    pub nbrs: NeighbourList,
    /// Ordered neighbour entries found by every search so far (`update_neighbours` and the
    /// methods' own sweeps), for the neighbour-pairs-per-second figure.
    pub neighbour_entries: u64,
    /// The cell grid (cell side 2h) behind `nbrs`.
    pub grid: CellGrid,
    /// Threads a method may use inside a step (1 = serial).
    pub threads: usize,
}

impl System {
    /// A system at t = 0 with neighbour lists built.
    pub fn new(
        particles: Particles,
        kernel: CubicSpline,
        s: f64,
        physics: Physics,
        body_force: BodyForce,
        domain: ([f64; 2], [f64; 2]),
        threads: usize,
    ) -> Self {
        let margin = 2.0 * kernel.support();
        let lo = [domain.0[0] - margin, domain.0[1] - margin];
        let hi = [domain.1[0] + margin, domain.1[1] + margin];
        let mut grid = CellGrid::new(lo, hi, kernel.support());
        grid.set_threads(threads);
        let mut sys = Self {
            particles,
            kernel,
            s,
            physics,
            body_force,
            t: 0.0,
            step: 0,
            domain,
            nbrs: NeighbourList::default(),
            neighbour_entries: 0,
            grid,
            threads: threads.max(1),
        };
        sys.update_neighbours();
        sys
    }

    /// Nondimensional time t~ = t / t_ref.
    pub fn t_tilde(&self) -> f64 {
        self.t / self.physics.t_ref()
    }

    /// Rebuild the neighbour lists (radius 2h) at the current positions.
    pub fn update_neighbours(&mut self) {
        let r = self.kernel.support();
        self.grid.build(&self.particles.pos, r, &mut self.nbrs);
        self.neighbour_entries += self.nbrs.total() as u64;
    }

    /// Stop on NaN or infinite values, fluid outside the domain, or density outside
    /// [0.5, 2]·ρ0 (when `check_density`).
    pub fn check(&self, check_density: bool) -> Result<(), StepError> {
        let p = &self.particles;
        let (lo, hi) = self.domain;
        let rho0 = self.physics.rho0;
        for i in 0..p.len() {
            let [x, y] = p.pos[i];
            let bad = |what: String| StepError::Diverged {
                what,
                particle: i,
                x,
                y,
                step: self.step,
                t_tilde: self.t_tilde(),
            };
            let v = p.vel[i];
            if !(x.is_finite() && y.is_finite() && v[0].is_finite() && v[1].is_finite()) {
                return Err(bad("non-finite position or velocity".into()));
            }
            if !p.p[i].is_finite() || !p.rho[i].is_finite() {
                return Err(bad("non-finite pressure or density".into()));
            }
            if p.kind[i] == Kind::Fluid {
                if x < lo[0] || x > hi[0] || y < lo[1] || y > hi[1] {
                    return Err(bad("fluid particle left the tank".into()));
                }
            }
            if check_density && !(0.5 * rho0..=2.0 * rho0).contains(&p.rho[i]) {
                return Err(bad(format!("density {:.1} outside [0.5, 2]·ρ0", p.rho[i])));
            }
        }
        Ok(())
    }
}
