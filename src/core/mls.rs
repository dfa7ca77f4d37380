//! Moving-least-squares (MLS) shape functions at an arbitrary point x (docs/method.md §6.3).
//!
//! p^h(x) = Σ_J Φ_J(x) p_J, Φ_J = w_J e₁ᵀ A⁻¹ P_J, A = Σ_J w_J P_J P_Jᵀ, with the basis centred and scaled
//! at x: P_J = [1, ξ, ζ, ξ², ξζ, ζ²], (ξ, ζ) = (x_J − x)/r_w (linear basis: the first 3 terms). Weights
//! vanish for d ≥ r_w. Shepard fallback Φ_J = w_J/Σw for fewer than (terms + 1) neighbours or a near-singular
//! A (Hadamard ratio det A/Π A_kk < 1e-12). No heap allocation per evaluation; dense algebra on stack arrays.

use std::mem::MaybeUninit;

use crate::core::neighbours::CellGrid;
use crate::core::simd::Simd;

/// Smallest accepted Hadamard ratio det A / Π_k A_kk (∈ (0, 1]) before falling back to Shepard.
pub const MIN_HADAMARD_RATIO: f64 = 1e-12;

/// Supported candidates whose weight and basis one fit keeps for its second pass.
const KEEP_MAX: usize = 64;

/// Most candidates of one [`Mls::shapes_batch`] call.
pub const BATCH_CANDIDATES_MAX: usize = 128;

/// A supported candidate kept between the two passes of a fit: (index in the candidates, particle, weight,
/// basis vector).
type Kept<const N: usize> = (u32, u32, f64, [f64; N]);

/// Polynomial basis of the MLS fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MlsBasis {
    /// [1, ξ, ζ]: the paper's choice (reproduces linear fields).
    Linear,
    /// [1, ξ, ζ, ξ², ξζ, ζ²]: extension beyond the paper (reproduces quadratic fields).
    Quadratic,
}

impl MlsBasis {
    /// Number of basis terms (3 or 6).
    pub fn terms(self) -> usize {
        match self {
            MlsBasis::Linear => 3,
            MlsBasis::Quadratic => 6,
        }
    }
}

/// Radial MLS weight w(d), zero for d ≥ r_w.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MlsWeight {
    /// Quartic spline 1 − 6q² + 8q³ − 3q⁴ = (1 − q)³(1 + 3q), q = d/r_w.
    Quartic,
    /// Ma's Gaussian (e^{−(d/c)²} − e^{−(r_w/c)²}) / (1 − e^{−(r_w/c)²}) with c = r_w.
    Gaussian,
}

/// Which fit produced the shape functions of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MlsFit {
    /// Full MLS with the requested basis.
    Full,
    /// Shepard interpolation w_J/Σw (too few neighbours or near-singular moment matrix).
    Shepard,
    /// No candidate within r_w: no shape function was produced (callers use Φ_I = 1 for the owner I).
    Empty,
}

/// Quartic spline weight 1 − 6q² + 8q³ − 3q⁴ for q ∈ [0, 1), zero for q ≥ 1 (dimensionless).
#[inline]
pub fn quartic_spline(q: f64) -> f64 {
    if q < 1.0 {
        let q2 = q * q;
        1.0 - 6.0 * q2 + 8.0 * q2 * q - 3.0 * q2 * q2
    } else {
        0.0
    }
}

/// MLS approximation settings: basis, weight and support radius r_w (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mls {
    /// Polynomial basis.
    pub basis: MlsBasis,
    /// Weight function.
    pub weight: MlsWeight,
    /// Support radius r_w (m); also the basis scale.
    pub rw: f64,
    /// e^{−(r_w/c)²} with c = r_w, i.e. e^{−1} (cached for the Gaussian).
    gauss_tail: f64,
}

impl Mls {
    /// MLS with the given basis, weight and support radius `rw` (m).
    pub fn new(basis: MlsBasis, weight: MlsWeight, rw: f64) -> Self {
        assert!(rw > 0.0 && rw.is_finite(), "MLS support radius must be positive");
        Self { basis, weight, rw, gauss_tail: (-1.0f64).exp() }
    }

    /// Weight w(d) for a distance d (m); zero for d ≥ r_w.
    #[inline]
    pub fn weight_at(&self, d: f64) -> f64 {
        let q = d / self.rw;
        if q >= 1.0 {
            return 0.0;
        }
        match self.weight {
            MlsWeight::Quartic => quartic_spline(q),
            MlsWeight::Gaussian => ((-q * q).exp() - self.gauss_tail) / (1.0 - self.gauss_tail),
        }
    }

    /// Call `f(idx, j, Φ_j(x))` for every candidate j (at position `idx` of the candidate sequence) with a
    /// nonzero weight, i.e. closer than r_w to `x`. `candidates` is iterated twice (moment matrix, then
    /// shape functions), so it must be cheap to clone. Returns the fit that was used.
    pub fn for_each_shape<C, F>(&self, x: [f64; 2], pos: &[[f64; 2]], candidates: C, f: F) -> MlsFit
    where
        C: IntoIterator<Item = u32> + Clone,
        F: FnMut(usize, u32, f64),
    {
        match self.basis {
            MlsBasis::Linear => self.for_each_shape_n::<3, C, F>(x, pos, candidates, true, f),
            MlsBasis::Quadratic => self.for_each_shape_n::<6, C, F>(x, pos, candidates, true, f),
        }
    }

    /// As [`Self::for_each_shape`], but `f` is called only when the full fit succeeds: a point where the
    /// fit would fall back to Shepard returns `MlsFit::Shepard` (or `Empty`) without calling `f`. For
    /// callers that need the basis reproduction property and have their own fallback.
    pub fn for_each_full_shape<C, F>(&self, x: [f64; 2], pos: &[[f64; 2]], candidates: C, f: F) -> MlsFit
    where
        C: IntoIterator<Item = u32> + Clone,
        F: FnMut(usize, u32, f64),
    {
        match self.basis {
            MlsBasis::Linear => self.for_each_shape_n::<3, C, F>(x, pos, candidates, false, f),
            MlsBasis::Quadratic => self.for_each_shape_n::<6, C, F>(x, pos, candidates, false, f),
        }
    }

    /// Push (j, Φ_j(x)) for every candidate with a nonzero weight into `out` (appending).
    pub fn shape_functions<C>(
        &self,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: C,
        out: &mut Vec<(u32, f64)>,
    ) -> MlsFit
    where
        C: IntoIterator<Item = u32> + Clone,
    {
        self.for_each_shape(x, pos, candidates, |_, j, phi| out.push((j, phi)))
    }

    /// Push (j, Φ_j(x)) using the particles of `grid` within r_w of `x` as candidates (the grid must have
    /// been built on `pos` with cell side ≥ r_w). Particles with `include[j] == false` are left out.
    /// `scratch` holds the candidate list and is reused between calls.
    pub fn shape_functions_near(
        &self,
        grid: &CellGrid,
        pos: &[[f64; 2]],
        include: Option<&[bool]>,
        x: [f64; 2],
        scratch: &mut Vec<u32>,
        out: &mut Vec<(u32, f64)>,
    ) -> MlsFit {
        assert!(
            grid.max_radius() >= self.rw * (1.0 - 1e-12),
            "grid search radius smaller than the MLS support"
        );
        grid.query_point(pos, x, self.rw, scratch);
        if let Some(inc) = include {
            scratch.retain(|&j| inc[j as usize]);
        }
        self.shape_functions(x, pos, scratch.iter().copied(), out)
    }

    /// p^h(x) = Σ_J Φ_J(x) f_J over the candidates; NaN when no candidate lies within r_w.
    pub fn interpolate<C>(&self, x: [f64; 2], pos: &[[f64; 2]], candidates: C, f: &[f64]) -> f64
    where
        C: IntoIterator<Item = u32> + Clone,
    {
        let mut v = 0.0;
        match self.for_each_shape(x, pos, candidates, |_, j, phi| v += phi * f[j as usize]) {
            MlsFit::Empty => f64::NAN,
            _ => v,
        }
    }

