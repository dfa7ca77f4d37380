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
    /// Keep wall and dummy densities at or above ρ0 [C], so that walls push but never pull:
    /// without it, boundary densities fall below ρ0 where the column leaves a wall and the
    /// negative pressure holds a film of fluid on it.
    pub clamp_boundary_density: bool,
}

impl Default for WcsphParams {
    fn default() -> Self {
        Self {
            gamma: 7.0,
            c0_factor: 10.0,
            av_alpha: 0.3,
            av_beta: 0.0,
            xsph_eps: 0.01,
            eta2_over_h2: 0.01,
            clamp_boundary_density: true,
        }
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
    p_over_rho2: Vec<f64>,
    fluid_mask: Vec<f64>,
    packed: Vec<PairData>,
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
            p_over_rho2: Vec::new(),
            fluid_mask: Vec::new(),
            packed: Vec::new(),
        }
    }

    /// Sound speed in use (m/s), after `prepare`.
    pub fn c0(&self) -> f64 {
        self.c0
    }

    fn update_pressure(&mut self, sys: &mut System) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let p = &mut sys.particles;
        if self.params.clamp_boundary_density {
            for (r, k) in p.rho.iter_mut().zip(&p.kind) {
                if *k != Kind::Fluid && *r < rho0 {
                    *r = rho0;
                }
            }
        }
        for ((pi, &r), q) in p.p.iter_mut().zip(&p.rho).zip(self.p_over_rho2.iter_mut()) {
            *pi = tait_pressure(r, rho0, b, gamma);
            *q = *pi / (r * r);
        }
    }

    /// Rates of change at the current particle state into `dvel`, `drho`, `dpos`.
    fn rates(&mut self, sys: &System) {
        {
            let p = &sys.particles;
            for (i, d) in self.packed.iter_mut().enumerate() {
                *d = PairData {
                    x: p.pos[i],
                    u: p.vel[i],
                    rho: p.rho[i],
                    p_over_rho2: self.p_over_rho2[i],
                    mass: p.mass[i],
                    fluid: self.fluid_mask[i],
                };
            }
        }
        let ctx = RateCtx {
            data: &self.packed,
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

/// What the pair loop reads of a neighbour, packed into one cache line so that each
/// neighbour costs one memory access instead of six.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
struct PairData {
    x: [f64; 2],
    u: [f64; 2],
    rho: f64,
    /// p/ρ²
    p_over_rho2: f64,
    mass: f64,
    /// 1 for fluid (XSPH sums over fluid only), 0 for wall and dummy.
    fluid: f64,
}

/// Read-only inputs of the pair loop.
struct RateCtx<'a> {
    data: &'a [PairData],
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
    /// Eqs. (6), (7), (9) for particle i, gathering over its neighbours. The pair terms are
    /// written without data-dependent branches (the AV switch is min(u·r, 0)).
    #[inline]
    fn particle_rates(&self, i: usize, dv: &mut [f64; 2], dr: &mut f64, dx: &mut [f64; 2]) {
        let me = self.data[i];
        let (xi, vi, rhoi) = (me.x, me.u, me.rho);
        let pi_over = me.p_over_rho2;
        let h = self.kernel.h;
        let (mut ax, mut ay, mut drho) = (0.0, 0.0, 0.0);
        let (mut xsx, mut xsy) = (0.0, 0.0);
        let av_a = self.av_alpha * self.c0;
        if self.kind[i] != Kind::Fluid {
            for &j in self.nbrs.of(i) {
                let o = &self.data[j as usize];
                let rx = xi[0] - o.x[0];
                let ry = xi[1] - o.x[1];
                let r = (rx * rx + ry * ry).sqrt();
                let (_, f) = self.kernel.w_and_grad_factor(r);
                let ux = vi[0] - o.u[0];
                let uy = vi[1] - o.u[1];
                drho += o.mass * f * (ux * rx + uy * ry);
            }
            *dr = drho;
            *dv = [0.0, 0.0];
            *dx = [0.0, 0.0];
            return;
        }
        for &j in self.nbrs.of(i) {
            let o = &self.data[j as usize];
            let rx = xi[0] - o.x[0];
            let ry = xi[1] - o.x[1];
            let r2 = rx * rx + ry * ry;
            let r = r2.sqrt();
            let (w, f) = self.kernel.w_and_grad_factor(r);
            let ux = vi[0] - o.u[0];
            let uy = vi[1] - o.u[1];
            let mj = o.mass;
            let ur = ux * rx + uy * ry;
            drho += mj * f * ur;
            // one division for both 1/ρ̄ and 1/(r² + η²)
            let rho_sum = rhoi + o.rho;
            let d2 = r2 + self.eta2;
            let inv = 1.0 / (d2 * rho_sum);
            let inv_rho_bar = 2.0 * d2 * inv;
            let mu = h * ur.min(0.0) * rho_sum * inv;
            let coef = pi_over + o.p_over_rho2 + (-av_a * mu + self.av_beta * mu * mu) * inv_rho_bar;
            let s = mj * coef * f;
            ax -= s * rx;
            ay -= s * ry;
            let wx = w * mj * inv_rho_bar * o.fluid;
            xsx -= wx * ux;
            xsy -= wx * uy;
        }
        *dr = drho;
        *dv = [ax + self.g[0], ay + self.g[1]];
        *dx = [vi[0] + self.xsph_eps * xsx, vi[1] + self.xsph_eps * xsy];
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
        for v in [&mut self.rho0_n, &mut self.drho, &mut self.p_over_rho2] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.packed.clear();
        self.packed.resize(n, PairData::default());
        self.fluid_mask.clear();
        self.fluid_mask.extend(sys.particles.kind.iter().map(|&k| if k == Kind::Fluid { 1.0 } else { 0.0 }));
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
