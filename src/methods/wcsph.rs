//! Traditional weakly compressible SPH, the paper's "SPH" (docs/method.md §3, Eqs. 1–9).
//!
//! Continuity (7) for every particle, momentum (6) with Monaghan's artificial viscosity (8)
//! for fluid particles, Tait equation of state (3), XSPH (9), and a fixed-step two-stage
//! midpoint predictor–corrector [C]. Wall and dummy particles are dynamic boundary
//! particles: fixed, density by (7), pressure by (3); one without pressure (dry) exerts no
//! force built from the fluid particle's own pressure (`dry_walls_push`). The fluid is binned into cells once per
//! step and both stages sweep those cells with the stage's positions: at the midpoint a pair
//! is left out only if it came within 2h from beyond the cell block of t^n (as with
//! neighbour lists built at t^n, which leave out every pair that was not within 2h then).
//! Imports core only.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Method, StepInfo};
use crate::core::neighbours::CellBins;
use crate::core::particles::Kind;
pub use crate::core::simd::Simd;
use crate::core::system::{StepError, System};

mod simd;
use simd::F64x4;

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
    /// Whether a wall or dummy particle without pressure (p ≤ 0: dry, its density clamped at
    /// ρ0) takes the fluid particle's own term p_i/ρi² of the symmetric pressure force (4a) [C].
    /// `false` [default]: it does not, so that the dry wall above the water no longer pushes
    /// the surface particles next to it down; `true` is plain dynamic boundary particles.
    pub dry_walls_push: bool,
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
            dry_walls_push: false,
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
    // times 1/ρ0, which a loop over particles computes once
    let x = rho * (1.0 / rho0);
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

/// Massless slots far away after the last particle of each set, so that the last vector of a
/// run may read (and add zero) past its end: at least the widest vector's lanes.
const PAD: usize = 8;
/// Fixed blocks of the fluid sweep, each with its own accumulators, reduced in block order: the
/// numbers do not depend on the thread count.
const BLOCKS: usize = 16;
/// Position of the padding slots (m): farther than any support, still finite when squared.
const FAR: f64 = 1.0e10;

/// The columns the pair loop reads, in cell-sorted order, `PAD` padding slots at the end.
#[derive(Debug, Clone, Default)]
struct Cols {
    x: Vec<f64>,
    y: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    rho: Vec<f64>,
    /// p/ρ²
    por2: Vec<f64>,
    mass: Vec<f64>,
}

impl Cols {
    /// `n` slots and the padding (far away, at rest, massless, at ρ0).
    fn reset(&mut self, n: usize, rho0: f64) {
        for (v, pad) in [
            (&mut self.x, FAR),
            (&mut self.y, FAR),
            (&mut self.u, 0.0),
            (&mut self.v, 0.0),
            (&mut self.rho, rho0),
            (&mut self.por2, 0.0),
            (&mut self.mass, 0.0),
        ] {
            v.clear();
            v.resize(n + PAD, pad);
        }
    }

    fn view(&self) -> ColsRef<'_> {
        ColsRef {
            x: &self.x,
            y: &self.y,
            u: &self.u,
            v: &self.v,
            rho: &self.rho,
            por2: &self.por2,
            mass: &self.mass,
        }
    }
}

#[derive(Clone, Copy)]
struct ColsRef<'a> {
    x: &'a [f64],
    y: &'a [f64],
    u: &'a [f64],
    v: &'a [f64],
    rho: &'a [f64],
    por2: &'a [f64],
    mass: &'a [f64],
}

/// One block of fluid slots `[a, e)` and the accumulator windows it writes: fluid slots
/// `[a, wend)` at `off` in the fluid buffers, boundary slots `[ba, be)` at `boff`.
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    a: usize,
    e: usize,
    wend: usize,
    off: usize,
    ba: usize,
    be: usize,
    boff: usize,
    /// First block whose fluid window reaches slot `a`.
    first: usize,
}

/// The constants of the pair terms.
#[derive(Debug, Clone, Copy)]
struct PairConsts {
    inv_h: f64,
    /// −h/2
    minus_half_h: f64,
    eta2: f64,
    /// 2 α_Π c0 h
    av_a2: f64,
    /// 2 β_Π h²
    av_beta2: f64,
    /// (2h)²
    r2_max: f64,
    /// (10⁻¹² h)²: the smallest r² the pair terms see
    r2_min: f64,
    /// Leave the fluid particle's own pressure term out with boundary particles at p ≤ 0
    dry_walls_passive: bool,
}

/// What the accumulated sums are multiplied by once per particle: the pair loop leaves out
/// α_d/h² from the kernel gradient (momentum, continuity) and α_d/3 from W/ρ̄ (XSPH).
fn rate_scale(k: &crate::core::kernel::CubicSpline) -> [f64; 5] {
    let cf = k.alpha_d() / (k.h * k.h);
    let xs = k.alpha_d() / 3.0;
    [cf, cf, cf, xs, xs]
}

