//! Linear potential-flow solution for small-amplitude sway sloshing (docs/method.md §12.4, eq. 34;
//! oracle §14.4): free-surface elevation η(x, t) in a tank x ∈ [−L/2, L/2] of depth d swayed by
//! X_s(t) = a0(1 − cos ωt), fluid at rest at t = 0. SI units (m, s, rad/s); η is measured upward from
//! the still level in the tank frame. The per-mode coefficients are precomputed at construction.

use std::f64::consts::PI;

/// Default number of odd modes; [`SloshingAnalytic::paper_case`] gives the 1/N truncation estimate
/// behind it (≈ 5e−5 relative error at the smallest tabulated |η|).
pub const DEFAULT_SLOSHING_MODES: usize = 4000;

/// One odd mode n: wavenumber, natural frequency and amplitude of its term in η.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mode {
    /// k_n = nπ/L (1/m).
    k: f64,
    /// ω_n = sqrt(g k_n tanh(k_n d)) (rad/s).
    omega_n: f64,
    /// C_n = (4 a0 ω²/L) tanh(k_n d) / (k_n (ω_n² − ω²)) (m).
    amplitude: f64,
}

/// η(x, t) = Σ_{n = 1, 3, 5, …} C_n (cos ωt − cos ω_n t) cos(k_n (x + L/2)),
/// C_n = (4 a0 ω²/L) tanh(k_n d) / (k_n (ω_n² − ω²)), k_n = nπ/L, ω_n² = g k_n tanh(k_n d),
/// truncated after `n_modes` odd modes (n ≤ 2·n_modes − 1). Valid for a0ω/sqrt(gd) ≪ 1 and ω away
/// from every ω_n. The fields are read through accessors because the mode table depends on them.
#[derive(Debug, Clone, PartialEq)]
pub struct SloshingAnalytic {
    l: f64,
    d: f64,
    a0: f64,
    omega: f64,
    g: f64,
    n_modes: usize,
    modes: Vec<Mode>,
}

impl SloshingAnalytic {
    /// Tank length `l` (m), still depth `d` (m), sway amplitude `a0` (m), forcing frequency `omega`
    /// (rad/s), gravity `g` (m/s²), number of odd modes `n_modes` (≥ 1).
    pub fn new(l: f64, d: f64, a0: f64, omega: f64, g: f64, n_modes: usize) -> Self {
        assert!(l > 0.0 && d > 0.0 && g > 0.0 && omega >= 0.0, "sloshing: bad tank or forcing");
        assert!(n_modes >= 1, "sloshing: need at least one mode");
        let modes = (0..n_modes)
            .map(|m| {
                let n = 2 * m + 1;
                let k = n as f64 * PI / l;
                let th = (k * d).tanh();
                let w2 = g * k * th;
                assert!(
                    (w2 - omega * omega).abs() > 1e-9 * w2,
                    "sloshing: forcing at resonance with mode {n}"
                );
                Mode {
                    k,
                    omega_n: w2.sqrt(),
                    amplitude: 4.0 * a0 * omega * omega / l * th / (k * (w2 - omega * omega)),
                }
            })
            .collect();
        Self { l, d, a0, omega, g, n_modes, modes }
    }

    /// Same, with the forcing given as a ratio of the first natural frequency: ω = `ratio`·ω1.
    pub fn with_frequency_ratio(l: f64, d: f64, a0: f64, ratio: f64, g: f64, n_modes: usize) -> Self {
        let k1 = PI / l;
        let omega1 = (g * k1 * (k1 * d).tanh()).sqrt();
        Self::new(l, d, a0, ratio * omega1, g, n_modes)
    }

