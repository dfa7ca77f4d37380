//! Error and smoothness measures for time series (docs/method.md §13): the sloshing elevation error
//! E_rη, the pressure-convergence error E_rp, a roughness (high-pass RMS) of pressure histories, and a
//! centred moving average on any time grid.
//! Inputs are plain slices sampled on a common time grid, uniform except for the moving average; results
//! are dimensionless (E_rη, E_rp) or in the units of the signal (roughness, moving average).

/// Sloshing elevation error E_rη = (1/N_t) Σ_i |η_i − η_i^a| / d (mean absolute, method.md §13,
/// §15 Q9), with η, η^a (m) on the same N_t output times and d the still depth (m). Panics on empty or
/// mismatched inputs.
pub fn elevation_error(eta: &[f64], eta_analytic: &[f64], d: f64) -> f64 {
    assert!(
        !eta.is_empty() && eta.len() == eta_analytic.len(),
        "elevation series must match and be non-empty"
    );
    assert!(d > 0.0, "depth must be positive");
    eta.iter().zip(eta_analytic).map(|(a, b)| (a - b).abs()).sum::<f64>() / (eta.len() as f64 * d)
}

/// Pressure convergence error E_rp = (1/N_t) Σ_i |p_i − p_i0| / max_i |p_i0| (method.md §13,
/// Fig. 13b), with p_i0 the reference (finest) run on the same N_t times; any consistent pressure unit.
/// Panics on empty or mismatched inputs or an identically zero reference.
pub fn pressure_error(p: &[f64], p_reference: &[f64]) -> f64 {
    assert!(!p.is_empty() && p.len() == p_reference.len(), "pressure series must match and be non-empty");
    let scale = p_reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "reference pressure is identically zero");
    p.iter().zip(p_reference).map(|(a, b)| (a - b).abs()).sum::<f64>() / (p.len() as f64 * scale)
}

/// Relative tolerance on the sample spacing for [`roughness`]: |Δt_k − Δt̄| ≤ 1e−3·Δt̄. A spacing jitter
/// of 0.1 % moves the filter's cut-off by 0.1 %, negligible for a diagnostic; it admits times written
/// with 6 decimals at Δt~ ≥ 0.001.
pub const UNIFORM_SAMPLING_RTOL: f64 = 1e-3;

/// Result of [`roughness`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roughness {
    /// RMS of the high-passed signal over the interior samples (signal units).
    pub rms: f64,
    /// Samples in the moving average, 2m + 1 (odd).
    pub window_samples: usize,
    /// Samples that entered the RMS: N − 2m.
    pub samples_used: usize,
}

