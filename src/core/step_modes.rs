//! The growth factor of one time step on small fluid velocities, by power iteration with the particles
//! frozen (a diagnostic, docs/experiments.md "The step's own growth factor").
//!
//! With the body force off and the particles put back after every step, a step of a projection method is
//! linear in small velocities: u⁺ = P u, P = I − G L⁻¹ D (viscosity aside). An exact projection has
//! eigenvalues in [0, 1]; one above 1 is a mode that every step amplifies by the same factor whatever Δt is.
//! Each iteration sets u to the last u⁺ rescaled to a fixed small size, takes one step and reports
//! ‖u⁺‖/‖u‖, which tends to the largest |eigenvalue| of P on the fluid velocities.
//!
//! [`StepModes::with_gravity`] keeps the body force and lets the particles move: it iterates on a small
//! disturbance (δx, δu) of a state that the step keeps at rest (a still tank whose step is exact, as with
//! the corrected or Ma's gradient and `surface_walls: absent`), under the norm ‖δu‖² + ‖δx‖²/τ², τ =
//! √(s/g). The factor then includes what gravity does through the moved particles.

use super::body_force::BodyForce;
use super::method::Method;
use super::particles::Kind;
use super::rng::SplitMix64;
use super::system::{StepError, System};

/// One power iteration's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFactor {
    /// ‖u⁺‖/‖u‖ over the fluid particles.
    pub factor: f64,
    /// Whether (u⁺, u) ≥ 0 (false: the mode changes sign every step).
    pub same_sign: bool,
    /// The fluid particle with the largest |u⁺|.
    pub largest: usize,
    /// Its |u⁺| over the root-mean-square |u⁺| of the fluid.
    pub largest_over_rms: f64,
}

/// Power iteration state: the frozen positions and the current velocity field.
pub struct StepModes {
    pos0: Vec<[f64; 2]>,
    fluid: Vec<usize>,
    u: Vec<[f64; 2]>,
    /// δx of the fluid (zero unless `tau` is set).
    dx: Vec<[f64; 2]>,
    /// τ of the norm when the particles move with gravity on.
    tau: Option<f64>,
    eps: f64,
}

impl StepModes {
    /// Starts from the system's current positions with a random fluid velocity field of 2-norm `eps`
    /// (m/s; small enough that nothing in the step acts nonlinearly) and turns the body force off.
    pub fn new(sys: &mut System, seed: u64, eps: f64) -> Self {
        sys.body_force = BodyForce::Constant([0.0; 2]);
        let n = sys.particles.len();
        let fluid: Vec<usize> = (0..n).filter(|&i| sys.particles.kind[i] == Kind::Fluid).collect();
        let mut rng = SplitMix64::new(seed);
        let mut u = vec![[0.0; 2]; n];
        for &i in &fluid {
            u[i] = [rng.next_f64() - 0.5, rng.next_f64() - 0.5];
        }
        let dx = vec![[0.0; 2]; n];
        let mut modes = Self { pos0: sys.particles.pos.clone(), fluid, u, dx, tau: None, eps };
        let scale = eps / modes.norm(&modes.u, &modes.dx);
        modes.u.iter_mut().for_each(|v| *v = [v[0] * scale, v[1] * scale]);
        modes
    }

    /// As [`StepModes::new`], but the body force stays on and the particles move: the iteration is on
    /// (δx, δu) about the system's current state, which the step must keep at rest.
    pub fn with_gravity(sys: &mut System, seed: u64, eps: f64) -> Self {
        let body_force = sys.body_force;
        let mut modes = Self::new(sys, seed, eps);
        sys.body_force = body_force;
        let g = body_force.at(0.0);
        modes.tau = Some((sys.s / g[0].hypot(g[1]).max(f64::MIN_POSITIVE)).sqrt());
        modes
    }

    fn norm(&self, u: &[[f64; 2]], dx: &[[f64; 2]]) -> f64 {
        let tau2 = self.tau.map_or(f64::INFINITY, |t| t * t);
        self.fluid
            .iter()
            .map(|&i| {
                u[i][0] * u[i][0] + u[i][1] * u[i][1] + (dx[i][0] * dx[i][0] + dx[i][1] * dx[i][1]) / tau2
            })
            .sum::<f64>()
            .sqrt()
    }

    /// One step of `method` from the frozen positions (moved by δx under [`StepModes::with_gravity`]) with
    /// u and p = 0; (δx, u) becomes the step's result rescaled to `eps`.
    pub fn iterate(
        &mut self,
        method: &mut dyn Method,
        sys: &mut System,
        dt: f64,
    ) -> Result<StepFactor, StepError> {
        for i in 0..self.pos0.len() {
            sys.particles.pos[i] = [self.pos0[i][0] + self.dx[i][0], self.pos0[i][1] + self.dx[i][1]];
        }
        sys.particles.vel.copy_from_slice(&self.u);
        sys.particles.p.iter_mut().for_each(|p| *p = 0.0);
        method.step(sys, dt)?;
        sys.step += 1;
        let v = &sys.particles.vel;
        let mut dx_new = std::mem::take(&mut self.dx);
        for &i in &self.fluid {
            dx_new[i] = match self.tau {
                Some(_) => {
                    [sys.particles.pos[i][0] - self.pos0[i][0], sys.particles.pos[i][1] - self.pos0[i][1]]
                }
                None => [0.0; 2],
            };
        }
        let norm = self.norm(v, &dx_new);
        let dot: f64 = self.fluid.iter().map(|&i| v[i][0] * self.u[i][0] + v[i][1] * self.u[i][1]).sum();
        let (mut vmax, mut largest) = (0.0, self.fluid.first().copied().unwrap_or(0));
        for &i in &self.fluid {
            let s = v[i][0].hypot(v[i][1]);
            if s > vmax {
                (vmax, largest) = (s, i);
            }
        }
        let rms = (self.fluid.iter().map(|&i| v[i][0] * v[i][0] + v[i][1] * v[i][1]).sum::<f64>()
            / self.fluid.len() as f64)
            .sqrt();
        let report = StepFactor {
            factor: norm / self.eps,
            same_sign: dot >= 0.0,
            largest,
            largest_over_rms: vmax / rms,
        };
        let scale = self.eps / norm;
        for i in 0..v.len() {
            let fluid = sys.particles.kind[i] == Kind::Fluid;
            self.u[i] = if fluid { [v[i][0] * scale, v[i][1] * scale] } else { [0.0; 2] };
            dx_new[i] = if fluid { [dx_new[i][0] * scale, dx_new[i][1] * scale] } else { [0.0; 2] };
        }
        self.dx = dx_new;
        Ok(report)
    }

    /// The current velocity field (after `iterate`: the last u⁺ rescaled, the mode's estimate).
    pub fn velocity(&self) -> &[[f64; 2]] {
        &self.u
    }

    /// The frozen positions.
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.pos0
    }
}
