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
    avx2: bool,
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
            avx2: has_avx2_fma() && std::env::var_os("ISPHR_NO_AVX2").is_none(),
        }
    }

    /// Sound speed in use (m/s), after `prepare`.
    pub fn c0(&self) -> f64 {
        self.c0
    }

    /// Set ρ, u, x to `(ρ, u, x)^n + factor · rates` (factor 0 keeps the state), then clamp
    /// the boundary densities, update the Tait pressure and pack the pair-loop data: one
    /// fused pass over the particles, parallel when the system has threads.
    fn advance(&mut self, sys: &mut System, factor: f64) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let clamp = self.params.clamp_boundary_density;
        let p = &mut sys.particles;
        let (kind, mass) = (&p.kind, &p.mass);
        let (rho_n, vel_n, pos_n) = (&self.rho0_n, &self.vel0, &self.pos0);
        let (drho, dvel, dpos, fluid) = (&self.drho, &self.dvel, &self.dpos, &self.fluid_mask);
        let one = |i: usize,
                   rho: &mut f64,
                   vel: &mut [f64; 2],
                   pos: &mut [f64; 2],
                   pres: &mut f64,
                   por2: &mut f64,
                   d: &mut PairData| {
            let mut r = rho_n[i] + factor * drho[i];
            if kind[i] == Kind::Fluid {
                for a in 0..2 {
                    vel[a] = vel_n[i][a] + factor * dvel[i][a];
                    pos[a] = pos_n[i][a] + factor * dpos[i][a];
                }
            } else if clamp && r < rho0 {
                r = rho0;
            }
            *rho = r;
            *pres = tait_pressure(r, rho0, b, gamma);
            *por2 = *pres / (r * r);
            *d = PairData { x: *pos, u: *vel, rho: r, p_over_rho2: *por2, mass: mass[i], fluid: fluid[i] };
        };
        let it = p
            .rho
            .par_iter_mut()
            .zip(p.vel.par_iter_mut())
            .zip(p.pos.par_iter_mut())
            .zip(p.p.par_iter_mut())
            .zip(self.p_over_rho2.par_iter_mut())
            .zip(self.packed.par_iter_mut())
            .enumerate();
        if sys.threads > 1 {
            it.with_min_len(512)
                .for_each(|(i, (((((rho, vel), pos), pres), por2), d))| one(i, rho, vel, pos, pres, por2, d));
        } else {
            let it = p
                .rho
                .iter_mut()
                .zip(p.vel.iter_mut())
                .zip(p.pos.iter_mut())
                .zip(p.p.iter_mut())
                .zip(self.p_over_rho2.iter_mut())
                .zip(self.packed.iter_mut())
                .enumerate();
            for (i, (((((rho, vel), pos), pres), por2), d)) in it {
                one(i, rho, vel, pos, pres, por2, d);
            }
        }
    }

    /// Rates of change at the current particle state into `dvel`, `drho`, `dpos`.
    fn rates(&mut self, sys: &System) {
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
            avx2: self.avx2,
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

/// Neighbours per block of the pair loop.
const LANES: usize = 4;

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
    /// The processor has AVX2 and FMA.
    avx2: bool,
}

/// Whether this processor runs the AVX2 + FMA pair loop.
fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