    /// The fits at the `P` points (`xs[p]`, `ys[p]`) over one candidate slice, evaluated together: one pass
    /// over the candidates for all points, so the distances, weights, bases and shape functions of the P
    /// points vectorise. Writes Φ_k(x_p) into row k of `phi` for every candidate k (0 where k is outside the
    /// point's support; the buffer need not be initialised) and returns each point's fit and those rows.
    /// Every value is computed with the operations, in the order, of [`Self::for_each_shape`] at that point,
    /// so it is bit-identical to it. At most [`BATCH_CANDIDATES_MAX`] candidates; `phi` holds at least as
    /// many rows.
    #[inline(always)]
    pub fn shapes_batch<'a, const P: usize>(
        &self,
        xs: &[f64; P],
        ys: &[f64; P],
        pos: &[[f64; 2]],
        candidates: &[u32],
        phi: &'a mut [MaybeUninit<[f64; P]>],
    ) -> ([MlsFit; P], &'a [[f64; P]]) {
        assert!(candidates.len() <= BATCH_CANDIDATES_MAX, "too many candidates for a batched MLS fit");
        assert!(phi.len() >= candidates.len());
        match self.basis {
            MlsBasis::Linear => self.batch_n::<3, P>(xs, ys, pos, candidates, phi),
            MlsBasis::Quadratic => self.batch_n::<6, P>(xs, ys, pos, candidates, phi),
        }
    }

    /// [`Self::shapes_batch`] for eight points, in the vector build `simd` where it has its own kernel: the
    /// linear basis with the quartic weight (the paper's fit) runs in AVX-512 or AVX2 registers
    /// (`batch_linear_quartic_avx512`, `batch_linear_quartic_avx2`), every other setting and the portable
    /// build take the lane loops. Each does the same operations in the same order in each lane, so the
    /// values are bit-identical.
    #[inline(always)]
    pub fn shapes_batch8<'a>(
        &self,
        simd: Simd,
        xs: &[f64; 8],
        ys: &[f64; 8],
        pos: &[[f64; 2]],
        candidates: &[u32],
        phi: &'a mut [MaybeUninit<[f64; 8]>],
    ) -> ([MlsFit; 8], &'a [[f64; 8]]) {
        #[cfg(target_arch = "x86_64")]
        if self.basis == MlsBasis::Linear
            && self.weight == MlsWeight::Quartic
            && simd != Simd::Portable
            && simd.available()
        {
            assert!(candidates.len() <= BATCH_CANDIDATES_MAX, "too many candidates for a batched MLS fit");
            assert!(phi.len() >= candidates.len());
            // SAFETY: the processor has the build's features (checked just above)
            return unsafe {
                match simd {
                    Simd::Avx512 => self.batch_linear_quartic_avx512(xs, ys, pos, candidates, phi),
                    _ => self.batch_linear_quartic_avx2(xs, ys, pos, candidates, phi),
                }
            };
        }
        let _ = simd;
        self.shapes_batch(xs, ys, pos, candidates, phi)
    }

    /// `batch_n::<3, 8>` with the quartic weight, one AVX-512 register per quantity across the eight points.
    /// Each lane does `batch_n`'s operations in its order (no fused multiply-add, which `batch_n` does not
    /// use either): the weight `poly` with its three selections merged into one mask, the bases ξ = dx/r_w,
    /// ζ = dy/r_w, the moments a_rc += (w·P_r)·P_c with P_0 = 1 (w·1 = w exactly), the same Cholesky
    /// solve, and Φ = w·((0 + c_0·1) + c_1 ξ + c_2 ζ) or w/Σw.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f")]
    #[allow(clippy::needless_range_loop)]
    unsafe fn batch_linear_quartic_avx512<'a>(
        &self,
        xs: &[f64; 8],
        ys: &[f64; 8],
        pos: &[[f64; 2]],
        candidates: &[u32],
        phi: &'a mut [MaybeUninit<[f64; 8]>],
    ) -> ([MlsFit; 8], &'a [[f64; 8]]) {
        use std::arch::x86_64::*;
        const P: usize = 8;
        let m = candidates.len();
        // SAFETY: __m512d and [f64; 8] have the same size, and every bit pattern is valid for both
        let store = |v: __m512d| -> [f64; P] { unsafe { std::mem::transmute::<__m512d, [f64; P]>(v) } };
        let rw = _mm512_set1_pd(self.rw);
        let cut2 = _mm512_set1_pd(self.rw * self.rw * (1.0 + 1e-9));
        let (zero, one) = (_mm512_setzero_pd(), _mm512_set1_pd(1.0));
        let (six, eight, three) = (_mm512_set1_pd(6.0), _mm512_set1_pd(8.0), _mm512_set1_pd(3.0));
        let xv = _mm512_loadu_pd(xs.as_ptr());
        let yv = _mm512_loadu_pd(ys.as_ptr());
        let (mut a00, mut a01, mut a02, mut a11, mut a12, mut a22) = (zero, zero, zero, zero, zero, zero);
        let (mut count, mut wsum) = (zero, zero);
        // each candidate's weight and bases at the eight points, for the second pass
        let mut kw = [const { MaybeUninit::<__m512d>::uninit() }; BATCH_CANDIDATES_MAX];
        let mut kx = [const { MaybeUninit::<__m512d>::uninit() }; BATCH_CANDIDATES_MAX];
        let mut kz = [const { MaybeUninit::<__m512d>::uninit() }; BATCH_CANDIDATES_MAX];
        for (k, &j) in candidates.iter().enumerate() {
            let q = pos[j as usize];
            let dx = _mm512_sub_pd(_mm512_set1_pd(q[0]), xv);
            let dy = _mm512_sub_pd(_mm512_set1_pd(q[1]), yv);
            let d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let qq = _mm512_div_pd(_mm512_sqrt_pd(d2), rw);
            let q2 = _mm512_mul_pd(qq, qq);
            // 1 − 6q² + 8q²·q − 3q²·q², left to right
            let poly = _mm512_sub_pd(
                _mm512_add_pd(
                    _mm512_sub_pd(one, _mm512_mul_pd(six, q2)),
                    _mm512_mul_pd(_mm512_mul_pd(eight, q2), qq),
                ),
                _mm512_mul_pd(_mm512_mul_pd(three, q2), q2),
            );
            // w = poly where q < 1, poly > 0 and d² ≤ cut² (ordered compares: a NaN lane gets 0, as there)
            let supported = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(qq, one)
                & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(poly, zero)
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(d2, cut2);
            let w = _mm512_maskz_mov_pd(supported, poly);
            let bx = _mm512_div_pd(dx, rw);
            let bz = _mm512_div_pd(dy, rw);
            count = _mm512_add_pd(count, _mm512_maskz_mov_pd(supported, one));
            wsum = _mm512_add_pd(wsum, w);
            a00 = _mm512_add_pd(a00, w);
            a01 = _mm512_add_pd(a01, _mm512_mul_pd(w, bx));
            a02 = _mm512_add_pd(a02, _mm512_mul_pd(w, bz));
            let w1 = _mm512_mul_pd(w, bx);
            a11 = _mm512_add_pd(a11, _mm512_mul_pd(w1, bx));
            a12 = _mm512_add_pd(a12, _mm512_mul_pd(w1, bz));
            let w2 = _mm512_mul_pd(w, bz);
            a22 = _mm512_add_pd(a22, _mm512_mul_pd(w2, bz));
            kw[k].write(w);
            kx[k].write(bx);
            kz[k].write(bz);
        }
        let mut a = [[[0.0; P]; 3]; 3];
        (a[0][0], a[0][1], a[0][2]) = (store(a00), store(a01), store(a02));
        (a[1][1], a[1][2], a[2][2]) = (store(a11), store(a12), store(a22));
        let (coef, ok) = cholesky_solve_e1_lanes::<3, P>(&a);
        let (fits, inv) = linear_fits_of_lanes(&store(count), &store(wsum), &ok);
        let full_mask: __mmask8 = (0..P).fold(0, |mask, p| mask | (u8::from(fits[p] == MlsFit::Full) << p));
        let inv = _mm512_loadu_pd(inv.as_ptr());
        let c0 = _mm512_add_pd(zero, _mm512_mul_pd(_mm512_loadu_pd(coef[0].as_ptr()), one));
        let c1 = _mm512_loadu_pd(coef[1].as_ptr());
        let c2 = _mm512_loadu_pd(coef[2].as_ptr());
        for k in 0..m {
            // SAFETY: the first `m` entries were written in the loop above
            let (w, bx, bz) = unsafe { (kw[k].assume_init(), kx[k].assume_init(), kz[k].assume_init()) };
            let cp = _mm512_add_pd(_mm512_add_pd(c0, _mm512_mul_pd(c1, bx)), _mm512_mul_pd(c2, bz));
            let v = _mm512_mask_blend_pd(full_mask, _mm512_mul_pd(w, inv), _mm512_mul_pd(w, cp));
            phi[k].write(store(v));
        }
        // SAFETY: the first `m` rows were written just above
        let fits_phi = unsafe { std::slice::from_raw_parts(phi.as_ptr().cast(), m) };
        (fits, fits_phi)
    }

    /// `batch_linear_quartic_avx512` in AVX2 registers: the eight points as two halves of four, each half
    /// one pass over the candidates (so the six moment sums, the count and Σw of a half stay in registers),
    /// with the same operations in the same order in each lane. The three selections of the weight are one
    /// mask (`and` of the three compares: +0 where any fails, as `maskz_mov` gives), and Φ picks w·c·P or
    /// w/Σw per lane by the sign of an all-ones mask.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::needless_range_loop)]
    unsafe fn batch_linear_quartic_avx2<'a>(
        &self,
        xs: &[f64; 8],
        ys: &[f64; 8],
        pos: &[[f64; 2]],
        candidates: &[u32],
        phi: &'a mut [MaybeUninit<[f64; 8]>],
    ) -> ([MlsFit; 8], &'a [[f64; 8]]) {
        use std::arch::x86_64::*;
        const P: usize = 8;
        const H: usize = 4;
        let m = candidates.len();
        // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid for both
        let store = |v: __m256d| -> [f64; H] { unsafe { std::mem::transmute::<__m256d, [f64; H]>(v) } };
        let rw = _mm256_set1_pd(self.rw);
        let cut2 = _mm256_set1_pd(self.rw * self.rw * (1.0 + 1e-9));
        let (zero, one) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0));
        let (six, eight, three) = (_mm256_set1_pd(6.0), _mm256_set1_pd(8.0), _mm256_set1_pd(3.0));
        let mut a = [[[0.0; P]; 3]; 3];
        let (mut count, mut wsum) = ([0.0; P], [0.0; P]);
        // each candidate's weight and bases at the four points of each half, for the second pass
        let mut kw = [[const { MaybeUninit::<__m256d>::uninit() }; BATCH_CANDIDATES_MAX]; 2];
        let mut kx = [[const { MaybeUninit::<__m256d>::uninit() }; BATCH_CANDIDATES_MAX]; 2];
        let mut kz = [[const { MaybeUninit::<__m256d>::uninit() }; BATCH_CANDIDATES_MAX]; 2];
        for h in 0..2 {
            let xv = _mm256_loadu_pd(xs.as_ptr().add(H * h));
            let yv = _mm256_loadu_pd(ys.as_ptr().add(H * h));
            let (mut a00, mut a01, mut a02, mut a11, mut a12, mut a22) = (zero, zero, zero, zero, zero, zero);
            let (mut cnt, mut ws) = (zero, zero);
            for (k, &j) in candidates.iter().enumerate() {
                let q = pos[j as usize];
                let dx = _mm256_sub_pd(_mm256_set1_pd(q[0]), xv);
                let dy = _mm256_sub_pd(_mm256_set1_pd(q[1]), yv);
                let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let qq = _mm256_div_pd(_mm256_sqrt_pd(d2), rw);
                let q2 = _mm256_mul_pd(qq, qq);
                // 1 − 6q² + 8q²·q − 3q²·q², left to right
                let poly = _mm256_sub_pd(
                    _mm256_add_pd(
                        _mm256_sub_pd(one, _mm256_mul_pd(six, q2)),
                        _mm256_mul_pd(_mm256_mul_pd(eight, q2), qq),
                    ),
                    _mm256_mul_pd(_mm256_mul_pd(three, q2), q2),
                );
                // w = poly where q < 1, poly > 0 and d² ≤ cut² (ordered compares: a NaN lane gets 0, as there)
                let supported = _mm256_and_pd(
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_LT_OQ>(qq, one),
                        _mm256_cmp_pd::<_CMP_GT_OQ>(poly, zero),
                    ),
                    _mm256_cmp_pd::<_CMP_LE_OQ>(d2, cut2),
                );
                let w = _mm256_and_pd(supported, poly);
                let bx = _mm256_div_pd(dx, rw);
                let bz = _mm256_div_pd(dy, rw);
                cnt = _mm256_add_pd(cnt, _mm256_and_pd(supported, one));
                ws = _mm256_add_pd(ws, w);
                a00 = _mm256_add_pd(a00, w);
                a01 = _mm256_add_pd(a01, _mm256_mul_pd(w, bx));
                a02 = _mm256_add_pd(a02, _mm256_mul_pd(w, bz));
                let w1 = _mm256_mul_pd(w, bx);
                a11 = _mm256_add_pd(a11, _mm256_mul_pd(w1, bx));
                a12 = _mm256_add_pd(a12, _mm256_mul_pd(w1, bz));
                let w2 = _mm256_mul_pd(w, bz);
                a22 = _mm256_add_pd(a22, _mm256_mul_pd(w2, bz));
                kw[h][k].write(w);
                kx[h][k].write(bx);
                kz[h][k].write(bz);
            }
            let put = |dst: &mut [f64; P], v: __m256d| dst[H * h..H * h + H].copy_from_slice(&store(v));
            put(&mut a[0][0], a00);
            put(&mut a[0][1], a01);
            put(&mut a[0][2], a02);
            put(&mut a[1][1], a11);
            put(&mut a[1][2], a12);
            put(&mut a[2][2], a22);
            put(&mut count, cnt);
            put(&mut wsum, ws);
        }
        let (coef, ok) = cholesky_solve_e1_lanes::<3, P>(&a);
        let (fits, inv) = linear_fits_of_lanes(&count, &wsum, &ok);
        // all ones (negative) in a full lane, +0 elsewhere: the sign `blendv` reads
        let full: [f64; P] =
            std::array::from_fn(|p| if fits[p] == MlsFit::Full { f64::from_bits(u64::MAX) } else { 0.0 });
        let mut lanes = [[zero; 5]; 2];
        for h in 0..2 {
            let ld = |v: &[f64; P]| _mm256_loadu_pd(v.as_ptr().add(H * h));
            let c0 = _mm256_add_pd(zero, _mm256_mul_pd(ld(&coef[0]), one));
            lanes[h] = [ld(&full), ld(&inv), c0, ld(&coef[1]), ld(&coef[2])];
        }
        for k in 0..m {
            let mut v = [zero; 2];
            for h in 0..2 {
                let [fullm, inv, c0, c1, c2] = lanes[h];
                // SAFETY: the first `m` entries of both halves were written in the loop above
                let (w, bx, bz) = (kw[h][k].assume_init(), kx[h][k].assume_init(), kz[h][k].assume_init());
                let cp = _mm256_add_pd(_mm256_add_pd(c0, _mm256_mul_pd(c1, bx)), _mm256_mul_pd(c2, bz));
                v[h] = _mm256_blendv_pd(_mm256_mul_pd(w, inv), _mm256_mul_pd(w, cp), fullm);
            }
            // SAFETY: [__m256d; 2] and [f64; 8] have the same size, and every bit pattern is valid for both
            phi[k].write(std::mem::transmute::<[__m256d; 2], [f64; P]>(v));
        }
        // SAFETY: the first `m` rows were written just above
        let fits_phi = unsafe { std::slice::from_raw_parts(phi.as_ptr().cast(), m) };
        (fits, fits_phi)
    }

    /// At one point x, from one pass over the candidates: the stabilisation fit (the quadratic fit with
    /// `self`'s weight and r_w if it is full, else the linear one if full, else none) into `stab`, and the fit
    /// of `self` itself (Shepard fallback) into `own`, one value per candidate (0 outside the support;
    /// `stab` is written only where a stabilisation fit is full). Returns whether one was, and `self`'s
    /// fit. The values are bit-identical to [`Self::for_each_full_shape`] of the quadratic then the linear
    /// MLS, and [`Self::for_each_shape`]: the linear moments are the first 3 × 3 block of the quadratic
    /// ones, summed in the same order.
    #[allow(clippy::needless_range_loop)]
    pub fn centre_shapes(
        &self,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: &[u32],
        stab: &mut [f64],
        own: &mut [f64],
    ) -> (bool, MlsFit) {
        const Q: usize = 6;
        let m = candidates.len();
        assert!(m <= BATCH_CANDIDATES_MAX, "too many candidates for a batched MLS fit");
        assert!(stab.len() >= m && own.len() >= m);
        let mut a = [[0.0; Q]; Q];
        let mut count = 0usize;
        let mut wsum = 0.0;
        // weights (0: unsupported) and, where supported, bases; the bases are left uninitialised and read
        // only where the weight is positive
        let mut kw = [0.0; BATCH_CANDIDATES_MAX];
        let mut kb: [MaybeUninit<[f64; Q]>; BATCH_CANDIDATES_MAX] =
            [const { MaybeUninit::uninit() }; BATCH_CANDIDATES_MAX];
        for (k, &j) in candidates.iter().enumerate() {
            if let Some((w, p)) = self.weighted_basis::<Q>(x, pos[j as usize]) {
                count += 1;
                wsum += w;
                add_moment(&mut a, w, &p);
                kw[k] = w;
                kb[k].write(p);
            }
        }
        let block3: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| a[r][c]));
        let coef6 = if count > 6 { cholesky_solve_e1(&a) } else { None };
        let coef3 = if count > 3 { cholesky_solve_e1(&block3) } else { None };
        let shapes = |coef: &[f64], out: &mut [f64]| {
            for k in 0..m {
                out[k] = if kw[k] > 0.0 {
                    // SAFETY: written above wherever the weight is positive
                    let b = unsafe { kb[k].assume_init_ref() };
                    let mut cp = 0.0;
                    for r in 0..coef.len() {
                        cp += coef[r] * b[r];
                    }
                    kw[k] * cp
                } else {
                    0.0
                };
            }
        };
        self.centre_fits_from(&coef6, &coef3, count, wsum, &kw[..m], stab, own, shapes)
    }

    /// [`Self::centre_shapes`] in the vector build `simd`: with AVX-512 the 21 moment sums run in three
    /// registers (each candidate's w·P_r·P_c added in candidate order, as there) and the shape functions
    /// eight candidates at a time; with AVX2 as rows of four lanes (`centre_shapes_avx2`); the portable
    /// build takes the scalar loop. Bit-identical.
    #[inline(always)]
    pub fn centre_shapes_in(
        &self,
        simd: Simd,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: &[u32],
        stab: &mut [f64],
        own: &mut [f64],
    ) -> (bool, MlsFit) {
        #[cfg(target_arch = "x86_64")]
        if simd != Simd::Portable && simd.available() {
            let m = candidates.len();
            assert!(m <= BATCH_CANDIDATES_MAX, "too many candidates for a batched MLS fit");
            assert!(stab.len() >= m && own.len() >= m);
            // SAFETY: the processor has the build's features (checked just above)
            return unsafe {
                match simd {
                    Simd::Avx512 => self.centre_shapes_avx512(x, pos, candidates, stab, own),
                    _ => self.centre_shapes_avx2(x, pos, candidates, stab, own),
                }
            };
        }
        let _ = simd;
        self.centre_shapes(x, pos, candidates, stab, own)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f")]
    #[allow(clippy::needless_range_loop)]
    unsafe fn centre_shapes_avx512(
        &self,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: &[u32],
        stab: &mut [f64],
        own: &mut [f64],
    ) -> (bool, MlsFit) {
        use std::arch::x86_64::*;
        const Q: usize = 6;
        // the upper triangle (r, c ≥ r) row by row, in `add_moment`'s order, over 24 lanes (3 unused)
        const PAIRS: [(usize, usize); 21] = {
            let mut o = [(0, 0); 21];
            let (mut r, mut n) = (0, 0);
            while r < Q {
                let mut c = r;
                while c < Q {
                    o[n] = (r, c);
                    n += 1;
                    c += 1;
                }
                r += 1;
            }
            o
        };
        // lane indices into P = [1, ξ, ζ, ξ², ξζ, ζ², 0, 0]; the unused lanes read the zero at 6
        const fn lanes(which: usize, part: usize) -> [i64; 8] {
            let mut o = [6i64; 8];
            let mut l = 0;
            while l < 8 {
                let n = part * 8 + l;
                if n < 21 {
                    o[l] = if which == 0 { PAIRS[n].0 as i64 } else { PAIRS[n].1 as i64 };
                }
                l += 1;
            }
            o
        }
        const IDX: [[[i64; 8]; 3]; 2] = {
            let mut o = [[[0i64; 8]; 3]; 2];
            let mut w = 0;
            while w < 2 {
                let mut p = 0;
                while p < 3 {
                    o[w][p] = lanes(w, p);
                    p += 1;
                }
                w += 1;
            }
            o
        };
        let load_idx = |v: &[i64; 8]| _mm512_loadu_si512(v.as_ptr().cast());
        let ri = [load_idx(&IDX[0][0]), load_idx(&IDX[0][1]), load_idx(&IDX[0][2])];
        let ci = [load_idx(&IDX[1][0]), load_idx(&IDX[1][1]), load_idx(&IDX[1][2])];
        let m = candidates.len();
        let zero = _mm512_setzero_pd();
        // [1, 1, 1, ξ, ξ, ζ, 0, 0] · [1, ξ, ζ, ξ, ζ, ζ, 0, 0] = P (x · 1 = x exactly)
        let ones_left = _mm512_setr_pd(1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let ones_right = _mm512_setr_pd(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut acc = [zero; 3];
        let mut count = 0usize;
        let mut wsum = 0.0;
        // weights (0: unsupported) and bases, one array per basis term, padded with zeros to a multiple of 8
        let mut kw = [0.0; BATCH_CANDIDATES_MAX];
        let mut kb = [[0.0; BATCH_CANDIDATES_MAX]; Q];
        for (k, &j) in candidates.iter().enumerate() {
            if let Some((w, p)) = self.weighted_basis::<Q>(x, pos[j as usize]) {
                count += 1;
                wsum += w;
                let (xi, zeta) = (_mm512_set1_pd(p[1]), _mm512_set1_pd(p[2]));
                // left: lanes 3, 4 ξ and 5 ζ; right: 1, 3 ξ and 2, 4, 5 ζ
                let left =
                    _mm512_mask_blend_pd(0b0010_0000, _mm512_mask_blend_pd(0b0001_1000, ones_left, xi), zeta);
                let right = _mm512_mask_blend_pd(
                    0b0011_0100,
                    _mm512_mask_blend_pd(0b0000_1010, ones_right, xi),
                    zeta,
                );
                let pk = _mm512_mul_pd(left, right);
                let wv = _mm512_set1_pd(w);
                for part in 0..3 {
                    let pr = _mm512_permutexvar_pd(ri[part], pk);
                    let pc = _mm512_permutexvar_pd(ci[part], pk);
                    acc[part] = _mm512_add_pd(acc[part], _mm512_mul_pd(_mm512_mul_pd(wv, pr), pc));
                }
                kw[k] = w;
                for r in 0..Q {
                    kb[r][k] = p[r];
                }
            }
        }
        // SAFETY: __m512d and [f64; 8] have the same size, and every bit pattern is valid for both
        let flat: [[f64; 8]; 3] = unsafe { std::mem::transmute::<[__m512d; 3], [[f64; 8]; 3]>(acc) };
        let mut a = [[0.0; Q]; Q];
        for (n, &(r, c)) in PAIRS.iter().enumerate() {
            a[r][c] = flat[n / 8][n % 8];
        }
        let block3: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| a[r][c]));
        let coef6 = if count > 6 { cholesky_solve_e1(&a) } else { None };
        let coef3 = if count > 3 { cholesky_solve_e1(&block3) } else { None };
        // Φ_k = w_k · Σ_r c_r P_r (summed from 0 in r order), or 0 where unsupported, eight candidates at a time
        let shapes = |coef: &[f64], out: &mut [f64]| {
            let mut k = 0;
            while k < m {
                // SAFETY: the arrays hold BATCH_CANDIDATES_MAX (a multiple of 8) ≥ k + 8 entries
                unsafe {
                    let w = _mm512_loadu_pd(kw.as_ptr().add(k));
                    let mut cp = zero;
                    for r in 0..coef.len() {
                        let b = _mm512_loadu_pd(kb[r].as_ptr().add(k));
                        cp = _mm512_add_pd(cp, _mm512_mul_pd(_mm512_set1_pd(coef[r]), b));
                    }
                    let supported = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(w, zero);
                    let v: [f64; 8] = std::mem::transmute::<__m512d, [f64; 8]>(_mm512_maskz_mov_pd(
                        supported,
                        _mm512_mul_pd(w, cp),
                    ));
                    let n = (m - k).min(8);
                    out[k..k + n].copy_from_slice(&v[..n]);
                }
                k += 8;
            }
        };
        self.centre_fits_from(&coef6, &coef3, count, wsum, &kw[..m], stab, own, shapes)
    }

    /// [`Self::centre_shapes`] in AVX2 registers: each candidate's moments as rows, a[r][c] += (w·P_r)·P_c
    /// for the four lanes c = 0..3 (rows 0–3) and c = 4, 5 (every row; the lanes c < r and the two padding
    /// lanes are summed and never read), in candidate order as `add_moment` adds them; the shape functions
    /// four candidates at a time. Bit-identical.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::needless_range_loop)]
    unsafe fn centre_shapes_avx2(
        &self,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: &[u32],
        stab: &mut [f64],
        own: &mut [f64],
    ) -> (bool, MlsFit) {
        use std::arch::x86_64::*;
        const Q: usize = 6;
        let m = candidates.len();
        let zero = _mm256_setzero_pd();
        let mut lo = [zero; 4];
        let mut hi = [zero; Q];
        let mut count = 0usize;
        let mut wsum = 0.0;
        // weights (0: unsupported) and bases, one array per basis term, zeroed up to the multiple of 4 at or
        // above m (the shapes read four at a time) and left uninitialised past it
        let m4 = m.div_ceil(4) * 4;
        let mut kw_buf = [const { MaybeUninit::<f64>::uninit() }; BATCH_CANDIDATES_MAX];
        let mut kb_buf = [[const { MaybeUninit::<f64>::uninit() }; BATCH_CANDIDATES_MAX]; Q];
        // SAFETY: m4 ≤ BATCH_CANDIDATES_MAX (a multiple of 4) entries of each array; all-zero bytes are +0.0
        unsafe {
            std::ptr::write_bytes(kw_buf.as_mut_ptr(), 0, m4);
            for b in &mut kb_buf {
                std::ptr::write_bytes(b.as_mut_ptr(), 0, m4);
            }
        }
        // SAFETY: the first m4 entries of each array were just written; nothing reads past them
        let kw: &mut [f64] = unsafe { std::slice::from_raw_parts_mut(kw_buf.as_mut_ptr().cast(), m4) };
        let kb: [&mut [f64]; Q] = kb_buf.each_mut().map(|b| {
            // SAFETY: as for `kw`
            unsafe { std::slice::from_raw_parts_mut(b.as_mut_ptr().cast::<f64>(), m4) }
        });
        for (k, &j) in candidates.iter().enumerate() {
            if let Some((w, p)) = self.weighted_basis::<Q>(x, pos[j as usize]) {
                count += 1;
                wsum += w;
                let plo = _mm256_setr_pd(p[0], p[1], p[2], p[3]);
                let phi = _mm256_setr_pd(p[4], p[5], 0.0, 0.0);
                for r in 0..Q {
                    let wp = _mm256_set1_pd(w * p[r]);
                    if r < 4 {
                        lo[r] = _mm256_add_pd(lo[r], _mm256_mul_pd(wp, plo));
                    }
                    hi[r] = _mm256_add_pd(hi[r], _mm256_mul_pd(wp, phi));
                }
                kw[k] = w;
                for r in 0..Q {
                    kb[r][k] = p[r];
                }
            }
        }
        // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid for both
        let flat = |v: __m256d| unsafe { std::mem::transmute::<__m256d, [f64; 4]>(v) };
        let mut a = [[0.0; Q]; Q];
        for r in 0..Q {
            let h = flat(hi[r]);
            if r < 4 {
                let l = flat(lo[r]);
                a[r][r..4].copy_from_slice(&l[r..4]);
            }
            let c0 = r.max(4);
            a[r][c0..Q].copy_from_slice(&h[c0 - 4..Q - 4]);
        }
        let block3: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| a[r][c]));
        let coef6 = if count > 6 { cholesky_solve_e1(&a) } else { None };
        let coef3 = if count > 3 { cholesky_solve_e1(&block3) } else { None };
        // Φ_k = w_k · Σ_r c_r P_r (summed from 0 in r order), or 0 where unsupported, four candidates at a time
        let shapes = |coef: &[f64], out: &mut [f64]| {
            let mut k = 0;
            while k < m {
                // SAFETY: the slices hold m4 ≥ k + 4 entries
                unsafe {
                    let w = _mm256_loadu_pd(kw.as_ptr().add(k));
                    let mut cp = zero;
                    for r in 0..coef.len() {
                        let b = _mm256_loadu_pd(kb[r].as_ptr().add(k));
                        cp = _mm256_add_pd(cp, _mm256_mul_pd(_mm256_set1_pd(coef[r]), b));
                    }
                    let supported = _mm256_cmp_pd::<_CMP_GT_OQ>(w, zero);
                    let v = flat(_mm256_and_pd(supported, _mm256_mul_pd(w, cp)));
                    let n = (m - k).min(4);
                    out[k..k + n].copy_from_slice(&v[..n]);
                }
                k += 4;
            }
        };
        self.centre_fits_from(&coef6, &coef3, count, wsum, &kw[..m], stab, own, shapes)
    }

    /// The end of both centre fits: the stabilisation fit (quadratic if full, else linear if full, else none)
    /// into `stab` and `self`'s own fit (Shepard fallback) into `own`, from the two Cholesky solutions, the
    /// support count, Σw, the candidates' weights `kw` and `shapes(coef, out)`, which writes w_k·Σ_r c_r P_r.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn centre_fits_from(
        &self,
        coef6: &Option<[f64; 6]>,
        coef3: &Option<[f64; 3]>,
        count: usize,
        wsum: f64,
        kw: &[f64],
        stab: &mut [f64],
        own: &mut [f64],
        shapes: impl Fn(&[f64], &mut [f64]),
    ) -> (bool, MlsFit) {
        let m = kw.len();
        let stab_coef: Option<&[f64]> = match (coef6, coef3) {
            (Some(c6), _) => Some(&c6[..]),
            (None, Some(c3)) => Some(&c3[..]),
            (None, None) => None,
        };
        if let Some(c) = stab_coef {
            shapes(c, stab);
        }
        let own_coef: Option<&[f64]> = match self.basis {
            MlsBasis::Linear => coef3.as_ref().map(|c| &c[..]),
            MlsBasis::Quadratic => coef6.as_ref().map(|c| &c[..]),
        };
        let fit = if count == 0 {
            own[..m].iter_mut().for_each(|v| *v = 0.0);
            MlsFit::Empty
        } else if let Some(c) = own_coef {
            shapes(c, own);
            MlsFit::Full
        } else {
            let inv = 1.0 / wsum;
            for k in 0..m {
                own[k] = kw[k] * inv;
            }
            MlsFit::Shepard
        };
        (stab_coef.is_some(), fit)
    }

    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn batch_n<'a, const N: usize, const P: usize>(
        &self,
        xs: &[f64; P],
        ys: &[f64; P],
        pos: &[[f64; 2]],
        candidates: &[u32],
        phi: &'a mut [MaybeUninit<[f64; P]>],
    ) -> ([MlsFit; P], &'a [[f64; P]]) {
        let rw = self.rw;
        let cut2 = rw * rw * (1.0 + 1e-9);
        let quartic = self.weight == MlsWeight::Quartic;
        // moments a[r][c][point] (upper triangle), support counts and weight sums per point
        let mut a = [[[0.0; P]; N]; N];
        let mut count = [0usize; P];
        let mut wsum = [0.0; P];
        // each candidate's weight and basis at every point, for the second pass (a zero weight: unsupported);
        // left uninitialised, only the first `candidates.len()` are written and read
        let mut kw: [MaybeUninit<[f64; P]>; BATCH_CANDIDATES_MAX] =
            [const { MaybeUninit::uninit() }; BATCH_CANDIDATES_MAX];
        let mut kb: [MaybeUninit<[[f64; P]; N]>; BATCH_CANDIDATES_MAX] =
            [const { MaybeUninit::uninit() }; BATCH_CANDIDATES_MAX];
        for (k, &j) in candidates.iter().enumerate() {
            let q = pos[j as usize];
            let mut w = [0.0; P];
            let mut b = [[0.0; P]; N];
            for p in 0..P {
                // as `weighted_basis`, lane by lane (an unsupported lane gets weight 0, which adds exact
                // zeros to the sums below)
                let dx = q[0] - xs[p];
                let dy = q[1] - ys[p];
                let d2 = dx * dx + dy * dy;
                let wd = if quartic {
                    // `weight_at` without its branches: (q < 1) selects below
                    let q = d2.sqrt() / rw;
                    let q2 = q * q;
                    let poly = 1.0 - 6.0 * q2 + 8.0 * q2 * q - 3.0 * q2 * q2;
                    if q < 1.0 {
                        poly
                    } else {
                        0.0
                    }
                } else {
                    self.weight_at(d2.sqrt())
                };
                w[p] = if d2 <= cut2 && wd > 0.0 { wd } else { 0.0 };
                let (xi, zeta) = (dx / rw, dy / rw);
                let full = [1.0, xi, zeta, xi * xi, xi * zeta, zeta * zeta];
                for r in 0..N {
                    b[r][p] = full[r];
                }
            }
            for p in 0..P {
                count[p] += (w[p] > 0.0) as usize;
                wsum[p] += w[p];
            }
            for r in 0..N {
                for c in r..N {
                    for p in 0..P {
                        let wp = w[p] * b[r][p];
                        a[r][c][p] += wp * b[c][p];
                    }
                }
            }
            kw[k].write(w);
            kb[k].write(b);
        }
        let m = candidates.len();
        // SAFETY: the first `m` entries were written above, and `MaybeUninit<T>` has T's layout
        let kw: &[[f64; P]] = unsafe { std::slice::from_raw_parts(kw.as_ptr().cast(), m) };
        let kb: &[[[f64; P]; N]] = unsafe { std::slice::from_raw_parts(kb.as_ptr().cast(), m) };
        // per point: the full fit's coefficients (coef[r][p]), or the Shepard factor 1/Σw
        let mut fits = [MlsFit::Empty; P];
        let (coef, ok) = cholesky_solve_e1_lanes::<N, P>(&a);
        let mut full = [false; P];
        let mut inv = [0.0; P];
        for p in 0..P {
            if count[p] == 0 {
                continue;
            }
            if count[p] > N && ok[p] {
                full[p] = true;
                fits[p] = MlsFit::Full;
                continue;
            }
            inv[p] = 1.0 / wsum[p];
            fits[p] = MlsFit::Shepard;
        }
        for k in 0..m {
            let (w, b) = (&kw[k], &kb[k]);
            let mut out = [0.0; P];
            for p in 0..P {
                let mut cp = 0.0;
                for r in 0..N {
                    cp += coef[r][p] * b[r][p];
                }
                out[p] = if full[p] { w[p] * cp } else { w[p] * inv[p] };
            }
            phi[k].write(out);
        }
        // SAFETY: the first `m` rows were written just above
        (fits, unsafe { std::slice::from_raw_parts(phi.as_ptr().cast(), m) })
    }

    /// Weight and basis vector of candidate j at `x`, or None outside the support.
    #[inline]
    fn weighted_basis<const N: usize>(&self, x: [f64; 2], pj: [f64; 2]) -> Option<(f64, [f64; N])> {
        let dx = pj[0] - x[0];
        let dy = pj[1] - x[1];
        let d2 = dx * dx + dy * dy;
        // most candidates of a neighbour list lie outside r_w: rejected before the square root and division
        // (with a margin, so the exact test below still decides every case near the edge)
        if d2 > self.rw * self.rw * (1.0 + 1e-9) {
            return None;
        }
        let d = d2.sqrt();
        let w = self.weight_at(d);
        if w <= 0.0 {
            return None;
        }
        let (xi, zeta) = (dx / self.rw, dy / self.rw);
        let full = [1.0, xi, zeta, xi * xi, xi * zeta, zeta * zeta];
        let mut p = [0.0; N];
        p.copy_from_slice(&full[..N]);
        Some((w, p))
    }

    fn for_each_shape_n<const N: usize, C, F>(
        &self,
        x: [f64; 2],
        pos: &[[f64; 2]],
        candidates: C,
        shepard: bool,
        mut f: F,
    ) -> MlsFit
    where
        C: IntoIterator<Item = u32> + Clone,
        F: FnMut(usize, u32, f64),
    {
        let mut a = [[0.0; N]; N];
        let mut count = 0usize;
        let mut wsum = 0.0;
        // the supported candidates' (index, particle, weight, basis) kept for the second pass while they fit here;
        // past that the second pass recomputes them (same values)
        // (left uninitialised: zeroing its 64 entries took 3.4 % of an ISPH_R step; only the first `n_kept`
        // are ever written and read)
        let mut kept: [MaybeUninit<Kept<N>>; KEEP_MAX] = [const { MaybeUninit::uninit() }; KEEP_MAX];
        let mut n_kept = 0usize;
        for (idx, j) in candidates.clone().into_iter().enumerate() {
            if let Some((w, p)) = self.weighted_basis::<N>(x, pos[j as usize]) {
                count += 1;
                wsum += w;
                add_moment(&mut a, w, &p);
                if n_kept < KEEP_MAX {
                    kept[n_kept].write((idx as u32, j, w, p));
                    n_kept += 1;
                }
            }
        }
        if count == 0 {
            return MlsFit::Empty;
        }
        let all_kept = n_kept == count && count <= KEEP_MAX;
        // SAFETY: the first `n_kept` entries were written above, and `MaybeUninit<T>` has T's layout
        let kept: &[Kept<N>] = unsafe { std::slice::from_raw_parts(kept.as_ptr().cast(), n_kept) };
        if count > N {
            if let Some(coef) = cholesky_solve_e1(&a) {
                if all_kept {
                    for &(idx, j, w, p) in kept {
                        let mut cp = 0.0;
                        for r in 0..N {
                            cp += coef[r] * p[r];
                        }
                        f(idx as usize, j, w * cp);
                    }
                    return MlsFit::Full;
                }
                for (idx, j) in candidates.into_iter().enumerate() {
                    if let Some((w, p)) = self.weighted_basis::<N>(x, pos[j as usize]) {
                        let mut cp = 0.0;
                        for r in 0..N {
                            cp += coef[r] * p[r];
                        }
                        f(idx, j, w * cp);
                    }
                }
                return MlsFit::Full;
            }
        }
        if !shepard {
            return MlsFit::Shepard;
        }
        let inv = 1.0 / wsum;
        if all_kept {
            for &(idx, j, w, _) in kept {
                f(idx as usize, j, w * inv);
            }
            return MlsFit::Shepard;
        }
        for (idx, j) in candidates.into_iter().enumerate() {
            if let Some((w, _)) = self.weighted_basis::<N>(x, pos[j as usize]) {
                f(idx, j, w * inv);
            }
        }
        MlsFit::Shepard
    }
}

