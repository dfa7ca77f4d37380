//! Pair sums over a particle's neighbour list in batches, so that the kernel evaluations vectorise: the
//! neighbours' data are gathered into fixed-size lanes, the kernel factors are computed over the lanes in
//! the branch-free forms of `kernel.rs` (`w_select`, `grad_factor_select`: the same bits as `w` and
//! `grad_factor`), and the sums are then accumulated one neighbour after the other in list order. So each
//! sum has the bits of the plain scalar loop over the list, in every vector build (the builds differ only
//! in how wide the lane loops run; Rust does not contract a·b + c into an FMA).
//!
//! Used by the projection step's hot loops: the viscous term of the prediction ([`ViscousSum`], which keeps
//! its division in the lanes too), ρ* ([`summation_density`]) and, through [`for_each_pair`], ∇·u*, the SPH
//! Laplacian rows, the pressure gradient and the shift. Imports core only.

use super::kernel::CubicSpline;
use super::simd::Simd;

/// Neighbours per batch. Lanes past the end of a list hold r = 0 (and, in the viscous sum, a zero
/// coefficient): their kernel factors are finite (the selected piece at q = 0 is the inner one) and they
/// are never accumulated.
const BATCH: usize = 16;

/// What the viscous sum reads.
#[derive(Debug, Clone, Copy)]
pub struct ViscousSum<'a> {
    /// Positions (m).
    pub pos: &'a [[f64; 2]],
    /// Velocities (m/s).
    pub vel: &'a [[f64; 2]],
    /// Per-particle coefficient c_j of the sum (2 m_j ν/ρ0 in the projection step).
    pub coef: &'a [f64],
    /// The kernel.
    pub kernel: CubicSpline,
    /// η² (m²), the regularisation of 1/r².
    pub eta2: f64,
}

impl ViscousSum<'_> {
    /// Σ_j c_j F_ij r_ij²/(r_ij² + η²) (u_i − u_j) over `list` (Morris et al. 1997's laminar term with
    /// r·∇W = F r²), F = (∂W/∂r)/r, in list order: the bits of that scalar loop.
    #[inline]
    pub fn at(&self, i: usize, list: &[u32], simd: Simd) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        if simd != Simd::Portable && simd.available() {
            // SAFETY: the processor has AVX2 and FMA (checked just above)
            return unsafe { self.at_avx2(i, list) };
        }
        let _ = simd;
        self.at_lanes(i, list)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn at_avx2(&self, i: usize, list: &[u32]) -> [f64; 2] {
        self.at_lanes(i, list)
    }

    #[inline(always)]
    fn at_lanes(&self, i: usize, list: &[u32]) -> [f64; 2] {
        let (pos, vel, k) = (self.pos, self.vel, self.kernel);
        let (xi, ui) = (pos[i], vel[i]);
        let mut a = [0.0; 2];
        for chunk in list.chunks(BATCH) {
            let (mut r2, mut cj) = ([0.0; BATCH], [0.0; BATCH]);
            for (t, &j) in chunk.iter().enumerate() {
                let j = j as usize;
                let r = [xi[0] - pos[j][0], xi[1] - pos[j][1]];
                r2[t] = r[0] * r[0] + r[1] * r[1];
                cj[t] = self.coef[j];
            }
            let mut c = [0.0; BATCH];
            for t in 0..BATCH {
                let f = k.grad_factor_select(r2[t].sqrt());
                c[t] = cj[t] * f * r2[t] / (r2[t] + self.eta2);
            }
            for (t, &j) in chunk.iter().enumerate() {
                let j = j as usize;
                a[0] += c[t] * (ui[0] - vel[j][0]);
                a[1] += c[t] * (ui[1] - vel[j][1]);
            }
        }
        a
    }
}

/// The summation density m_i W(0) + Σ_j m_j W_ij over `list`, in list order: the bits of that scalar loop.
#[inline]
pub fn summation_density(
    i: usize,
    pos: &[[f64; 2]],
    mass: &[f64],
    kernel: CubicSpline,
    list: &[u32],
    simd: Simd,
) -> f64 {
    let mut rho = mass[i] * kernel.w(0.0);
    for_each_pair(
        simd,
        pos[i],
        pos,
        list,
        |r| (kernel.w_select(r), 0.0),
        |j, _, w, _| {
            rho += mass[j] * w;
            true
        },
    );
    rho
}

