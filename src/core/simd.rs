//! Which vector build of a hot loop runs on this processor: the portable lane loops, AVX2 + FMA, or
//! AVX-512F. The builds give the same numbers where their loops do the same operations in the same order
//! (the MLS fits of the ISPH_R rows); WCSPH's pair loop agrees to rounding (README, "Determinism").

use std::sync::OnceLock;

/// The vector builds of a hot loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    /// Plain lane loops.
    Portable,
    /// AVX2 + FMA.
    Avx2,
    /// AVX-512F, 8 lanes.
    Avx512,
}

impl Simd {
    /// [`Simd::detect`], read once per process.
    pub fn best() -> Self {
        static BEST: OnceLock<Simd> = OnceLock::new();
        *BEST.get_or_init(Simd::detect)
    }

    /// The best build this processor runs: `ISPHR_NO_AVX2=1` forces the portable one,
    /// `ISPHR_NO_AVX512=1` the AVX2 one.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let has = |f: bool, var: &str| f && std::env::var_os(var).is_none();
            let avx2 = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            let avx512 = std::is_x86_feature_detected!("avx512f");
            if has(avx2, "ISPHR_NO_AVX2") {
                return if has(avx512, "ISPHR_NO_AVX512") { Simd::Avx512 } else { Simd::Avx2 };
            }
        }
        Simd::Portable
    }

    /// Whether this processor can run `self`.
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            let avx512 = std::is_x86_feature_detected!("avx512f");
            match self {
                Simd::Portable => true,
                Simd::Avx2 => avx2,
                Simd::Avx512 => avx2 && avx512,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Simd::Portable
        }
    }
}
