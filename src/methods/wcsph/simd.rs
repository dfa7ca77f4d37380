//! f64 vectors for the WCSPH pair loop: an AVX-512 build (8 lanes), an AVX2 + FMA build and a
//! portable one (4 lanes) with the same operations, so that the loop, written once over
//! `F64x4`, compiles to each.
//!
//! `Avx2` may only be used inside functions compiled with `#[target_feature(enable =
//! "avx2,fma")]`, `Avx512` inside functions with `avx512f` as well, that run after the
//! processor was checked for those features (`Wcsph` checks once per run); their operations
//! are `#[inline(always)]` so that they inline into such a function. Imports nothing but std.

use std::ops::{Add, Div, Mul, Sub};

/// `LANES` f64 lanes and the operations the pair loop needs.
pub(super) trait F64x4:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Number of lanes.
    const LANES: usize;
    /// All lanes `x`.
    fn splat(x: f64) -> Self;
    /// Lanes `s[j..j + LANES]`.
    ///
    /// # Safety
    /// `j + LANES <= s.len()`.
    unsafe fn load(s: &[f64], j: usize) -> Self;
    /// Store into `s[j..j + LANES]`.
    ///
    /// # Safety
    /// `j + LANES <= s.len()`.
    unsafe fn store(self, s: &mut [f64], j: usize);
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise `if self > b { self } else { b }`.
    fn max(self, b: Self) -> Self;
    /// Lane-wise `if self < b { self } else { b }`.
    fn min(self, b: Self) -> Self;
    /// self · b + c, fused where the build has FMA.
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// c − self · b, fused where the build has FMA.
    fn neg_mul_add(self, b: Self, c: Self) -> Self;
    /// Lane-wise `if self < b { x } else { y }`.
    fn lt_select(self, b: Self, x: Self, y: Self) -> Self;
    /// Lane-wise `self + if a < b { v } else { 0 }`.
    fn add_where_lt(self, a: Self, b: Self, v: Self) -> Self;
    /// 1 in the lanes l with j + l < end, 0 in the others.
    fn live(j: usize, end: usize) -> Self;
    /// (√x, 1/√x, 1/y) for x, y > 0: with one square root and one division (portable and
    /// AVX2), or from the AVX-512 reciprocal estimates refined by two Newton steps each (to
    /// within a few units in the last place).
    fn sqrt_recips(x: Self, y: Self) -> (Self, Self, Self);
    /// (a0 + a1) + (a2 + a3); for 8 lanes the same of b_l = a_l + a_{l+4}.
    fn sum(self) -> f64;
}

/// The portable build: plain arrays, lane loops.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Portable([f64; 4]);