/// For each neighbour j of `list` in order, `body(j, r, w, f)` with r = x_i − x_j and (w, f) =
/// `kern(|r|)`, the kernel factors computed a batch at a time over lanes (`kern` must be branch-free, e.g.
/// [`CubicSpline::grad_factor_select`] or [`CubicSpline::w_and_grad_factor`], for them to vectorise).
/// `body` returns whether to go on; the first false ends the walk. The sums `body` accumulates have the
/// bits of the scalar loop that calls `kern` and `body` neighbour by neighbour.
#[inline(always)]
pub fn for_each_pair<K, B>(simd: Simd, xi: [f64; 2], pos: &[[f64; 2]], list: &[u32], kern: K, body: B)
where
    K: Fn(f64) -> (f64, f64),
    B: FnMut(usize, [f64; 2], f64, f64) -> bool,
{
    #[cfg(target_arch = "x86_64")]
    if simd != Simd::Portable && simd.available() {
        // SAFETY: the processor has AVX2 and FMA (checked just above)
        return unsafe { pairs_avx2(xi, pos, list, kern, body) };
    }
    let _ = simd;
    pairs_lanes(xi, pos, list, kern, body)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn pairs_avx2<K, B>(xi: [f64; 2], pos: &[[f64; 2]], list: &[u32], kern: K, body: B)
where
    K: Fn(f64) -> (f64, f64),
    B: FnMut(usize, [f64; 2], f64, f64) -> bool,
{
    pairs_lanes(xi, pos, list, kern, body)
}

#[inline(always)]
fn pairs_lanes<K, B>(xi: [f64; 2], pos: &[[f64; 2]], list: &[u32], kern: K, mut body: B)
where
    K: Fn(f64) -> (f64, f64),
    B: FnMut(usize, [f64; 2], f64, f64) -> bool,
{
    for chunk in list.chunks(BATCH) {
        let (mut dx, mut dy) = ([0.0; BATCH], [0.0; BATCH]);
        for (t, &j) in chunk.iter().enumerate() {
            let j = j as usize;
            dx[t] = xi[0] - pos[j][0];
            dy[t] = xi[1] - pos[j][1];
        }
        let (mut w, mut f) = ([0.0; BATCH], [0.0; BATCH]);
        for t in 0..BATCH {
            (w[t], f[t]) = kern((dx[t] * dx[t] + dy[t] * dy[t]).sqrt());
        }
        for (t, &j) in chunk.iter().enumerate() {
            if !body(j as usize, [dx[t], dy[t]], w[t], f[t]) {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positions, velocities, per-particle coefficients and the kernel.
    type Cloud = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<f64>, CubicSpline);

    /// A jittered 12 × 12 lattice, from which the tests take lists of every length from 0 to 3 batches
    /// and more (the last batch partial or full), with neighbours outside the support and i itself.
    fn cloud() -> Cloud {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let s = 0.01;
        let (mut pos, mut vel, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..12 {
            for b in 0..12 {
                pos.push([(a as f64 + 0.3 * u()) * s, (b as f64 + 0.3 * u()) * s]);
                vel.push([u() - 0.5, u() - 0.5]);
                c.push(1e-4 * (1.0 + u()));
            }
        }
        (pos, vel, c, CubicSpline::new(1.5 * s))
    }

    #[test]
    fn batched_sums_are_the_scalar_loops_bit_for_bit() {
        let (pos, vel, coef, k) = cloud();
        let eta2 = 0.01 * k.h * k.h;
        let builds: Vec<Simd> =
            [Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().filter(|b| b.available()).collect();
        let i = 66;
        let all: Vec<u32> = (0..pos.len() as u32).collect();
        for len in (0..=3 * BATCH + 5).chain([all.len()]) {
            let list = &all[..len];
            let (mut a, mut rho) = ([0.0f64; 2], coef[i] * k.w(0.0));
            for &j in list {
                let j = j as usize;
                let r = [pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]];
                let r2 = r[0] * r[0] + r[1] * r[1];
                let c = coef[j] * k.grad_factor(r2.sqrt()) * r2 / (r2 + eta2);
                a[0] += c * (vel[i][0] - vel[j][0]);
                a[1] += c * (vel[i][1] - vel[j][1]);
                rho += coef[j] * k.w(r2.sqrt());
            }
            let v = ViscousSum { pos: &pos, vel: &vel, coef: &coef, kernel: k, eta2 };
            for &b in &builds {
                let got = v.at(i, list, b);
                assert_eq!(
                    [got[0].to_bits(), got[1].to_bits()],
                    [a[0].to_bits(), a[1].to_bits()],
                    "{b:?} {len}"
                );
                let d = summation_density(i, &pos, &coef, k, list, b);
                assert_eq!(d.to_bits(), rho.to_bits(), "{b:?} {len}");
            }
            if len == all.len() {
                // the full list reaches past the support: the sums are not trivial
                assert!(a[0] != 0.0 && a[1] != 0.0 && rho > coef[i] * k.w(0.0));
            }
        }
    }

    #[test]
    fn pair_walk_gives_the_scalar_factors_in_order_and_stops_when_asked() {
        let (pos, _, _, k) = cloud();
        let builds: Vec<Simd> =
            [Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().filter(|b| b.available()).collect();
        let i = 70;
        let list: Vec<u32> = (0..pos.len() as u32).rev().collect();
        for &b in &builds {
            for stop in [usize::MAX, 0, BATCH - 1, BATCH, 2 * BATCH + 3] {
                let mut seen = Vec::new();
                for_each_pair(
                    b,
                    pos[i],
                    &pos,
                    &list,
                    |r| k.w_and_grad_factor(r),
                    |j, r, w, f| {
                        seen.push((j, r, w, f));
                        seen.len() <= stop
                    },
                );
                assert_eq!(seen.len(), list.len().min(stop.saturating_add(1)), "{b:?} stop {stop}");
                for (t, &(j, r, w, f)) in seen.iter().enumerate() {
                    assert_eq!(j, list[t] as usize);
                    let d = [pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]];
                    let (w0, f0) = k.w_and_grad_factor((d[0] * d[0] + d[1] * d[1]).sqrt());
                    assert_eq!([r[0].to_bits(), r[1].to_bits()], [d[0].to_bits(), d[1].to_bits()]);
                    assert_eq!([w.to_bits(), f.to_bits()], [w0.to_bits(), f0.to_bits()], "{b:?} j = {j}");
                }
            }
        }
    }
}