impl RateCtx<'_> {
    /// One block of LANES neighbours of particle `me`, added into the lane accumulators
    /// (ax, ay, dρ, XSPH x, XSPH y); each step is a loop over lanes on arrays, which vectorises.
    /// `live[l]` = 0 masks a padding lane (its mass counts as zero).
    #[inline(always)]
    fn block(&self, me: &PairData, o: [&PairData; LANES], live: [f64; LANES], acc: &mut [[f64; LANES]; 5]) {
        let neg = |v: f64| if v < 0.0 { v } else { 0.0 };
        let pos = |v: f64| if v > 0.0 { v } else { 0.0 };
        let h = self.kernel.h;
        let (inv_h, alpha_d) = (1.0 / h, self.kernel.alpha_d());
        let cf = alpha_d * inv_h * inv_h;
        let av_a = self.av_alpha * self.c0;
        let (xi, vi, rhoi, pi_over) = (me.x, me.u, me.rho, me.p_over_rho2);
        let mut rx = [0.0; LANES];
        let mut ry = [0.0; LANES];
        let mut ux = [0.0; LANES];
        let mut uy = [0.0; LANES];
        let mut mj = [0.0; LANES];
        let mut rho_sum = [0.0; LANES];
        let mut por2 = [0.0; LANES];
        let mut fl = [0.0; LANES];
        for l in 0..LANES {
            rx[l] = xi[0] - o[l].x[0];
            ry[l] = xi[1] - o[l].x[1];
            ux[l] = vi[0] - o[l].u[0];
            uy[l] = vi[1] - o[l].u[1];
            mj[l] = o[l].mass * live[l];
            rho_sum[l] = rhoi + o[l].rho;
            por2[l] = o[l].p_over_rho2;
            fl[l] = o[l].fluid;
        }
        for l in 0..LANES {
            let r2 = rx[l] * rx[l] + ry[l] * ry[l];
            let r = r2.sqrt();
            // cubic spline W and (∂W/∂r)/r, as CubicSpline::w_and_grad_factor
            let q = r * inv_h;
            let t2 = pos(2.0 - q);
            let t1 = pos(1.0 - q);
            let w = alpha_d * (t2 * t2 * t2 - 4.0 * t1 * t1 * t1) * (1.0 / 6.0);
            let inner = -2.0 + 1.5 * q;
            let outer = -0.5 * t2 * t2 / if q > 1e-300 { q } else { 1e-300 };
            let f = cf * if q < 1.0 { inner } else { outer };
            let ur = ux[l] * rx[l] + uy[l] * ry[l];
            // one division for both 1/ρ̄ and 1/(r² + η²)
            let d2 = r2 + self.eta2;
            let inv = 1.0 / (d2 * rho_sum[l]);
            let inv_rho_bar = 2.0 * d2 * inv;
            let mu = h * neg(ur) * rho_sum[l] * inv;
            let coef = pi_over + por2[l] + (-av_a * mu + self.av_beta * mu * mu) * inv_rho_bar;
            let s = mj[l] * coef * f;
            let wx = w * mj[l] * inv_rho_bar * fl[l];
            acc[0][l] -= s * rx[l];
            acc[1][l] -= s * ry[l];
            acc[2][l] += mj[l] * f * ur;
            acc[3][l] -= wx * ux[l];
            acc[4][l] -= wx * uy[l];
        }
    }

    /// Eqs. (6), (7), (9) for particle i: the AVX2 + FMA build of the pair loop where the
    /// processor has them (checked once per run), else the portable one. Both give the same
    /// numbers up to the rounding of fused multiply–adds.
    #[inline]
    fn particle_rates(&self, i: usize, dv: &mut [f64; 2], dr: &mut f64, dx: &mut [f64; 2]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is true only where the processor reports AVX2 and FMA.
            unsafe { self.particle_rates_avx2(i, dv, dr, dx) };
            return;
        }
        self.particle_rates_portable(i, dv, dr, dx)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn particle_rates_avx2(&self, i: usize, dv: &mut [f64; 2], dr: &mut f64, dx: &mut [f64; 2]) {
        self.particle_rates_portable(i, dv, dr, dx)
    }

    /// Eqs. (6), (7), (9) for particle i, gathering over its neighbours. The pair terms are
    /// written without data-dependent branches (the AV switch is min(u·r, 0)).
    #[inline(always)]
    fn particle_rates_portable(&self, i: usize, dv: &mut [f64; 2], dr: &mut f64, dx: &mut [f64; 2]) {
        let me = self.data[i];
        let (xi, vi) = (me.x, me.u);
        if self.kind[i] != Kind::Fluid {
            let mut drho = 0.0;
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
        // neighbours in blocks of LANES: the lane loop is straight-line arithmetic that the
        // compiler vectorises (with AVX2 where the processor has it, see `particle_rates`)
        let mut acc = [[0.0f64; LANES]; 5]; // ax, ay, drho, xsx, xsy
        let nb = self.nbrs.of(i);
        let blocks = nb.chunks_exact(LANES);
        let tail = blocks.remainder();
        for b in blocks {
            let o = [
                &self.data[b[0] as usize],
                &self.data[b[1] as usize],
                &self.data[b[2] as usize],
                &self.data[b[3] as usize],
            ];
            self.block(&me, o, [1.0; LANES], &mut acc);
        }
        if !tail.is_empty() {
            // the last partial block: dead lanes repeat a live neighbour with zero mass
            let mut o = [&self.data[tail[0] as usize]; LANES];
            let mut live = [0.0; LANES];
            for (l, &j) in tail.iter().enumerate() {
                o[l] = &self.data[j as usize];
                live[l] = 1.0;
            }
            self.block(&me, o, live, &mut acc);
        }
        let sum = |a: [f64; LANES]| (a[0] + a[1]) + (a[2] + a[3]);
        let (ax, ay, drho, xsx, xsy) = (sum(acc[0]), sum(acc[1]), sum(acc[2]), sum(acc[3]), sum(acc[4]));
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
        self.pos0.copy_from_slice(&sys.particles.pos);
        self.vel0.copy_from_slice(&sys.particles.vel);
        self.rho0_n.copy_from_slice(&sys.particles.rho);
        self.advance(sys, 0.0);
        Ok(())
    }

    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        let mut info = StepInfo::default();
        let t0 = Instant::now();
        sys.update_neighbours();
        info.t_neighbours = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        self.pos0.copy_from_slice(&sys.particles.pos);
        self.vel0.copy_from_slice(&sys.particles.vel);
        self.rho0_n.copy_from_slice(&sys.particles.rho);
        // stage 1: rates at t^n, advance to t^{n+1/2}
        self.rates(sys);
        let half = 0.5 * dt;
        self.advance(sys, half);
        let t_start = sys.t;
        sys.t = t_start + half;
        // stage 2: rates at t^{n+1/2}, full step from t^n
        self.rates(sys);
        self.advance(sys, dt);
        sys.t = t_start + dt;
        info.t_assembly = t1.elapsed().as_secs_f64();
        Ok(info)
    }
}