/// [`cholesky_solve_e1`] on P matrices at once, `a[r][c][p]` (upper triangle): the same operations in the
/// same order in each lane, so each lane's coefficients are bit-identical to it where `ok[p]` (where it
/// returns Some); elsewhere the lane's coefficients are meaningless.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn cholesky_solve_e1_lanes<const N: usize, const P: usize>(
    a: &[[[f64; P]; N]; N],
) -> ([[f64; P]; N], [bool; P]) {
    // every loop over the lanes p is innermost, so that it vectorises
    let mut l = [[[0.0; P]; N]; N];
    let mut hadamard = [1.0; P];
    let mut ok = [true; P];
    for k in 0..N {
        let mut d = a[k][k];
        for m in 0..k {
            for p in 0..P {
                d[p] -= l[k][m][p] * l[k][m][p];
            }
        }
        for p in 0..P {
            let akk = a[k][k][p];
            ok[p] &= akk > 0.0 && d[p] > 0.0;
            hadamard[p] *= d[p] / akk;
            l[k][k][p] = d[p].sqrt();
        }
        for r in k + 1..N {
            let mut s = a[k][r];
            for m in 0..k {
                for p in 0..P {
                    s[p] -= l[r][m][p] * l[k][m][p];
                }
            }
            for p in 0..P {
                l[r][k][p] = s[p] / l[k][k][p];
            }
        }
    }
    for p in 0..P {
        ok[p] &= hadamard[p] >= MIN_HADAMARD_RATIO;
    }
    let mut y = [[0.0; P]; N];
    for r in 0..N {
        let mut s = [if r == 0 { 1.0 } else { 0.0 }; P];
        for m in 0..r {
            for p in 0..P {
                s[p] -= l[r][m][p] * y[m][p];
            }
        }
        for p in 0..P {
            y[r][p] = s[p] / l[r][r][p];
        }
    }
    let mut c = [[0.0; P]; N];
    for r in (0..N).rev() {
        let mut s = y[r];
        for m in r + 1..N {
            for p in 0..P {
                s[p] -= l[m][r][p] * c[m][p];
            }
        }
        for p in 0..P {
            c[r][p] = s[p] / l[r][r][p];
        }
    }
    (c, ok)
}

