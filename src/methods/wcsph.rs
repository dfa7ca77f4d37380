//! Traditional weakly compressible SPH, the paper's "SPH" (docs/method.md §3, Eqs. 1–9).
//!
//! Continuity (7) for every particle, momentum (6) with Monaghan's artificial viscosity (8)
//! for fluid particles, Tait equation of state (3), XSPH (9), and a fixed-step two-stage
//! midpoint predictor–corrector [C]. Wall and dummy particles are dynamic boundary
//! particles: fixed, density by (7), pressure by (3). Neighbours are rebuilt once per step
//! and reused by both stages with current positions. Imports core only.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Method, StepInfo};
use crate::core::kernel::CubicSpline;
use crate::core::neighbours::NeighbourList;
use crate::core::particles::Kind;
use crate::core::system::{StepError, System};

/// WCSPH parameters; defaults are docs/method.md §3 and §11.1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WcsphParams {
    /// Tait exponent γ = 7 [P].
    pub gamma: f64,
    /// c0 = c0_factor · sqrt(2 g L_ref), c0_factor = 10 [C].
    pub c0_factor: f64,
    /// Artificial viscosity α_Π = 0.3 [P].
    pub av_alpha: f64,
    /// Artificial viscosity β_Π = 0 [P].
    pub av_beta: f64,
    /// XSPH ε = 0.01 [P].
    pub xsph_eps: f64,
    /// η² / h² = 0.01 [P].
    pub eta2_over_h2: f64,
}

impl Default for WcsphParams {
    fn default() -> Self {
        Self { gamma: 7.0, c0_factor: 10.0, av_alpha: 0.3, av_beta: 0.0, xsph_eps: 0.01, eta2_over_h2: 0.01 }
    }
}

impl WcsphParams {
    /// Sound speed c0 (m/s) for a reference height `l_ref` (m).
    pub fn c0(&self, g: f64, l_ref: f64) -> f64 {
        self.c0_factor * (2.0 * g * l_ref).sqrt()
    }
}

/// Tait pressure p = B[(ρ/ρ0)^γ − 1], B = c0²ρ0/γ (Pa).
#[inline]
pub fn tait_pressure(rho: f64, rho0: f64, b: f64, gamma: f64) -> f64 {
    let x = rho / rho0;
    // γ = 7 is the common case: x^7 by multiplication is much cheaper than powf
    let xg = if gamma == 7.0 {
        let x2 = x * x;
        x2 * x2 * x2 * x
    } else {
        x.powf(gamma)
    };
    b * (xg - 1.0)
}

/// Density that the Tait equation maps to pressure `p`: ρ0(1 + p/B)^(1/γ).
pub fn tait_density(p: f64, rho0: f64, b: f64, gamma: f64) -> f64 {
    rho0 * (1.0 + p / b).powf(1.0 / gamma)
}

/// WCSPH with its scratch arrays, sized once in `prepare`.
pub struct Wcsph {
    params: WcsphParams,
    c0: f64,
    b: f64,
    // state at t^n
    pos0: Vec<[f64; 2]>,
    vel0: Vec<[f64; 2]>,
    rho0_n: Vec<f64>,
    // rates
    dvel: Vec<[f64; 2]>,
    drho: Vec<f64>,
    dpos: Vec<[f64; 2]>,
}

impl Wcsph {
    /// A WCSPH method with these parameters.
    pub fn new(params: WcsphParams) -> Self {
        Self {
            params,
            c0: 0.0,
            b: 0.0,
            pos0: Vec::new(),
            vel0: Vec::new(),
            rho0_n: Vec::new(),
            dvel: Vec::new(),
            drho: Vec::new(),
            dpos: Vec::new(),
        }
    }

    /// Sound speed in use (m/s), after `prepare`.
    pub fn c0(&self) -> f64 {
        self.c0
    }

    fn update_pressure(&self, sys: &mut System) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let p = &mut sys.particles;
        for (pi, &r) in p.p.iter_mut().zip(&p.rho) {
            *pi = tait_pressure(r, rho0, b, gamma);
        }
    }

    /// Rates of change at the current particle state into `dvel`, `drho`, `dpos`.
    fn rates(&mut self, sys: &System) {
        let ctx = RateCtx {
            pos: &sys.particles.pos,
            vel: &sys.particles.vel,
            rho: &sys.particles.rho,
            p: &sys.particles.p,
            mass: &sys.particles.mass,
            kind: &sys.particles.kind,
            nbrs: &sys.nbrs,
            kernel: sys.kernel,
            eta2: self.params.eta2_over_h2 * sys.kernel.h * sys.kernel.h,
            c0: self.c0,
            av_alpha: self.params.av_alpha,
            av_beta: self.params.av_beta,
            xsph_eps: self.params.xsph_eps,
            g: sys.body_force.at(sys.t),
        };
        let n = sys.particles.len();
        let out = self.dvel[..n].iter_mut().zip(self.drho[..n].iter_mut()).zip(self.dpos[..n].iter_mut());
        if sys.threads > 1 {
            self.dvel[..n]
                .par_iter_mut()
                .zip(self.drho[..n].par_iter_mut())
                .zip(self.dpos[..n].par_iter_mut())
                .enumerate()
                .with_min_len(128)
                .for_each(|(i, ((dv, dr), dx))| ctx.particle_rates(i, dv, dr, dx));
        } else {
            for (i, ((dv, dr), dx)) in out.enumerate() {
                ctx.particle_rates(i, dv, dr, dx);
            }
        }
    }
}