    /// The paper's case §12.4: d = 0.5 m, L = 2d, a0 = 0.001d, ω = 0.8ω1, g = 9.81, with
    /// [`DEFAULT_SLOSHING_MODES`] odd modes.
    ///
    /// Mode count: at the wall the terms fall as n⁻² (C_n → 4a0ω²L/(gπ²n²)), so the tail after N odd
    /// modes is about (4a0ω²L/(gπ²))·cos ωt/(4N) = 9.3e−8·d·(2000/N)·|cos ωt|, coherent with the forcing;
    /// the cos ω_n t part of the tail dephases and is smaller. The smallest tabulated |η| (t~ = 50,
    /// 5.5e−4·d, where |cos ωt| = 0.63) then has relative error ≈ 1.1e−4·(2000/N): N = 4000 gives ≈ 5e−5,
    /// a factor 4 inside the 2e−4 test tolerance. The cost is 4000 cosines per evaluation (tens of µs).
    pub fn paper_case() -> Self {
        let d = 0.5;
        Self::with_frequency_ratio(2.0 * d, d, 0.001 * d, 0.8, 9.81, DEFAULT_SLOSHING_MODES)
    }

    /// Tank length L (m).
    pub fn l(&self) -> f64 {
        self.l
    }
    /// Still-water depth d (m).
    pub fn d(&self) -> f64 {
        self.d
    }
    /// Sway amplitude a0 (m).
    pub fn a0(&self) -> f64 {
        self.a0
    }
    /// Forcing frequency ω (rad/s).
    pub fn omega(&self) -> f64 {
        self.omega
    }
    /// Gravity g (m/s²).
    pub fn g(&self) -> f64 {
        self.g
    }
    /// Number of odd modes kept.
    pub fn n_modes(&self) -> usize {
        self.n_modes
    }

    /// Natural frequency of mode `n` (any n ≥ 1, not only the odd ones summed):
    /// ω_n = sqrt(g k_n tanh(k_n d)), k_n = nπ/L (rad/s).
    pub fn omega_n(&self, n: usize) -> f64 {
        let k = n as f64 * PI / self.l;
        (self.g * k * (k * self.d).tanh()).sqrt()
    }

    /// Tank displacement X_s(t) = a0(1 − cos ωt) (m).
    pub fn displacement(&self, t: f64) -> f64 {
        self.a0 * (1.0 - (self.omega * t).cos())
    }

    /// Tank acceleration Ẍ_s(t) = a0ω² cos ωt (m/s²); the tank-frame body force is (−Ẍ_s, −g).
    pub fn acceleration(&self, t: f64) -> f64 {
        self.a0 * self.omega * self.omega * (self.omega * t).cos()
    }

    /// Free-surface elevation η(x, t) (m), x ∈ [−L/2, L/2] from the tank centre, t (s).
    pub fn eta(&self, x: f64, t: f64) -> f64 {
        let c = (self.omega * t).cos();
        let xi = x + 0.5 * self.l;
        self.modes.iter().map(|m| m.amplitude * (c - (m.omega_n * t).cos()) * (m.k * xi).cos()).sum()
    }