/// Solve A c = e₁ for a symmetric positive definite A given by its upper triangle (a[r][c], c ≥ r), by
/// Cholesky. None when a pivot is not positive or det A / Π A_kk < MIN_HADAMARD_RATIO.
#[allow(clippy::needless_range_loop)]
fn cholesky_solve_e1<const N: usize>(a: &[[f64; N]; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    let mut hadamard = 1.0;
    for k in 0..N {
        let akk = a[k][k];
        let mut d = akk;
        for m in 0..k {
            d -= l[k][m] * l[k][m];
        }
        if !(akk > 0.0 && d > 0.0) {
            return None;
        }
        hadamard *= d / akk;
        let lkk = d.sqrt();
        l[k][k] = lkk;
        for r in k + 1..N {
            let mut s = a[k][r];
            for m in 0..k {
                s -= l[r][m] * l[k][m];
            }
            l[r][k] = s / lkk;
        }
    }
    if hadamard < MIN_HADAMARD_RATIO {
        return None;
    }
    let mut y = [0.0; N];
    for r in 0..N {
        let mut s = if r == 0 { 1.0 } else { 0.0 };
        for m in 0..r {
            s -= l[r][m] * y[m];
        }
        y[r] = s / l[r][r];
    }
    let mut c = [0.0; N];
    for r in (0..N).rev() {
        let mut s = y[r];
        for m in r + 1..N {
            s -= l[m][r] * c[m];
        }
        c[r] = s / l[r][r];
    }
    Some(c)
}

/// Each lane's fit in the linear batched kernels, from its support count, Σw and whether its Cholesky solve
/// succeeded: none without support, full with more than 3 supported candidates and a solve, else Shepard;
/// and 1/Σw for the Shepard lanes (0 elsewhere).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn linear_fits_of_lanes<const P: usize>(
    count: &[f64; P],
    wsum: &[f64; P],
    ok: &[bool; P],
) -> ([MlsFit; P], [f64; P]) {
    let mut fits = [MlsFit::Empty; P];
    let mut inv = [0.0; P];
    for p in 0..P {
        if count[p] == 0.0 {
            continue;
        }
        if count[p] > 3.0 && ok[p] {
            fits[p] = MlsFit::Full;
            continue;
        }
        inv[p] = 1.0 / wsum[p];
        fits[p] = MlsFit::Shepard;
    }
    (fits, inv)
}