/// Read-only inputs of the pair loop.
struct RateCtx<'a> {
    pos: &'a [[f64; 2]],
    vel: &'a [[f64; 2]],
    rho: &'a [f64],
    p: &'a [f64],
    mass: &'a [f64],
    kind: &'a [Kind],
    nbrs: &'a NeighbourList,
    kernel: CubicSpline,
    eta2: f64,
    c0: f64,
    av_alpha: f64,
    av_beta: f64,
    xsph_eps: f64,
    g: [f64; 2],
}

impl RateCtx<'_> {
    /// Eqs. (6), (7), (9) for particle i, gathering over its neighbours.
    #[inline]
    fn particle_rates(&self, i: usize, dv: &mut [f64; 2], dr: &mut f64, dx: &mut [f64; 2]) {
        let (xi, vi, rhoi) = (self.pos[i], self.vel[i], self.rho[i]);
        let fluid = self.kind[i] == Kind::Fluid;
        let pi_over = self.p[i] / (rhoi * rhoi);
        let h = self.kernel.h;
        let r2max = self.kernel.support() * self.kernel.support();
        let (mut ax, mut ay, mut drho) = (0.0, 0.0, 0.0);
        let (mut xsx, mut xsy) = (0.0, 0.0);
        for &j in self.nbrs.of(i) {
            let j = j as usize;
            let rx = xi[0] - self.pos[j][0];
            let ry = xi[1] - self.pos[j][1];
            let r2 = rx * rx + ry * ry;
            if r2 >= r2max {
                continue;
            }
            let r = r2.sqrt();
            let f = self.kernel.grad_factor(r);
            let (gx, gy) = (f * rx, f * ry);
            let ux = vi[0] - self.vel[j][0];
            let uy = vi[1] - self.vel[j][1];
            let mj = self.mass[j];
            drho += mj * (ux * gx + uy * gy);
            if fluid {
                let rhoj = self.rho[j];
                let mut coef = pi_over + self.p[j] / (rhoj * rhoj);
                let ur = ux * rx + uy * ry;
                if ur < 0.0 {
                    let mu = h * ur / (r2 + self.eta2);
                    let rho_bar = 0.5 * (rhoi + rhoj);
                    coef += (-self.av_alpha * self.c0 * mu + self.av_beta * mu * mu) / rho_bar;
                }
                ax -= mj * coef * gx;
                ay -= mj * coef * gy;
                if self.kind[j] == Kind::Fluid {
                    let w = self.kernel.w(r) * mj / (0.5 * (rhoi + rhoj));
                    xsx -= w * ux;
                    xsy -= w * uy;
                }
            }
        }
        *dr = drho;
        if fluid {
            *dv = [ax + self.g[0], ay + self.g[1]];
            *dx = [vi[0] + self.xsph_eps * xsx, vi[1] + self.xsph_eps * xsy];
        } else {
            *dv = [0.0, 0.0];
            *dx = [0.0, 0.0];
        }
    }
}

impl Method for Wcsph {
    fn name(&self) -> &'static str {
        "wcsph"
    }

    fn prepare(&mut self, sys: &mut System) -> Result<(), StepError> {
        let n = sys.particles.len();
        self.c0 = self.params.c0(sys.physics.g, sys.physics.l_ref);
        self.b = self.c0 * self.c0 * sys.physics.rho0 / self.params.gamma;
        for v in [&mut self.pos0, &mut self.vel0, &mut self.dvel, &mut self.dpos] {
            v.clear();
            v.resize(n, [0.0; 2]);
        }
        for v in [&mut self.rho0_n, &mut self.drho] {
            v.clear();
            v.resize(n, 0.0);
        }
        // the case sets hydrostatic pressure; turn it into the matching Tait density
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let p = &mut sys.particles;
        for i in 0..n {
            p.rho[i] = tait_density(p.p[i], rho0, b, gamma);
        }
        self.update_pressure(sys);
        Ok(())
    }

    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        let mut info = StepInfo::default();
        let t0 = Instant::now();
        sys.update_neighbours();
        info.t_neighbours = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let n = sys.particles.len();
        self.pos0.copy_from_slice(&sys.particles.pos);
        self.vel0.copy_from_slice(&sys.particles.vel);
        self.rho0_n.copy_from_slice(&sys.particles.rho);

        // stage 1: rates at t^n, advance to t^{n+1/2}
        self.rates(sys);
        let half = 0.5 * dt;
        {
            let p = &mut sys.particles;
            for i in 0..n {
                p.rho[i] = self.rho0_n[i] + half * self.drho[i];
                if p.kind[i] == Kind::Fluid {
                    for a in 0..2 {
                        p.vel[i][a] = self.vel0[i][a] + half * self.dvel[i][a];
                        p.pos[i][a] = self.pos0[i][a] + half * self.dpos[i][a];
                    }
                }
            }
        }
        self.update_pressure(sys);
        let t_start = sys.t;
        sys.t = t_start + half;
        // stage 2: rates at t^{n+1/2}, full step from t^n
        self.rates(sys);
        {
            let p = &mut sys.particles;
            for i in 0..n {
                p.rho[i] = self.rho0_n[i] + dt * self.drho[i];
                if p.kind[i] == Kind::Fluid {
                    for a in 0..2 {
                        p.vel[i][a] = self.vel0[i][a] + dt * self.dvel[i][a];
                        p.pos[i][a] = self.pos0[i][a] + dt * self.dpos[i][a];
                    }
                }
            }
        }
        self.update_pressure(sys);
        sys.t = t_start + dt;
        info.t_assembly = t1.elapsed().as_secs_f64();
        Ok(info)
    }
}