/// Roughness of a history: RMS of the signal minus its centred moving average.
///
/// With uniform spacing Δt (asserted to [`UNIFORM_SAMPLING_RTOL`]), the box filter covers 2m + 1
/// samples with 2m + 1 = the odd integer nearest to `window`/Δt (rounded up when even), so its
/// effective length is (2m + 1)Δt ≈ `window` (same units as `t`, e.g. t~ with window 0.1). Then
/// r_i = f_i − (1/(2m+1)) Σ_{k=−m..m} f_{i+k} and rms = sqrt(mean r_i²) over the interior samples
/// i ∈ [m, N−1−m] only, where the window fits (edges are dropped, not padded). The filter removes a
/// sinusoid whose period divides (2m + 1)Δt exactly and passes slow ones almost unchanged:
/// a sinusoid of angular frequency ω keeps the fraction 1 − D(ω), D = sin((2m+1)ωΔt/2)/((2m+1) sin(ωΔt/2)).
/// Returns `None` when no interior sample exists.
pub fn roughness(t: &[f64], signal: &[f64], window: f64) -> Option<Roughness> {
    assert_eq!(t.len(), signal.len(), "time and signal differ in length");
    if t.len() < 2 {
        return None;
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    assert!(dt > 0.0, "times must increase");
    assert!(
        t.windows(2).all(|w| ((w[1] - w[0]) - dt).abs() <= UNIFORM_SAMPLING_RTOL * dt),
        "roughness needs uniform sampling"
    );
    assert!(window > 0.0, "window must be positive");
    let mut nw = (window / dt).round().max(1.0) as usize;
    if nw.is_multiple_of(2) {
        nw += 1;
    }
    let m = nw / 2;
    if signal.len() < nw {
        return None;
    }
    let inv = 1.0 / nw as f64;
    let mut sum2 = 0.0;
    for i in m..signal.len() - m {
        let mean = signal[i - m..=i + m].iter().sum::<f64>() * inv;
        let r = signal[i] - mean;
        sum2 += r * r;
    }
    let used = signal.len() - 2 * m;
    Some(Roughness { rms: (sum2 / used as f64).sqrt(), window_samples: nw, samples_used: used })
}

/// Centred moving average of `q` sampled at increasing times `t`: each sample becomes the mean of the
/// finite samples within `width`/2 of it (NaN where there are none). `width` ≤ 0 returns `q` as it is.
/// O(n): the window's ends only move forward. Unlike the box filter of [`roughness`] it needs no uniform
/// sampling and keeps the ends (with a one-sided window); used to find the violent sloshing's impacts.
pub fn moving_average(t: &[f64], q: &[f64], width: f64) -> Vec<f64> {
    assert_eq!(t.len(), q.len(), "time and signal differ in length");
    if !(width > 0.0) {
        return q.to_vec();
    }
    let half = 0.5 * width;
    let (mut lo, mut hi) = (0usize, 0usize);
    let (mut sum, mut count) = (0.0f64, 0usize);
    let mut out = Vec::with_capacity(q.len());
    for k in 0..t.len() {
        while hi < t.len() && t[hi] <= t[k] + half {
            if q[hi].is_finite() {
                sum += q[hi];
                count += 1;
            }
            hi += 1;
        }
        while t[lo] < t[k] - half {
            if q[lo].is_finite() {
                sum -= q[lo];
                count -= 1;
            }
            lo += 1;
        }
        // start the running sum afresh whenever the window empties, so its rounding does not carry on
        if count == 0 {
            sum = 0.0;
        }
        out.push(if count > 0 { sum / count as f64 } else { f64::NAN });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn elevation_error_of_a_constant_offset_is_the_offset_over_depth() {
        let a: Vec<f64> = (0..100).map(|k| (0.1 * k as f64).sin() * 1e-3).collect();
        let b: Vec<f64> =
            a.iter().enumerate().map(|(k, v)| v + if k % 2 == 0 { 2e-4 } else { -2e-4 }).collect();
        let e = elevation_error(&b, &a, 0.5);
        assert!((e - 4e-4).abs() < 1e-15, "{e}");
        assert_eq!(elevation_error(&a, &a, 0.5), 0.0);
    }

    #[test]
    fn pressure_error_is_normalised_by_the_reference_peak() {
        let p0 = vec![0.0, 1.0, -4.0, 2.0];
        let p = vec![0.4, 1.0, -4.4, 2.0];
        // (0.4 + 0 + 0.4 + 0) / (4 · 4) = 0.05
        assert!((pressure_error(&p, &p0) - 0.05).abs() < 1e-15);
    }

    fn grid(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|k| k as f64 * dt).collect()
    }

    /// Fraction of a sinusoid of angular frequency w left by the box filter (see `roughness`).
    fn pass_fraction(w: f64, nw: usize, dt: f64) -> f64 {
        1.0 - (nw as f64 * w * dt / 2.0).sin() / (nw as f64 * (w * dt / 2.0).sin())
    }

    #[test]
    fn smooth_sine_has_tiny_roughness_given_by_the_filter_response() {
        // unit sine of period 2 (t~), Δt~ = 0.002, window 0.1 → 51 samples
        let dt = 0.002;
        let t = grid(10_001, dt);
        let f: Vec<f64> = t.iter().map(|t| (PI * t).sin()).collect();
        let r = roughness(&t, &f, 0.1).unwrap();
        assert_eq!((r.window_samples, r.samples_used), (51, 10_001 - 50));
        let want = pass_fraction(PI, 51, dt) / 2f64.sqrt();
        eprintln!("roughness of a smooth unit sine: {:.4e} (filter response predicts {want:.4e})", r.rms);
        // The interior spans 9.95 periods, not an integer number: mean(sin²) is off 1/2 by at most
        // 1/(2ωT) = 1/(2π·19.9) ≈ 0.8 %, i.e. ≤ 0.4 % in the RMS; allow 1 %.
        assert!((r.rms / want - 1.0).abs() < 0.01, "{} vs {want}", r.rms);
        assert!(r.rms < 5e-3, "a smooth sine should be nearly invisible to the filter");
    }

    #[test]
    fn added_high_frequency_component_comes_back_as_its_rms() {
        let dt = 0.002;
        let t = grid(10_001, dt);
        // two periods exactly in the 51-sample window: the moving average removes it entirely
        let wh = 2.0 * 2.0 * PI / (51.0 * dt);
        let b = 0.05;
        let f: Vec<f64> = t.iter().map(|t| (PI * t).sin() + b * (wh * t).sin()).collect();
        let r = roughness(&t, &f, 0.1).unwrap();
        let low = pass_fraction(PI, 51, dt) / 2f64.sqrt();
        let want = (b * b / 2.0 + low * low).sqrt();
        eprintln!(
            "roughness with B = {b} at 25.5 samples/period: {:.6e} (B/√2 = {:.6e})",
            r.rms,
            b / 2f64.sqrt()
        );
        // The high-pass output is B sin + the small slow residual; their cross term and the sin²
        // mean over 9951 samples (390 fast periods) deviate by O(1/390) ≈ 0.3 %; allow 1 %.
        assert!((r.rms / want - 1.0).abs() < 0.01, "{} vs {want}", r.rms);
    }

    #[test]
    fn short_series_give_none() {
        let t = grid(30, 0.01);
        let f = vec![1.0; 30];
        assert!(roughness(&t, &f, 0.5).is_none());
        assert!(roughness(&t, &f, 0.05).unwrap().rms < 1e-15);
    }

    #[test]
    #[should_panic(expected = "uniform sampling")]
    fn uneven_sampling_is_rejected() {
        let t = vec![0.0, 0.1, 0.2, 0.35, 0.4];
        roughness(&t, &[0.0; 5], 0.2);
    }

    #[test]
    fn the_moving_average_is_exact_on_a_line_and_skips_missing_samples() {
        let t: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
        // a line: the centred mean over a symmetric window (5 samples each side; no sample on its edge,
        // where rounding would decide) is the value itself, away from the ends
        let q: Vec<f64> = t.iter().map(|&t| 3.0 * t - 1.0).collect();
        let m = moving_average(&t, &q, 0.105);
        for k in 5..=95 {
            assert!((m[k] - q[k]).abs() < 1e-12, "t = {}: {} vs {}", t[k], m[k], q[k]);
        }
        // at the ends the window is one-sided: the mean of the first 6 samples
        assert!((m[0] - (0..6).map(|k| q[k]).sum::<f64>() / 6.0).abs() < 1e-12);
        // width 0 leaves the signal as it is
        assert_eq!(moving_average(&t, &q, 0.0), q);
        // NaN samples are left out of the means; a window of NaN alone gives NaN
        let mut g = vec![2.0; t.len()];
        g[50] = f64::NAN;
        g[51] = f64::NAN;
        let mg = moving_average(&t, &g, 0.1);
        assert!(mg.iter().all(|&v| v == 2.0), "{mg:?}");
        let mut h = vec![f64::NAN; t.len()];
        h[0] = 1.0;
        let mh = moving_average(&t, &h, 0.02);
        assert_eq!((mh[0], mh[1]), (1.0, 1.0));
        assert!(mh[2].is_nan() && mh[100].is_nan());
    }
}