/// WCSPH with its scratch arrays, sized once in `prepare`.
///
/// The method keeps its own copy of the state in cell-sorted order: fluid particles are binned
/// again at every step (`CellBins`, cells of h/2 × h), wall and dummy particles, which never move,
/// once. The pair loop sweeps cells, not neighbour lists: each fluid–fluid pair is met once
/// (forward half of the 9×5 cell block) and its terms are added to both particles, the
/// neighbour's side with contiguous vector loads and stores; each fluid–boundary pair is met from
/// the fluid side; the boundary–boundary part of the boundary continuity equation, fixed while
/// the boundary neither moves nor changes velocity, is summed once. Results go back to
/// `sys.particles` at the end of each step; `sys.nbrs` is not used.
pub struct Wcsph {
    params: WcsphParams,
    c0: f64,
    b: f64,
    simd: Simd,
    /// Fluid particles (indices into `sys.particles`) in storage order: the binning input.
    fluid_idx: Vec<u32>,
    /// The same for the boundary (wall and dummy) particles.
    boundary_idx: Vec<u32>,
    /// Slot of every particle of `sys.particles` in its sorted set (fluid or boundary).
    slot_of: Vec<u32>,
    fbins: Option<CellBins>,
    bbins: Option<CellBins>,
    // fluid, in this step's sorted order
    fl: Cols,
    forig: Vec<u32>,
    x0: Vec<f64>,
    y0: Vec<f64>,
    u0: Vec<f64>,
    v0: Vec<f64>,
    rho_n: Vec<f64>,
    fp: Vec<f64>,
    // boundary, in its fixed sorted order
    bd: Cols,
    borig: Vec<u32>,
    b_rho_n: Vec<f64>,
    b_drho: Vec<f64>,
    b_drho_fixed: Vec<f64>,
    bp: Vec<f64>,
    /// Ordered boundary–boundary neighbour entries (fixed).
    b_entries: u64,
    /// Cells with boundary particles in their 9×5 block.
    near_boundary: Vec<bool>,
    // accumulators: ax, ay, dρ, XSPH x, XSPH y of the fluid; dρ of the boundary
    acc: [Vec<f64>; 5],
    /// The fluid rates summed from the block windows (ax, ay, dρ, XSPH x, XSPH y).
    rates: [Vec<f64>; 5],
    bacc: Vec<f64>,
    blocks: [Block; BLOCKS],
}

impl Wcsph {
    /// A WCSPH method with these parameters.
    pub fn new(params: WcsphParams) -> Self {
        Self {
            params,
            c0: 0.0,
            b: 0.0,
            simd: Simd::detect(),
            fluid_idx: Vec::new(),
            boundary_idx: Vec::new(),
            slot_of: Vec::new(),
            fbins: None,
            bbins: None,
            fl: Cols::default(),
            forig: Vec::new(),
            x0: Vec::new(),
            y0: Vec::new(),
            u0: Vec::new(),
            v0: Vec::new(),
            rho_n: Vec::new(),
            fp: Vec::new(),
            bd: Cols::default(),
            borig: Vec::new(),
            b_rho_n: Vec::new(),
            b_drho: Vec::new(),
            b_drho_fixed: Vec::new(),
            bp: Vec::new(),
            b_entries: 0,
            near_boundary: Vec::new(),
            acc: Default::default(),
            rates: Default::default(),
            bacc: Vec::new(),
            blocks: [Block::default(); BLOCKS],
        }
    }

    /// Run the pair loop's build `simd` (the default is `Simd::detect()`).
    ///
    /// # Panics
    /// If this processor cannot run it.
    pub fn with_simd(mut self, simd: Simd) -> Self {
        assert!(simd.available(), "this processor cannot run the {simd:?} pair loop");
        self.simd = simd;
        self
    }

    /// The build of the pair loop in use.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// Sound speed in use (m/s), after `prepare`.
    pub fn c0(&self) -> f64 {
        self.c0
    }

    fn consts(&self, sys: &System) -> PairConsts {
        let k = sys.kernel;
        let h = k.h;
        PairConsts {
            inv_h: 1.0 / h,
            minus_half_h: -0.5 * h,
            eta2: self.params.eta2_over_h2 * h * h,
            av_a2: 2.0 * self.params.av_alpha * self.c0 * h,
            av_beta2: 2.0 * self.params.av_beta * h * h,
            r2_max: k.support() * k.support(),
            r2_min: (1e-12 * h) * (1e-12 * h),
            dry_walls_passive: !self.params.dry_walls_push,
        }
    }

    /// Bin and copy the boundary particles (wall and dummy), and sum the fixed
    /// boundary–boundary part of their continuity equation.
    fn setup_boundary(&mut self, sys: &System) {
        let p = &sys.particles;
        let bbins = self.bbins.as_mut().expect("prepared");
        let bidx = &mut self.boundary_idx;
        bidx.clear();
        bidx.extend((0..p.len() as u32).filter(|&i| p.kind[i as usize] != Kind::Fluid));
        let nb = bidx.len();
        bbins.bin(nb, |k| p.pos[bidx[k] as usize], false);
        self.borig.clear();
        self.borig.extend(bbins.order().iter().map(|&k| bidx[k as usize]));
        self.bd.reset(nb, sys.physics.rho0);
        for (k, &i) in self.borig.iter().enumerate() {
            let i = i as usize;
            self.slot_of[i] = k as u32;
            self.bd.x[k] = p.pos[i][0];
            self.bd.y[k] = p.pos[i][1];
            self.bd.u[k] = p.vel[i][0];
            self.bd.v[k] = p.vel[i][1];
            self.bd.mass[k] = p.mass[i];
        }
        for v in [&mut self.b_rho_n, &mut self.b_drho, &mut self.b_drho_fixed, &mut self.bp] {
            v.clear();
            v.resize(nb, 0.0);
        }
        let r2_max = sys.kernel.support().powi(2);
        let mut entries = 0u64;
        for k in 0..nb {
            let mut drho = 0.0;
            for (a, e) in bbins.runs_around_cell(bbins.slot_cell(k)) {
                for j in a..e {
                    let rx = self.bd.x[k] - self.bd.x[j];
                    let ry = self.bd.y[k] - self.bd.y[j];
                    let r2 = rx * rx + ry * ry;
                    if j == k || r2 >= r2_max {
                        continue;
                    }
                    entries += 1;
                    let (_, f) = sys.kernel.w_and_grad_factor(r2.sqrt());
                    let ur = (self.bd.u[k] - self.bd.u[j]) * rx + (self.bd.v[k] - self.bd.v[j]) * ry;
                    drho += self.bd.mass[j] * f * ur;
                }
            }
            self.b_drho_fixed[k] = drho;
        }
        self.b_entries = entries;
        self.near_boundary.clear();
        self.near_boundary
            .extend((0..bbins.cells()).map(|c| bbins.runs_around_cell(c).iter().any(|r| r.1 > r.0)));
        self.bacc.clear();
        self.bacc.resize(BLOCKS * (nb + PAD), 0.0);
    }