/// Adds w·p pᵀ to the upper triangle of the moment matrix `a` (row by row, as every fit sums it).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn add_moment<const N: usize>(a: &mut [[f64; N]; N], w: f64, p: &[f64; N]) {
    for r in 0..N {
        let wp = w * p[r];
        for c in r..N {
            a[r][c] += wp * p[c];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::neighbours::NeighbourList;
    use crate::core::rng::SplitMix64;

    /// Disordered lattice on [0,1]² with spacing s = 0.05, displaced by k·s·(U − 0.5), k = 1.2.
    fn disordered(seed: u64) -> (Vec<[f64; 2]>, f64) {
        let s = 0.05;
        let mut rng = SplitMix64::new(seed);
        let mut pos = Vec::new();
        for iy in 0..20 {
            for ix in 0..20 {
                let ux = rng.next_f64();
                let uy = rng.next_f64();
                pos.push([
                    (ix as f64 + 0.5 + 1.2 * (ux - 0.5)) * s,
                    (iy as f64 + 0.5 + 1.2 * (uy - 0.5)) * s,
                ]);
            }
        }
        (pos, s)
    }

    fn all_settings(s: f64) -> Vec<Mls> {
        let mut v = Vec::new();
        for basis in [MlsBasis::Linear, MlsBasis::Quadratic] {
            for weight in [MlsWeight::Quartic, MlsWeight::Gaussian] {
                v.push(Mls::new(basis, weight, 2.5 * s));
            }
        }
        v
    }

    #[test]
    fn quartic_weight_values() {
        assert_eq!(quartic_spline(0.0), 1.0);
        assert_eq!(quartic_spline(1.0), 0.0);
        // (1 − q)³(1 + 3q) at q = 0.5: 0.125 · 2.5; exact in binary arithmetic up to one rounding.
        assert!((quartic_spline(0.5) - 0.3125).abs() < 1e-15);
        let m = Mls::new(MlsBasis::Linear, MlsWeight::Gaussian, 2.0);
        assert!((m.weight_at(0.0) - 1.0).abs() < 1e-15);
        assert!(m.weight_at(2.0 * (1.0 - 1e-9)) < 1e-8 && m.weight_at(2.0) == 0.0);
    }

    #[test]
    fn linear_and_quadratic_reproduction_and_partition_of_unity() {
        let (pos, s) = disordered(3);
        let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], 2.5 * s);
        let mut list = NeighbourList::default();
        grid.build(&pos, 2.5 * s, &mut list);
        let lin: Vec<f64> = pos.iter().map(|p| 0.3 - 1.7 * p[0] + 2.9 * p[1]).collect();
        let quad: Vec<f64> = pos
            .iter()
            .map(|p| {
                0.3 - 1.7 * p[0] + 2.9 * p[1] + 4.0 * p[0] * p[0] - 3.0 * p[0] * p[1] + 5.0 * p[1] * p[1]
            })
            .collect();
        let mut rng = SplitMix64::new(99);
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        for m in all_settings(s) {
            let mut full = 0;
            for _ in 0..200 {
                // interior points, so the fit has a full neighbourhood (~20 neighbours within 2.5 s)
                let x = [0.2 + 0.6 * rng.next_f64(), 0.2 + 0.6 * rng.next_f64()];
                out.clear();
                let fit = m.shape_functions_near(&grid, &pos, None, x, &mut scratch, &mut out);
                if fit == MlsFit::Full {
                    full += 1;
                }
                let sum: f64 = out.iter().map(|e| e.1).sum();
                // Σ Φ = 1 holds by construction; values are O(1), so 1e-12 is a few hundred ulps.
                assert!((sum - 1.0).abs() < 1e-12, "partition of unity {sum}");
                let v_lin: f64 = out.iter().map(|&(j, phi)| phi * lin[j as usize]).sum();
                let e_lin = 0.3 - 1.7 * x[0] + 2.9 * x[1];
                // field values O(3); the 3×3 or 6×6 solve is well conditioned (scaled basis): 1e-10 asked.
                assert!((v_lin - e_lin).abs() < 1e-10, "{m:?}: linear {v_lin} vs {e_lin}");
                if m.basis == MlsBasis::Quadratic {
                    let v_q: f64 = out.iter().map(|&(j, phi)| phi * quad[j as usize]).sum();
                    let e_q = 0.3 - 1.7 * x[0] + 2.9 * x[1] + 4.0 * x[0] * x[0] - 3.0 * x[0] * x[1]
                        + 5.0 * x[1] * x[1];
                    // 6×6 solve, Hadamard ratio ~1e-3 here: 1e-9 (asked) leaves ample room for round-off.
                    assert!((v_q - e_q).abs() < 1e-9, "{m:?}: quadratic {v_q} vs {e_q}");
                }
            }
            // every interior evaluation must use the full fit, else the test above proves only Shepard
            assert_eq!(full, 200, "{m:?}");
        }
    }

    #[test]
    fn linear_basis_does_not_reproduce_quadratics() {
        // guards against the quadratic test passing trivially: linear MLS must miss x² by O(r_w²)
        let (pos, s) = disordered(5);
        let m = Mls::new(MlsBasis::Linear, MlsWeight::Quartic, 2.5 * s);
        let f: Vec<f64> = pos.iter().map(|p| p[0] * p[0]).collect();
        let x = [0.5, 0.5];
        let v = m.interpolate(x, &pos, 0..pos.len() as u32, &f);
        assert!((v - 0.25).abs() > 1e-2 * (2.5 * s) * (2.5 * s), "error {}", v - 0.25);
    }

    /// The batched fits equal the one-point fits bit for bit, point by point: full fits inside the cloud,
    /// Shepard fits at its edge and on a line of particles, and empty supports beyond it, for every basis
    /// and weight.
    #[test]
    fn batched_shapes_are_the_one_point_shapes_bit_for_bit() {
        let (mut pos, s) = disordered(11);
        // a line of particles far from the cloud: a singular moment matrix (Shepard) at points on it
        pos.extend((0..6).map(|k| [3.0 + 0.05 * k as f64, 3.0]));
        let mut rng = SplitMix64::new(7);
        let mut fits_seen = [0usize; 3];
        let builds: Vec<Simd> =
            [Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().filter(|b| b.available()).collect();
        for m in all_settings(s) {
            for round in 0..40 {
                // eight points spread ±2 s about a centre inside the cloud, at its edge, beyond it, or on
                // the line (where they stay on it); the candidates are the particles within 5 s of it
                let c = match round % 4 {
                    0 => [0.2 + 0.6 * rng.next_f64(), 0.2 + 0.6 * rng.next_f64()],
                    1 => [-0.05, 0.2 + 0.6 * rng.next_f64()],
                    2 => [1.0 + 2.6 * s, 0.5],
                    _ => [3.1, 3.0],
                };
                let cands: Vec<u32> = (0..pos.len() as u32)
                    .filter(|&j| {
                        let q = pos[j as usize];
                        (q[0] - c[0]).hypot(q[1] - c[1]) < 5.0 * s
                    })
                    .collect();
                let mut spread = || 2.0 * s * (2.0 * rng.next_f64() - 1.0);
                let xs: [f64; 8] = std::array::from_fn(|_| c[0] + spread());
                let ys: [f64; 8] =
                    std::array::from_fn(|_| if round % 4 == 3 { c[1] } else { c[1] + spread() });
                for &build in &builds {
                    let mut buf = vec![MaybeUninit::new([f64::NAN; 8]); cands.len()];
                    let (fits, phi) = m.shapes_batch8(build, &xs, &ys, &pos, &cands, &mut buf);
                    for p in 0..8 {
                        let mut one = vec![None; cands.len()];
                        let fit =
                            m.for_each_shape([xs[p], ys[p]], &pos, cands.iter().copied(), |idx, _, v| {
                                one[idx] = Some(v)
                            });
                        assert_eq!(fits[p], fit, "{m:?} at ({}, {})", xs[p], ys[p]);
                        fits_seen[fit as usize] += 1;
                        for k in 0..cands.len() {
                            match one[k] {
                                Some(v) => assert_eq!(
                                    phi[k][p].to_bits(),
                                    v.to_bits(),
                                    "{m:?}: point {p}, candidate {k}"
                                ),
                                // outside the support: a zero of either sign, which adds nothing to a sum
                                None => assert_eq!(phi[k][p], 0.0, "{m:?}: point {p}, candidate {k}"),
                            }
                        }
                    }
                    // both fits at one point, against the quadratic-then-linear full fits and `self`'s own fit
                    let x = [xs[0], ys[0]];
                    let (mut stab, mut own) = (vec![f64::NAN; cands.len()], vec![f64::NAN; cands.len()]);
                    let (stab_full, fit) = m.centre_shapes_in(build, x, &pos, &cands, &mut stab, &mut own);
                    let one_fit = |mls: Mls, full_only: bool| {
                        let mut v = vec![0.0; cands.len()];
                        let put = |idx: usize, _: u32, phi: f64| v[idx] = phi;
                        let fit = if full_only {
                            mls.for_each_full_shape(x, &pos, cands.iter().copied(), put)
                        } else {
                            mls.for_each_shape(x, &pos, cands.iter().copied(), put)
                        };
                        (fit, v)
                    };
                    let (q, l) = (
                        Mls::new(MlsBasis::Quadratic, m.weight, m.rw),
                        Mls::new(MlsBasis::Linear, m.weight, m.rw),
                    );
                    let want_stab = match (one_fit(q, true), one_fit(l, true)) {
                        ((MlsFit::Full, v), _) | (_, (MlsFit::Full, v)) => Some(v),
                        _ => None,
                    };
                    assert_eq!(stab_full, want_stab.is_some(), "{build:?} {m:?} at {x:?}");
                    let (want_fit, want_own) = one_fit(m, false);
                    assert_eq!(fit, want_fit, "{build:?} {m:?} at {x:?}");
                    let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                    if let Some(v) = want_stab {
                        assert_eq!(bits(&stab), bits(&v), "{build:?} {m:?} at {x:?}: stabilisation fit");
                    }
                    assert_eq!(bits(&own), bits(&want_own), "{build:?} {m:?} at {x:?}: own fit");
                }
            }
        }
        assert!(fits_seen.iter().all(|&c| c > 0), "every kind of fit is exercised: {fits_seen:?}");
    }

    #[test]
    fn shepard_fallback_and_empty() {
        let pos = [[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [5.0, 5.0]];
        let m = Mls::new(MlsBasis::Linear, MlsWeight::Quartic, 0.5);
        let mut out = Vec::new();
        // 3 neighbours within r_w < 3 + 1 → Shepard; weights proportional to w(d)
        let fit = m.shape_functions([0.02, 0.03], &pos, 0..4u32, &mut out);
        assert_eq!(fit, MlsFit::Shepard);
        assert_eq!(out.len(), 3);
        let sum: f64 = out.iter().map(|e| e.1).sum();
        assert!((sum - 1.0).abs() < 1e-15);
        // collinear neighbours: 5 points on a line make A singular → Shepard
        let line: Vec<[f64; 2]> = (0..5).map(|i| [0.05 * i as f64, 0.0]).collect();
        out.clear();
        assert_eq!(m.shape_functions([0.1, 0.0], &line, 0..5u32, &mut out), MlsFit::Shepard);
        out.clear();
        assert_eq!(m.shape_functions([2.0, 2.0], &pos, 0..4u32, &mut out), MlsFit::Empty);
        assert!(out.is_empty());
    }
}