    /// η at the left wall x = −L/2, where every cos(k_n(x + L/2)) = 1 (m).
    pub fn eta_left_wall(&self, t: f64) -> f64 {
        let c = (self.omega * t).cos();
        self.modes.iter().map(|m| m.amplitude * (c - (m.omega_n * t).cos())).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// method.md §14.4: (t~ = t·sqrt(g/d), η/d) at the left wall, converged to the last digit.
    const ORACLE: [(f64, f64); 6] = [
        (5.0, -1.777444e-3),
        (10.0, -3.868620e-3),
        (20.0, 1.143505e-3),
        (30.0, -1.639398e-3),
        (40.0, 2.957271e-3),
        (50.0, 5.503316e-4),
    ];

    fn rel_errors(s: &SloshingAnalytic) -> Vec<f64> {
        let t_ref = (s.d() / s.g()).sqrt();
        ORACLE
            .iter()
            .map(|&(tt, want)| (s.eta_left_wall(tt * t_ref) / s.d() - want).abs() / want.abs())
            .collect()
    }

    #[test]
    fn first_natural_frequency_and_forcing_match_the_paper() {
        let s = SloshingAnalytic::paper_case();
        // 5.316553 and 4.253243 are printed to 7 digits: 1e-6 absolute is half a unit of the last one.
        assert!((s.omega_n(1) - 5.316553).abs() < 1e-6, "ω1 = {}", s.omega_n(1));
        assert!((s.omega() - 4.253243).abs() < 1e-6, "ω = {}", s.omega());
        assert_eq!((s.l(), s.d(), s.a0(), s.n_modes()), (1.0, 0.5, 0.0005, DEFAULT_SLOSHING_MODES));
    }

    #[test]
    fn left_wall_matches_the_converged_oracle() {
        let s = SloshingAnalytic::paper_case();
        let e = rel_errors(&s);
        eprintln!("sloshing oracle relative errors ({} modes): {e:?}", s.n_modes());
        // 2e-4 from the brief; the 1/N estimate in `paper_case` predicts ≤ 5e-5 at t~ = 50.
        assert!(e.iter().all(|&v| v <= 2e-4), "{e:?}");
    }

    #[test]
    fn truncation_error_falls_like_one_over_the_mode_count() {
        // Error at t~ = 10 (the largest |η| of the table, so the oracle's 7 digits resolve 1e-6 relative).
        let err = |n: usize| {
            let s = SloshingAnalytic::with_frequency_ratio(1.0, 0.5, 0.0005, 0.8, 9.81, n);
            let t = 10.0 * (0.5f64 / 9.81).sqrt();
            (s.eta_left_wall(t) / 0.5 - ORACLE[1].1).abs()
        };
        let (e100, e200, e400, e800) = (err(100), err(200), err(400), err(800));
        eprintln!(
            "truncation |Δη|/d at t~=10: N=100 {e100:.3e}, 200 {e200:.3e}, 400 {e400:.3e}, 800 {e800:.3e}"
        );
        // 1/N predicts ratio 2 per doubling; the dephasing cos ω_n t part of the tail adds a small
        // irregular piece, so accept 1.6–2.5.
        for (a, b) in [(e100, e200), (e200, e400), (e400, e800)] {
            let r = a / b;
            assert!(r > 1.6 && r < 2.5, "doubling ratio {r}");
        }
        // and the magnitude matches the estimate 9.3e-8·d·(2000/N)·|cos ωt| /d within a factor 2
        let s = SloshingAnalytic::paper_case();
        let c = (s.omega() * 10.0 * (0.5f64 / 9.81).sqrt()).cos().abs();
        let est = 4.0 * s.a0() * s.omega().powi(2) * s.l() / (9.81 * PI * PI) / (4.0 * 400.0) / 0.5 * c;
        assert!(e400 / est > 0.5 && e400 / est < 2.0, "e400 = {e400:.3e}, estimate {est:.3e}");
    }

    #[test]
    fn maximum_elevation_over_the_run() {
        // max |η| over t~ ∈ [0, 50], sampled at Δt~ = 0.002 (the ISPH step): the peak is smooth
        // (period 2π/ω ≈ 6.5 t~), so sampling loses ≤ (ωΔt)²/8 ≈ 1e-6 relative.
        let s = SloshingAnalytic::paper_case();
        let t_ref = (s.d() / s.g()).sqrt();
        let mut max = 0.0f64;
        for k in 0..=25_000 {
            max = max.max((s.eta_left_wall(0.002 * k as f64 * t_ref) / s.d()).abs());
        }
        eprintln!("max |η|/d over [0, 50] = {max:.6e}");
        // Measured 4.48888e-3 at t~ = 39.244 (4.48893e-3 there with 4e5 modes), stable from Δt~ = 0.0005
        // to 0.008: method.md's "4.487e-3" is low by 0.04 %. Accept ±0.1 % of 4.487e-3, and pin our value
        // to the 4000-mode truncation (≈ 1e-5 relative at this peak).
        assert!((max - 4.487e-3).abs() < 4.5e-6, "{max}");
        assert!((max - 4.48893e-3).abs() < 1e-7, "{max}");
    }

    #[test]
    fn general_x_agrees_with_the_wall_form_and_is_antisymmetric() {
        let s = SloshingAnalytic::paper_case();
        for &t in &[0.3, 1.7, 5.0] {
            assert_eq!(s.eta(-0.5, t), s.eta_left_wall(t));
            // odd modes only: η(−x) = −η(x), so the centre stays at rest
            let (a, b) = (s.eta(-0.3, t), s.eta(0.3, t));
            assert!((a + b).abs() < 1e-12 * a.abs().max(1e-9), "{a} {b}");
            assert!(s.eta(0.0, t).abs() < 1e-15);
        }
        // at rest initially
        assert_eq!(s.eta_left_wall(0.0), 0.0);
    }
}