    /// Whether the boundary particles are where and as fast as `setup_boundary` saw them.
    fn boundary_unchanged(&self, sys: &System) -> bool {
        let p = &sys.particles;
        self.borig.iter().enumerate().all(|(k, &i)| {
            let i = i as usize;
            p.pos[i] == [self.bd.x[k], self.bd.y[k]] && p.vel[i] == [self.bd.u[k], self.bd.v[k]]
        })
    }

    /// Bin the fluid at the current positions, copy the state into sorted order (current and
    /// t^n), and lay out the blocks and their accumulator windows.
    fn gather(&mut self, sys: &System) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let p = &sys.particles;
        let fbins = self.fbins.as_mut().expect("prepared");
        let fidx = &self.fluid_idx;
        let nf = fidx.len();
        fbins.bin(nf, |k| p.pos[fidx[k] as usize], sys.threads > 1);
        for (s, (o, &k)) in self.forig.iter_mut().zip(fbins.order()).enumerate() {
            *o = fidx[k as usize];
            self.slot_of[*o as usize] = s as u32;
        }
        let forig = &self.forig;
        let fl = &mut self.fl;
        let one =
            |i: usize, x: &mut f64, y: &mut f64, u: &mut f64, v: &mut f64, rho: &mut f64, por2: &mut f64| {
                let r = p.rho[i];
                (*x, *y, *u, *v, *rho) = (p.pos[i][0], p.pos[i][1], p.vel[i][0], p.vel[i][1], r);
                *por2 = tait_pressure(r, rho0, b, gamma) / (r * r);
            };
        if sys.threads > 1 {
            fl.x[..nf]
                .par_iter_mut()
                .zip(&mut fl.y[..nf])
                .zip(&mut fl.u[..nf])
                .zip(&mut fl.v[..nf])
                .zip(&mut fl.rho[..nf])
                .zip(&mut fl.por2[..nf])
                .zip(forig)
                .with_min_len(512)
                .for_each(|((((((x, y), u), v), rho), por2), &i)| one(i as usize, x, y, u, v, rho, por2));
        } else {
            let it = fl.x[..nf]
                .iter_mut()
                .zip(&mut fl.y[..nf])
                .zip(&mut fl.u[..nf])
                .zip(&mut fl.v[..nf])
                .zip(&mut fl.rho[..nf])
                .zip(&mut fl.por2[..nf])
                .zip(forig);
            for ((((((x, y), u), v), rho), por2), &i) in it {
                one(i as usize, x, y, u, v, rho, por2);
            }
        }
        for (m, &i) in fl.mass[..nf].iter_mut().zip(forig) {
            *m = p.mass[i as usize];
        }
        self.x0.copy_from_slice(&self.fl.x[..nf]);
        self.y0.copy_from_slice(&self.fl.y[..nf]);
        self.u0.copy_from_slice(&self.fl.u[..nf]);
        self.v0.copy_from_slice(&self.fl.v[..nf]);
        self.rho_n.copy_from_slice(&self.fl.rho[..nf]);
        for (k, &i) in self.borig.iter().enumerate() {
            let r = p.rho[i as usize];
            self.bd.rho[k] = r;
            self.bd.por2[k] = tait_pressure(r, rho0, b, gamma) / (r * r);
            self.b_rho_n[k] = r;
        }
        // blocks of equal particle count; windows reach as far as the block's sweep writes
        let bbins = self.bbins.as_ref().expect("prepared");
        let nb = self.borig.len();
        let (mut off, mut boff) = (0, 0);
        for bi in 0..BLOCKS {
            let (a, e) = (bi * nf / BLOCKS, (bi + 1) * nf / BLOCKS);
            let blk = &mut self.blocks[bi];
            *blk = Block { a, e, wend: a, off, ba: 0, be: 0, boff, first: bi };
            if e > a {
                let (c0, c1) = (fbins.slot_cell(a), fbins.slot_cell(e - 1));
                blk.wend = (fbins.forward_extent(c1) + PAD).min(nf + PAD);
                let (ba, be) = bbins.slots_around_cells(c0, c1);
                blk.ba = ba;
                blk.be = (be + PAD).min(nb + PAD);
            }
            off += blk.wend - blk.a;
            boff += blk.be - blk.ba;
        }
        for bi in 0..BLOCKS {
            let a = self.blocks[bi].a;
            self.blocks[bi].first = (0..bi).find(|&c| self.blocks[c].wend > a).unwrap_or(bi);
        }
    }

    /// Sweep every block's pairs into its windows; returns the ordered neighbour entries
    /// (pairs closer than 2h, counted both ways) if `count`, else 0.
    fn rates(&mut self, sys: &System, count: bool) -> u64 {
        let sweep = Sweep {
            k: self.consts(sys),
            f: self.fl.view(),
            b: self.bd.view(),
            fbins: self.fbins.as_ref().expect("prepared"),
            bbins: self.bbins.as_ref().expect("prepared"),
            near_boundary: &self.near_boundary,
            simd: self.simd,
            count,
        };
        let blocks = &self.blocks;
        let [a0, a1, a2, a3, a4] = &mut self.acc;
        let lens: [usize; BLOCKS] = std::array::from_fn(|b| blocks[b].wend - blocks[b].a);
        let blens: [usize; BLOCKS] = std::array::from_fn(|b| blocks[b].be - blocks[b].ba);
        let mut w0 = split_blocks(a0, &lens).into_iter();
        let mut w1 = split_blocks(a1, &lens).into_iter();
        let mut w2 = split_blocks(a2, &lens).into_iter();
        let mut w3 = split_blocks(a3, &lens).into_iter();
        let mut w4 = split_blocks(a4, &lens).into_iter();
        let mut wb = split_blocks(&mut self.bacc, &blens).into_iter();
        let mut outs: [BlockOut; BLOCKS] = std::array::from_fn(|_| BlockOut {
            acc: [
                w0.next().unwrap(),
                w1.next().unwrap(),
                w2.next().unwrap(),
                w3.next().unwrap(),
                w4.next().unwrap(),
            ],
            bacc: wb.next().unwrap(),
            entries: 0.0,
        });
        if sys.threads > 1 {
            outs.par_iter_mut().enumerate().for_each(|(b, o)| sweep.block(&blocks[b], o));
        } else {
            for (b, o) in outs.iter_mut().enumerate() {
                sweep.block(&blocks[b], o);
            }
        }
        outs.iter().map(|o| o.entries).sum::<f64>() as u64
    }

    /// Set ρ, u, x to `(ρ, u, x)^n + factor · rates` from the block windows, clamp the
    /// boundary densities and update the Tait pressure; `write_back` copies the state to
    /// `sys.particles`.
    fn advance(&mut self, sys: &mut System, factor: f64, write_back: bool) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let clamp = self.params.clamp_boundary_density;
        let g = sys.body_force.at(sys.t);
        let nb = self.borig.len();
        // boundary, in chunks: the block windows in block order, scaled, plus the fixed part
        let (blocks, bacc, fixed, rho_n) = (&self.blocks, &self.bacc, &self.b_drho_fixed, &self.b_rho_n);
        let cf = rate_scale(&sys.kernel)[2];
        let one_chunk =
            |start: usize, drho: &mut [f64], rho: &mut [f64], por2: &mut [f64], pr: &mut [f64]| {
                let end = start + drho.len();
                drho.fill(0.0);
                for blk in blocks {
                    let (a, e) = (blk.ba.max(start), blk.be.min(end));
                    if e > a {
                        let w = &bacc[blk.boff + a - blk.ba..blk.boff + e - blk.ba];
                        for (d, &x) in drho[a - start..e - start].iter_mut().zip(w) {
                            *d += x;
                        }
                    }
                }
                for (k, (((d, r), q), p)) in
                    drho.iter_mut().zip(rho.iter_mut()).zip(por2.iter_mut()).zip(pr).enumerate()
                {
                    *d = fixed[start + k] + cf * *d;
                    let mut x = rho_n[start + k] + factor * *d;
                    if clamp && x < rho0 {
                        x = rho0;
                    }
                    let pp = tait_pressure(x, rho0, b, gamma);
                    (*r, *q, *p) = (x, pp / (x * x), pp);
                }
            };
        const CHUNK: usize = 1024;
        let (drho, rho, por2, pr) =
            (&mut self.b_drho[..nb], &mut self.bd.rho[..nb], &mut self.bd.por2[..nb], &mut self.bp[..nb]);
        if sys.threads > 1 {
            drho.par_chunks_mut(CHUNK)
                .zip(rho.par_chunks_mut(CHUNK))
                .zip(por2.par_chunks_mut(CHUNK))
                .zip(pr.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (((d, r), q), p))| one_chunk(c * CHUNK, d, r, q, p));
        } else {
            one_chunk(0, drho, rho, por2, pr);
        }
        // fluid, block by block
        self.advance_fluid(sys, factor, g);
        if write_back {
            let (fl, bd, fp, bp, slot_of) = (&self.fl, &self.bd, &self.fp, &self.bp, &self.slot_of);
            let p = &mut sys.particles;
            let kind = &p.kind;
            let one = |i: usize, pos: &mut [f64; 2], vel: &mut [f64; 2], rho: &mut f64, pres: &mut f64| {
                let s = slot_of[i] as usize;
                if kind[i] == Kind::Fluid {
                    *pos = [fl.x[s], fl.y[s]];
                    *vel = [fl.u[s], fl.v[s]];
                    *rho = fl.rho[s];
                    *pres = fp[s];
                } else {
                    *rho = bd.rho[s];
                    *pres = bp[s];
                }
            };
            let it = p.pos.iter_mut().zip(p.vel.iter_mut()).zip(p.rho.iter_mut()).zip(p.p.iter_mut());
            if sys.threads > 1 {
                p.pos
                    .par_iter_mut()
                    .zip(p.vel.par_iter_mut())
                    .zip(p.rho.par_iter_mut())
                    .zip(p.p.par_iter_mut())
                    .enumerate()
                    .with_min_len(1024)
                    .for_each(|(i, (((pos, vel), rho), pres))| one(i, pos, vel, rho, pres));
            } else {
                for (i, (((pos, vel), rho), pres)) in it.enumerate() {
                    one(i, pos, vel, rho, pres);
                }
            }
        }
    }

    /// The fluid part of `advance`, block by block.
    fn advance_fluid(&mut self, sys: &System, factor: f64, g: [f64; 2]) {
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let eps = self.params.xsph_eps;
        let blocks = &self.blocks;
        let acc = &self.acc;
        let lens: [usize; BLOCKS] = std::array::from_fn(|bi| blocks[bi].e - blocks[bi].a);
        let mut x = split_blocks(&mut self.fl.x, &lens).into_iter();
        let mut y = split_blocks(&mut self.fl.y, &lens).into_iter();
        let mut u = split_blocks(&mut self.fl.u, &lens).into_iter();
        let mut v = split_blocks(&mut self.fl.v, &lens).into_iter();
        let mut rho = split_blocks(&mut self.fl.rho, &lens).into_iter();
        let mut por2 = split_blocks(&mut self.fl.por2, &lens).into_iter();
        let mut pr = split_blocks(&mut self.fp, &lens).into_iter();
        let mut parts: [[&mut [f64]; 7]; BLOCKS] = std::array::from_fn(|_| {
            [
                x.next().unwrap(),
                y.next().unwrap(),
                u.next().unwrap(),
                v.next().unwrap(),
                rho.next().unwrap(),
                por2.next().unwrap(),
                pr.next().unwrap(),
            ]
        });
        let [q0, q1, q2, q3, q4] = &mut self.rates;
        let mut r0 = split_blocks(q0, &lens).into_iter();
        let mut r1 = split_blocks(q1, &lens).into_iter();
        let mut r2 = split_blocks(q2, &lens).into_iter();
        let mut r3 = split_blocks(q3, &lens).into_iter();
        let mut r4 = split_blocks(q4, &lens).into_iter();
        let mut rates: [[&mut [f64]; 5]; BLOCKS] = std::array::from_fn(|_| {
            [
                r0.next().unwrap(),
                r1.next().unwrap(),
                r2.next().unwrap(),
                r3.next().unwrap(),
                r4.next().unwrap(),
            ]
        });
        let (x0, y0, u0, v0, rho_n) = (&self.x0, &self.y0, &self.u0, &self.v0, &self.rho_n);
        let simd = self.simd;
        let scale = rate_scale(&sys.kernel);
        let one_block = |bi: usize, part: &mut [&mut [f64]; 7], rates: &mut [&mut [f64]; 5]| {
            let blk = &blocks[bi];
            let r = blk.a..blk.e;
            let n_state = [&x0[r.clone()], &y0[r.clone()], &u0[r.clone()], &v0[r.clone()], &rho_n[r]];
            let upd = Update { factor, g, eps, rho0, b, gamma, scale };
            #[cfg(target_arch = "x86_64")]
            if simd != Simd::Portable {
                // SAFETY: the processor has AVX2 (`simd` is Avx2 or Avx512 only where it does)
                unsafe { upd.run_avx2(bi, blocks, acc, rates, part, n_state) };
                return;
            }
            upd.run(bi, blocks, acc, rates, part, n_state);
        };
        if sys.threads > 1 {
            parts
                .par_iter_mut()
                .zip(rates.par_iter_mut())
                .enumerate()
                .for_each(|(bi, (p, r))| one_block(bi, p, r));
        } else {
            for (bi, (p, r)) in parts.iter_mut().zip(rates.iter_mut()).enumerate() {
                one_block(bi, p, r);
            }
        }
    }
}