macro_rules! portable_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Portable {
            type Output = Self;
            #[inline(always)]
            fn $f(self, b: Self) -> Self {
                Portable(std::array::from_fn(|l| self.0[l] $op b.0[l]))
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);
portable_op!(Div, div, /);

impl F64x4 for Portable {
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Portable([x; 4])
    }
    #[inline(always)]
    unsafe fn load(s: &[f64], j: usize) -> Self {
        debug_assert!(j + 4 <= s.len());
        // SAFETY: the caller guarantees j + 4 <= s.len()
        Portable(unsafe { std::ptr::read_unaligned(s.as_ptr().add(j) as *const [f64; 4]) })
    }
    #[inline(always)]
    unsafe fn store(self, s: &mut [f64], j: usize) {
        debug_assert!(j + 4 <= s.len());
        // SAFETY: the caller guarantees j + 4 <= s.len()
        unsafe { std::ptr::write_unaligned(s.as_mut_ptr().add(j) as *mut [f64; 4], self.0) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Portable(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| if self.0[l] > b.0[l] { self.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| if self.0[l] < b.0[l] { self.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    #[inline(always)]
    fn neg_mul_add(self, b: Self, c: Self) -> Self {
        c - self * b
    }
    #[inline(always)]
    fn lt_select(self, b: Self, x: Self, y: Self) -> Self {
        Portable(std::array::from_fn(|l| if self.0[l] < b.0[l] { x.0[l] } else { y.0[l] }))
    }
    #[inline(always)]
    fn add_where_lt(self, a: Self, b: Self, v: Self) -> Self {
        self + a.lt_select(b, v, Self::splat(0.0))
    }
    #[inline(always)]
    fn live(j: usize, end: usize) -> Self {
        Portable(std::array::from_fn(|l| if j + l < end { 1.0 } else { 0.0 }))
    }
    #[inline(always)]
    fn sqrt_recips(x: Self, y: Self) -> (Self, Self, Self) {
        let r = x.sqrt();
        let one = Self::splat(1.0);
        let inv = one / (r * y);
        (r, inv * y, inv * r)
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        (self.0[0] + self.0[1]) + (self.0[2] + self.0[3])
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use avx2::Avx2;
#[cfg(target_arch = "x86_64")]
pub(super) use avx512::Avx512;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::F64x4;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    /// The AVX2 + FMA build (see the module notes for where it may be used).
    #[derive(Debug, Clone, Copy)]
    pub(in super::super) struct Avx2(__m256d);

    macro_rules! avx_op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx2 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: Self) -> Self {
                    // SAFETY: only run where the processor has AVX2 (module notes)
                    Avx2(unsafe { $intr(self.0, b.0) })
                }
            }
        };
    }
    avx_op!(Add, add, _mm256_add_pd);
    avx_op!(Sub, sub, _mm256_sub_pd);
    avx_op!(Mul, mul, _mm256_mul_pd);
    avx_op!(Div, div, _mm256_div_pd);

    // SAFETY (every `unsafe` block below): only run where the processor has AVX2 and FMA
    // (module notes); loads and stores are in bounds by the callers' contracts.
    impl F64x4 for Avx2 {
        const LANES: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Avx2(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        unsafe fn load(s: &[f64], j: usize) -> Self {
            debug_assert!(j + 4 <= s.len());
            Avx2(unsafe { _mm256_loadu_pd(s.as_ptr().add(j)) })
        }
        #[inline(always)]
        unsafe fn store(self, s: &mut [f64], j: usize) {
            debug_assert!(j + 4 <= s.len());
            unsafe { _mm256_storeu_pd(s.as_mut_ptr().add(j), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx2(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            // maxpd returns its second operand unless the first is greater, as `Portable::max`
            Avx2(unsafe { _mm256_max_pd(self.0, b.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            Avx2(unsafe { _mm256_min_pd(self.0, b.0) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            Avx2(unsafe { _mm256_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn neg_mul_add(self, b: Self, c: Self) -> Self {
            Avx2(unsafe { _mm256_fnmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn lt_select(self, b: Self, x: Self, y: Self) -> Self {
            unsafe {
                let m = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, b.0);
                Avx2(_mm256_blendv_pd(y.0, x.0, m))
            }
        }
        #[inline(always)]
        fn add_where_lt(self, a: Self, b: Self, v: Self) -> Self {
            unsafe {
                let m = _mm256_cmp_pd::<_CMP_LT_OQ>(a.0, b.0);
                Avx2(_mm256_add_pd(self.0, _mm256_and_pd(m, v.0)))
            }
        }
        #[inline(always)]
        fn live(j: usize, end: usize) -> Self {
            unsafe {
                let idx = _mm256_add_epi64(_mm256_set1_epi64x(j as i64), _mm256_setr_epi64x(0, 1, 2, 3));
                let m = _mm256_cmpgt_epi64(_mm256_set1_epi64x(end as i64), idx);
                Avx2(_mm256_and_pd(_mm256_castsi256_pd(m), _mm256_set1_pd(1.0)))
            }
        }
        #[inline(always)]
        fn sqrt_recips(x: Self, y: Self) -> (Self, Self, Self) {
            let r = x.sqrt();
            let one = Self::splat(1.0);
            let inv = one / (r * y);
            (r, inv * y, inv * r)
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            unsafe {
                let lo = _mm256_castpd256_pd128(self.0);
                let hi = _mm256_extractf128_pd::<1>(self.0);
                // (a0 + a1) + (a2 + a3), the order of `Portable::sum`
                let a = _mm_add_sd(lo, _mm_unpackhi_pd(lo, lo));
                let b = _mm_add_sd(hi, _mm_unpackhi_pd(hi, hi));
                _mm_cvtsd_f64(_mm_add_sd(a, b))
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::F64x4;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    /// The AVX-512 build, 8 lanes (see the module notes for where it may be used).
    #[derive(Debug, Clone, Copy)]
    pub(in super::super) struct Avx512(__m512d);

    macro_rules! avx_op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx512 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: Self) -> Self {
                    // SAFETY: only run where the processor has AVX-512F (module notes)
                    Avx512(unsafe { $intr(self.0, b.0) })
                }
            }
        };
    }
    avx_op!(Add, add, _mm512_add_pd);
    avx_op!(Sub, sub, _mm512_sub_pd);
    avx_op!(Mul, mul, _mm512_mul_pd);
    avx_op!(Div, div, _mm512_div_pd);

    // SAFETY (every `unsafe` block below): only run where the processor has AVX-512F (module
    // notes); loads and stores are in bounds by the callers' contracts.
    impl F64x4 for Avx512 {
        const LANES: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Avx512(unsafe { _mm512_set1_pd(x) })
        }
        #[inline(always)]
        unsafe fn load(s: &[f64], j: usize) -> Self {
            debug_assert!(j + 8 <= s.len());
            Avx512(unsafe { _mm512_loadu_pd(s.as_ptr().add(j)) })
        }
        #[inline(always)]
        unsafe fn store(self, s: &mut [f64], j: usize) {
            debug_assert!(j + 8 <= s.len());
            unsafe { _mm512_storeu_pd(s.as_mut_ptr().add(j), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx512(unsafe { _mm512_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            // like maxpd: the second operand unless the first is greater
            Avx512(unsafe { _mm512_max_pd(self.0, b.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_min_pd(self.0, b.0) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            Avx512(unsafe { _mm512_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn neg_mul_add(self, b: Self, c: Self) -> Self {
            Avx512(unsafe { _mm512_fnmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn lt_select(self, b: Self, x: Self, y: Self) -> Self {
            unsafe {
                let m = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, b.0);
                Avx512(_mm512_mask_blend_pd(m, y.0, x.0))
            }
        }
        #[inline(always)]
        fn add_where_lt(self, a: Self, b: Self, v: Self) -> Self {
            unsafe {
                let m = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a.0, b.0);
                Avx512(_mm512_mask_add_pd(self.0, m, self.0, v.0))
            }
        }
        #[inline(always)]
        fn live(j: usize, end: usize) -> Self {
            let n = end.saturating_sub(j).min(8);
            let m = ((1u32 << n) - 1) as __mmask8;
            Avx512(unsafe { _mm512_maskz_mov_pd(m, _mm512_set1_pd(1.0)) })
        }
        #[inline(always)]
        fn sqrt_recips(x: Self, y: Self) -> (Self, Self, Self) {
            let (one, half) = (Self::splat(1.0), Self::splat(0.5));
            // 1/√x: y ← y + (y/2)(1 − x y²), 14 → 28 → 56 bits
            let mut g = Avx512(unsafe { _mm512_rsqrt14_pd(x.0) });
            for _ in 0..2 {
                let e = (x * g).neg_mul_add(g, one);
                g = (g * half).mul_add(e, g);
            }
            // 1/y: z ← z + z(1 − y z)
            let mut z = Avx512(unsafe { _mm512_rcp14_pd(y.0) });
            for _ in 0..2 {
                let e = y.neg_mul_add(z, one);
                z = z.mul_add(e, z);
            }
            (x * g, g, z)
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            // b_l = a_l + a_{l+4}, then (b0 + b1) + (b2 + b3): shuffles, not a round trip
            // through memory
            unsafe {
                let b = _mm256_add_pd(_mm512_castpd512_pd256(self.0), _mm512_extractf64x4_pd::<1>(self.0));
                let (lo, hi) = (_mm256_castpd256_pd128(b), _mm256_extractf128_pd::<1>(b));
                let x = _mm_add_sd(lo, _mm_unpackhi_pd(lo, lo));
                let y = _mm_add_sd(hi, _mm_unpackhi_pd(hi, hi));
                _mm_cvtsd_f64(_mm_add_sd(x, y))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ops<V: F64x4>() -> Vec<f64> {
        let a = [1.5, -2.0, 0.25, 9.0, 1.5, -2.0, 0.25, 9.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = [0.5, 3.0, -1.0, 2.0, 0.5, 3.0, -1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        // SAFETY: both arrays have 16 ≥ 8 + LANES elements
        let (x, y, z) = unsafe { (V::load(&a, 0), V::load(&b, 0), V::load(&a, 8)) };
        let mut out = Vec::new();
        for v in [
            x + y,
            x - y,
            x * y,
            x / y,
            x.max(y).sqrt(),
            x.min(y),
            x.mul_add(y, y),
            x.neg_mul_add(y, y),
            x.lt_select(y, x, y),
            V::live(5, 7),
            y.add_where_lt(x, y, x),
            z.max(V::splat(0.0)),
        ] {
            let mut s = [0.0; 8];
            // SAFETY: s has 8 ≥ LANES elements
            unsafe { v.store(&mut s, 0) };
            out.extend(&s[..4]);
            out.push(v.sum());
        }
        out
    }

    fn recips<V: F64x4>() -> Vec<f64> {
        let xs = [1e-28, 3.7e-9, 0.25, 2.0, 7.0e3, 1.0e20, 4.4e-5, 1.0];
        // SAFETY: 8 ≥ LANES elements
        let x = unsafe { V::load(&xs, 0) };
        let (r, g, z) = V::sqrt_recips(x, x + V::splat(0.5));
        let mut out = [0.0; 24];
        // SAFETY: out has 24 ≥ 16 + LANES elements
        unsafe { (r.store(&mut out, 0), g.store(&mut out, 8), z.store(&mut out, 16)) };
        let n = V::LANES;
        [&out[..n], &out[8..8 + n], &out[16..16 + n]].concat()
    }

    fn check_recips(got: &[f64], n: usize) {
        let xs = [1e-28, 3.7e-9, 0.25, 2.0, 7.0e3, 1.0e20, 4.4e-5, 1.0];
        for l in 0..n {
            let x: f64 = xs[l];
            for (v, want) in
                [(got[l], x.sqrt()), (got[n + l], 1.0 / x.sqrt()), (got[2 * n + l], 1.0 / (x + 0.5))]
            {
                assert!((v - want).abs() <= 4.0 * f64::EPSILON * want, "{v} against {want} at x = {x}");
            }
        }
    }

    #[test]
    fn square_roots_and_reciprocals() {
        check_recips(&recips::<Portable>(), 4);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn run() -> Vec<f64> {
                recips::<Avx2>()
            }
            // SAFETY: checked above
            check_recips(&unsafe { run() }, 4);
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma,avx512f")]
            unsafe fn run() -> Vec<f64> {
                recips::<Avx512>()
            }
            // SAFETY: checked above
            check_recips(&unsafe { run() }, 8);
        }
    }

    #[test]
    fn builds_agree() {
        let p = ops::<Portable>();
        assert_eq!(&p[..5], &[2.0, 1.0, -0.75, 11.0, 13.25]);
        assert_eq!(&p[45..50], &[1.0, 1.0, 0.0, 0.0, 2.0]);
        // y + (x < y ? x : 0): x = [1.5, −2, 0.25, 9], y = [0.5, 3, −1, 2]
        assert_eq!(&p[50..55], &[0.5, 1.0, -1.0, 2.0, 2.5]);
        assert_eq!(p[55], 0.0, "max(NaN, 0) = 0");
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn run() -> Vec<f64> {
                ops::<Avx2>()
            }
            // SAFETY: checked above
            let a = unsafe { run() };
            // exact here: every product and sum of these lanes is representable
            assert_eq!(a, p);
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma,avx512f")]
            unsafe fn run() -> Vec<f64> {
                ops::<Avx512>()
            }
            // SAFETY: checked above
            let a = unsafe { run() };
            // the first four lanes as above; the sums take the other four lanes too, which
            // repeat the first four (but for live, which has two live lanes in all)
            for (k, (x, y)) in a.iter().zip(&p).enumerate() {
                let sum = k % 5 == 4 && k / 5 != 9;
                let want = if sum { 2.0 * y } else { *y };
                assert_eq!(*x, want, "value {k}");
            }
        }
    }
}