/// The fluid update of `advance` for one block: the rates from the block windows, then
/// (ρ, u, x) = (ρ, u, x)^n + factor · rates, then p and p/ρ².
struct Update {
    factor: f64,
    g: [f64; 2],
    eps: f64,
    rho0: f64,
    b: f64,
    gamma: f64,
    /// `rate_scale`
    scale: [f64; 5],
}

impl Update {
    /// Block `bi`: `rates` (ax, ay, dρ, XSPH x, XSPH y, scratch) summed from every window
    /// `acc` of `blocks` that holds a slot of the block, in block order; `state` = x, y, u, v,
    /// ρ, p/ρ², p and `n` = x, y, u, v, ρ at t^n of the block. Plain arithmetic (no fused
    /// multiply–adds), so the AVX2 build gives the same numbers.
    #[inline(always)]
    fn run(
        &self,
        bi: usize,
        blocks: &[Block; BLOCKS],
        acc: &[Vec<f64>; 5],
        rates: &mut [&mut [f64]; 5],
        state: &mut [&mut [f64]; 7],
        n: [&[f64]; 5],
    ) {
        let blk = &blocks[bi];
        for (q, rq) in rates.iter_mut().enumerate() {
            rq.fill(0.0);
            for w in &blocks[blk.first..=bi] {
                let len = w.wend.min(blk.e).saturating_sub(blk.a);
                let from = w.off + blk.a - w.a;
                for (r, a) in rq[..len].iter_mut().zip(&acc[q][from..from + len]) {
                    *r += a;
                }
            }
        }
        let [x, y, u, v, rho, por2, pr] = state;
        let len = x.len();
        let (y, u, v, rho, por2, pr) =
            (&mut y[..len], &mut u[..len], &mut v[..len], &mut rho[..len], &mut por2[..len], &mut pr[..len]);
        let [ax, ay, drho, xsx, xsy] = rates;
        let [ax, ay, drho, xsx, xsy] = [&ax[..len], &ay[..len], &drho[..len], &xsx[..len], &xsy[..len]];
        let [x0, y0, u0, v0, rho_n] = n.map(|r| &r[..len]);
        let Update { factor, g, eps, rho0, b, gamma, scale } = *self;
        // the pair loop's sums times what it left out
        let [s0, s1, s2, s3, s4] = scale;
        // `tait_pressure`, with its γ = 7 branch taken out of the loop
        if gamma == 7.0 {
            for t in 0..len {
                let dpx = u[t] + eps * (xsx[t] * s3);
                let dpy = v[t] + eps * (xsy[t] * s4);
                let rr = rho_n[t] + factor * (drho[t] * s2);
                u[t] = u0[t] + factor * (ax[t] * s0 + g[0]);
                v[t] = v0[t] + factor * (ay[t] * s1 + g[1]);
                x[t] = x0[t] + factor * dpx;
                y[t] = y0[t] + factor * dpy;
                let xr = rr * (1.0 / rho0);
                let x2 = xr * xr;
                let pp = b * (x2 * x2 * x2 * xr - 1.0);
                rho[t] = rr;
                por2[t] = pp / (rr * rr);
                pr[t] = pp;
            }
        } else {
            for t in 0..len {
                let dpx = u[t] + eps * (xsx[t] * s3);
                let dpy = v[t] + eps * (xsy[t] * s4);
                let rr = rho_n[t] + factor * (drho[t] * s2);
                u[t] = u0[t] + factor * (ax[t] * s0 + g[0]);
                v[t] = v0[t] + factor * (ay[t] * s1 + g[1]);
                x[t] = x0[t] + factor * dpx;
                y[t] = y0[t] + factor * dpy;
                let pp = tait_pressure(rr, rho0, b, gamma);
                rho[t] = rr;
                por2[t] = pp / (rr * rr);
                pr[t] = pp;
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(
        &self,
        bi: usize,
        blocks: &[Block; BLOCKS],
        acc: &[Vec<f64>; 5],
        rates: &mut [&mut [f64]; 5],
        state: &mut [&mut [f64]; 7],
        n: [&[f64]; 5],
    ) {
        self.run(bi, blocks, acc, rates, state, n)
    }
}

/// Split `v` into consecutive pieces of the given lengths (the rest is dropped).
fn split_blocks<'a>(v: &'a mut [f64], lens: &[usize; BLOCKS]) -> [&'a mut [f64]; BLOCKS] {
    let mut rest = v;
    std::array::from_fn(|b| {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(lens[b]);
        rest = tail;
        head
    })
}

/// What one block of the sweep writes.
struct BlockOut<'a> {
    /// Fluid windows: ax, ay, dρ, XSPH x, XSPH y.
    acc: [&'a mut [f64]; 5],
    /// Boundary window: dρ.
    bacc: &'a mut [f64],
    /// Ordered neighbour entries met.
    entries: f64,
}

/// Read-only inputs of the sweep.
struct Sweep<'a> {
    k: PairConsts,
    f: ColsRef<'a>,
    b: ColsRef<'a>,
    fbins: &'a CellBins,
    bbins: &'a CellBins,
    /// Cells with boundary particles in their 9×5 block.
    near_boundary: &'a [bool],
    /// Which build of the pair loop runs.
    simd: Simd,
    /// Count the pairs closer than 2h (for the neighbour-pairs figure; once per step).
    count: bool,
}

/// The pair-term constants as vectors.
#[derive(Clone, Copy)]
struct VConsts<V> {
    inv_h: V,
    minus_half_h: V,
    eta2: V,
    minus_av_a2: V,
    av_beta2: V,
    r2_max: V,
    zero: V,
    one: V,
    two: V,
    minus_two: V,
    four: V,
    three_halves: V,
    r2_min: V,
    min_positive: V,
}

impl<V: F64x4> VConsts<V> {
    #[inline(always)]
    fn new(k: &PairConsts) -> Self {
        Self {
            inv_h: V::splat(k.inv_h),
            minus_half_h: V::splat(k.minus_half_h),
            eta2: V::splat(k.eta2),
            minus_av_a2: V::splat(-k.av_a2),
            av_beta2: V::splat(k.av_beta2),
            r2_max: V::splat(k.r2_max),
            zero: V::splat(0.0),
            one: V::splat(1.0),
            two: V::splat(2.0),
            minus_two: V::splat(-2.0),
            four: V::splat(4.0),
            three_halves: V::splat(1.5),
            r2_min: V::splat(k.r2_min),
            min_positive: V::splat(f64::MIN_POSITIVE),
        }
    }
}

/// The fluid particle whose row the sweep is on, in every lane.
#[derive(Clone, Copy)]
struct Me<V> {
    x: V,
    y: V,
    u: V,
    v: V,
    rho: V,
    por2: V,
    mass: V,
}

/// The pair terms shared by both particles of a pair, one lane per neighbour.
struct Terms<V> {
    rx: V,
    ry: V,
    ux: V,
    uy: V,
    /// (∂W/∂r)/r over α_d/h², zero in dead lanes
    f: V,
    /// u_ij · r_ij
    ur: V,
    /// p_i/ρi² + p_j/ρj² + Π_ij
    coef: V,
    /// p_j/ρj²
    por2j: V,
    /// 1/(ρi + ρj)
    inv_rs: V,
    /// max(2 − q, 0) and max(1 − q, 0), for W
    t2: V,
    t1: V,
    /// r², clamped
    r2: V,
}

/// Eqs. (6)–(9) for particle `me` and the four slots from `j` of `o`; `live` is 0 in lanes
/// past the end of the run. One square root and one reciprocal give r, 1/r, 1/(r² + η²) and
/// 1/(ρi + ρj).
///
/// # Safety
/// `j + 4 <= ` the length of every column of `o`.
#[inline(always)]
unsafe fn terms<V: F64x4>(c: &VConsts<V>, me: &Me<V>, o: &ColsRef, j: usize, live: V) -> Terms<V> {
    // SAFETY: the caller's contract
    let (xj, yj, uj, vj, rhoj, por2j) = unsafe {
        (
            V::load(o.x, j),
            V::load(o.y, j),
            V::load(o.u, j),
            V::load(o.v, j),
            V::load(o.rho, j),
            V::load(o.por2, j),
        )
    };
    let rx = me.x - xj;
    let ry = me.y - yj;
    let ux = me.u - uj;
    let uy = me.v - vj;
    // r² is clamped before √ and 1/√: coincident particles stay finite (and take the inner
    // branch of the kernel, which needs no 1/r)
    let r2 = rx.mul_add(rx, ry * ry).max(c.r2_min);
    let rs = me.rho + rhoj;
    let d2 = r2 + c.eta2;
    let (r, inv_r, inv_d2rs) = V::sqrt_recips(r2, d2 * rs);
    let q = r * c.inv_h;
    let t2 = (c.two - q).max(c.zero);
    let t1 = (c.one - q).max(c.zero);
    let inv_d2 = inv_d2rs * rs;
    let inv_rs = inv_d2rs * d2;
    // the kernel gradient factor over α_d/h² (`rate_scale` puts it back once per particle):
    // 1.5q − 2 inside q < 1, −t2²/(2q) outside
    let inner = q.mul_add(c.three_halves, c.minus_two);
    let outer = t2 * t2 * (inv_r * c.minus_half_h);
    let f = q.lt_select(c.one, inner, outer) * live;
    let ur = ux.mul_add(rx, uy * ry);
    // Π_ij = (−α c0 μ + β μ²)/ρ̄ with μ = h min(u·r, 0)/(r² + η²), ρ̄ = (ρi + ρj)/2:
    // μ' (β' μ' − α') / (ρi + ρj) with μ' = min(u·r, 0)/(r² + η²), β' = 2βh², α' = 2αc0h
    let mu = ur.min(c.zero) * inv_d2;
    let pi = c.av_beta2.mul_add(mu, c.minus_av_a2) * mu * inv_rs;
    let coef = me.por2 + por2j + pi;
    Terms { rx, ry, ux, uy, f, ur, coef, por2j, inv_rs, t2, t1, r2 }
}

/// `o[jw..jw + 4] += m · v`.
///
/// # Safety
/// `jw + 4 <= o.len()`.
#[inline(always)]
unsafe fn add_into<V: F64x4>(o: &mut [f64], jw: usize, m: V, v: V) {
    // SAFETY: the caller's contract
    unsafe { m.mul_add(v, V::load(o, jw)).store(o, jw) }
}

/// The lane accumulators of the particle whose row the sweep is on: ax, ay, dρ, XSPH x,
/// XSPH y, and the neighbour entries met.
#[derive(Clone, Copy)]
struct Acc<V>([V; 6]);

impl Sweep<'_> {
    /// Sweep block `blk` into `out` (zeroed here): the AVX2 + FMA build where the processor
    /// has them (checked once per run), else the portable one. Both give the same numbers up
    /// to the rounding of fused multiply–adds.
    fn block(&self, blk: &Block, out: &mut BlockOut) {
        #[cfg(target_arch = "x86_64")]
        match self.simd {
            // SAFETY: `simd` is Avx512 / Avx2 only where the processor reports those features.
            Simd::Avx512 => return unsafe { self.block_avx512(blk, out) },
            Simd::Avx2 => return unsafe { self.block_avx2(blk, out) },
            Simd::Portable => {}
        }
        self.block_with::<simd::Portable>(blk, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f")]
    unsafe fn block_avx512(&self, blk: &Block, out: &mut BlockOut) {
        self.block_with::<simd::Avx512>(blk, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn block_avx2(&self, blk: &Block, out: &mut BlockOut) {
        self.block_with::<simd::Avx2>(blk, out)
    }

    #[inline(always)]
    fn block_with<V: F64x4>(&self, blk: &Block, out: &mut BlockOut) {
        for a in out.acc.iter_mut() {
            a.fill(0.0);
        }
        out.bacc.fill(0.0);
        let c = VConsts::<V>::new(&self.k);
        let (f, b) = (&self.f, &self.b);
        // every load below is within these lengths (see the asserts on each run)
        assert!(V::LANES <= PAD);
        let nf = f.x.len() - PAD;
        let nb = b.x.len() - PAD;
        for col in [f.y, f.u, f.v, f.rho, f.por2, f.mass] {
            assert_eq!(col.len(), nf + PAD);
        }
        for col in [b.y, b.u, b.v, b.rho, b.por2, b.mass] {
            assert_eq!(col.len(), nb + PAD);
        }
        let wlen = out.acc[0].len();
        assert!(out.acc.iter().all(|a| a.len() == wlen));
        let mut hits = V::splat(0.0);
        let blen = out.bacc.len();
        // the slots and window entries the per-particle code below reads without checks
        assert!(blk.e <= nf && blk.e - blk.a <= wlen);
        let mut s = blk.a;
        while s < blk.e {
            // the slots of one cell share their candidate runs, but for the start of the first
            let (cx, cy) = self.fbins.slot_xy(s);
            let cell = self.fbins.slot_cell(s);
            let cell_end = self.fbins.cell_slots(cell).1.min(blk.e);
            let runs = self.fbins.forward_runs(s);
            // every run ends at or before the last particle, and its last vector stays inside
            // the padding and the block's window (one branch-free check per cell)
            let ok = runs.iter().fold(true, |ok, &(ra, rb)| {
                ok & ((ra >= rb) | ((ra > s) & (rb <= nf) & (rb + V::LANES <= blk.a + wlen + 1)))
            });
            assert!(ok, "a candidate run leaves the columns or the window");
            if self.near_boundary[cell] {
                let bruns = self.bbins.runs_around(cx, cy);
                let ok = bruns.iter().fold(true, |ok, &(ra, rb)| {
                    ok & ((ra >= rb) | ((ra >= blk.ba) & (rb <= nb) & (rb + V::LANES <= blk.ba + blen + 1)))
                });
                assert!(ok, "a boundary run leaves the columns or the window");
                for s in s..cell_end {
                    // SAFETY: s < blk.e, and the runs are checked above
                    unsafe { self.slot(&c, s, runs, &bruns, blk, out, &mut hits) };
                }
            } else {
                for s in s..cell_end {
                    // SAFETY: as above
                    unsafe { self.slot(&c, s, runs, &[], blk, out, &mut hits) };
                }
            }
            s = cell_end;
        }
        // each pair met once is two ordered entries
        out.entries = 2.0 * hits.sum();
    }

    /// The pairs of fluid slot `s` with its cell's candidate runs `runs` (the first cut to
    /// the slots after `s`) and boundary runs `bruns`.
    ///
    /// # Safety
    /// `blk.a <= s < blk.e` with `blk.e` within the fluid columns and `blk.e − blk.a` within
    /// the window; the runs as checked in `block_with`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn slot<V: F64x4>(
        &self,
        c: &VConsts<V>,
        s: usize,
        mut runs: [(usize, usize); 3],
        bruns: &[(usize, usize)],
        blk: &Block,
        out: &mut BlockOut,
        hits: &mut V,
    ) {
        let f = &self.f;
        // SAFETY: s < blk.e <= the fluid column length (the caller's contract)
        let me = unsafe {
            Me {
                x: V::splat(*f.x.get_unchecked(s)),
                y: V::splat(*f.y.get_unchecked(s)),
                u: V::splat(*f.u.get_unchecked(s)),
                v: V::splat(*f.v.get_unchecked(s)),
                rho: V::splat(*f.rho.get_unchecked(s)),
                por2: V::splat(*f.por2.get_unchecked(s)),
                mass: V::splat(*f.mass.get_unchecked(s)),
            }
        };
        runs[0].0 = s + 1;
        let mut acc = Acc([V::splat(0.0); 6]);
        for &(ra, rb) in &runs {
            let mut j = ra;
            while j < rb {
                // SAFETY: j + LANES <= rb − 1 + LANES <= nf + PAD (columns) and
                // j − a + LANES <= wlen (windows), by the checks in `block_with`
                unsafe { self.fluid_vector(c, &me, j, j - blk.a, V::live(j, rb), &mut acc, out) };
                j += V::LANES;
            }
        }
        for &(ra, rb) in bruns {
            let mut j = ra;
            while j < rb {
                // SAFETY: as for the fluid runs, with the boundary columns and window
                unsafe { self.boundary_vector(c, &me, j, j - blk.ba, V::live(j, rb), &mut acc, out) };
                j += V::LANES;
            }
        }
        let t = s - blk.a;
        for (o, a) in out.acc.iter_mut().zip(&acc.0[..5]) {
            // SAFETY: t < blk.e − blk.a <= the window length (the caller's contract)
            unsafe { *o.get_unchecked_mut(t) += a.sum() };
        }
        *hits = *hits + acc.0[5];
    }

    /// One fluid–fluid vector: both sides, the neighbours' into the window from `jw`.
    ///
    /// # Safety
    /// `j + LANES <=` the fluid column length, `jw + LANES <=` the window length.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn fluid_vector<V: F64x4>(
        &self,
        c: &VConsts<V>,
        me: &Me<V>,
        j: usize,
        jw: usize,
        live: V,
        acc: &mut Acc<V>,
        out: &mut BlockOut,
    ) {
        // SAFETY: the caller's contract
        let (t, mj) = unsafe { (terms(c, me, &self.f, j, live), V::load(self.f.mass, j)) };
        let sf = t.coef * t.f;
        // W over α_d/6, over 2ρ̄ (`rate_scale` puts both back)
        let w = c.four.neg_mul_add(t.t1 * t.t1 * t.t1, t.t2 * t.t2 * t.t2) * live;
        let wr = w * t.inv_rs;
        let side = [sf * t.rx, sf * t.ry, t.f * t.ur, wr * t.ux, wr * t.uy];
        let a = &mut acc.0;
        a[0] = mj.neg_mul_add(side[0], a[0]);
        a[1] = mj.neg_mul_add(side[1], a[1]);
        a[2] = mj.mul_add(side[2], a[2]);
        a[3] = mj.neg_mul_add(side[3], a[3]);
        a[4] = mj.neg_mul_add(side[4], a[4]);
        if self.count {
            // live lanes closer than 2h
            a[5] = a[5].add_where_lt(t.r2, c.r2_max, live);
        }
        // the neighbours' side: ∇_j W_ji = −∇_i W_ij and u_ji = −u_ij
        for (o, v) in out.acc.iter_mut().zip(side) {
            // SAFETY: the caller's contract
            unsafe { add_into(o, jw, me.mass, v) };
        }
    }

    /// One fluid–boundary vector: momentum and continuity of the fluid particle, continuity
    /// of the boundary particles into the boundary window from `jw`.
    ///
    /// # Safety
    /// `j + LANES <=` the boundary column length, `jw + LANES <=` the boundary window length.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn boundary_vector<V: F64x4>(
        &self,
        c: &VConsts<V>,
        me: &Me<V>,
        j: usize,
        jw: usize,
        live: V,
        acc: &mut Acc<V>,
        out: &mut BlockOut,
    ) {
        // SAFETY: the caller's contract
        let (t, mj) = unsafe { (terms(c, me, &self.b, j, live), V::load(self.b.mass, j)) };
        let coef = if self.k.dry_walls_passive {
            // p_j ≤ 0 (below the smallest normal positive p/ρ²): without p_i/ρi²
            t.por2j.lt_select(c.min_positive, t.coef - me.por2, t.coef)
        } else {
            t.coef
        };
        let sf = coef * t.f;
        let dr = t.f * t.ur;
        let a = &mut acc.0;
        a[0] = mj.neg_mul_add(sf * t.rx, a[0]);
        a[1] = mj.neg_mul_add(sf * t.ry, a[1]);
        a[2] = mj.mul_add(dr, a[2]);
        if self.count {
            // live lanes closer than 2h
            a[5] = a[5].add_where_lt(t.r2, c.r2_max, live);
        }
        // SAFETY: the caller's contract
        unsafe { add_into(out.bacc, jw, me.mass, dr) };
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
        // the case sets hydrostatic pressure; turn it into the matching Tait density
        let (rho0, b, gamma) = (sys.physics.rho0, self.b, self.params.gamma);
        let clamp = self.params.clamp_boundary_density;
        let p = &mut sys.particles;
        for i in 0..n {
            let mut r = tait_density(p.p[i], rho0, b, gamma);
            if p.kind[i] != Kind::Fluid && clamp && r < rho0 {
                r = rho0;
            }
            p.rho[i] = r;
            p.p[i] = tait_pressure(r, rho0, b, gamma);
        }
        // the bins cover the same box as the system's grid
        let r = sys.kernel.support();
        let margin = 2.0 * r;
        let (lo, hi) = sys.domain;
        let (lo, hi) = ([lo[0] - margin, lo[1] - margin], [hi[0] + margin, hi[1] + margin]);
        let (fbins, bbins) = (CellBins::new(lo, hi, r), CellBins::new(lo, hi, r));
        // the boundary flags and runs are looked up by the fluid's cell indices
        assert!(fbins.same_grid(&bbins));
        (self.fbins, self.bbins) = (Some(fbins), Some(bbins));
        self.slot_of.clear();
        self.slot_of.resize(n, 0);
        self.fluid_idx.clear();
        self.fluid_idx.extend((0..n as u32).filter(|&i| sys.particles.kind[i as usize] == Kind::Fluid));
        let nf = self.fluid_idx.len();
        self.fl.reset(nf, rho0);
        self.forig.clear();
        self.forig.resize(nf, 0);
        for v in [&mut self.x0, &mut self.y0, &mut self.u0, &mut self.v0, &mut self.rho_n, &mut self.fp] {
            v.clear();
            v.resize(nf, 0.0);
        }
        for a in &mut self.acc {
            a.clear();
            a.resize(BLOCKS * (nf + PAD), 0.0);
        }
        for r in &mut self.rates {
            r.clear();
            r.resize(nf, 0.0);
        }
        self.setup_boundary(sys);
        Ok(())
    }

    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        let mut info = StepInfo::default();
        let t0 = Instant::now();
        if !self.boundary_unchanged(sys) {
            self.setup_boundary(sys);
        }
        self.gather(sys);
        info.t_neighbours = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        // stage 1: rates at t^n, advance to t^{n+1/2}
        let entries = self.rates(sys, true);
        sys.neighbour_entries += entries + self.b_entries;
        let half = 0.5 * dt;
        self.advance(sys, half, false);
        let t_start = sys.t;
        sys.t = t_start + half;
        // stage 2: rates at t^{n+1/2} (same bins), full step from t^n
        self.rates(sys, false);
        sys.t = t_start + half;
        self.advance(sys, dt, true);
        sys.t = t_start + dt;
        info.t_assembly = t1.elapsed().as_secs_f64();
        Ok(info)
    }
}
