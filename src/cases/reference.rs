//! Published reference curves for the benchmarks (docs/method.md §12.1–12.3, §12.6) and the
//! dam-break front-error metric.
//!
//! The CSVs in `data/reference/` are embedded at compile time (see `data/reference/SOURCES.md`).
//! Every series is converted to the project's scaling on load: dam break by H and g
//! (t~ = t·sqrt(g/H), p~ = p/(ρgH)), front as X_f/L; the cavity by the side and the lid speed.

const MARTIN_MOYCE_CSV: &str =
    include_str!("../../data/reference/martin_moyce1952_n2eq2_front_table2_ocellaris.csv");
const KOSHIZUKA_OKA_CSV: &str =
    include_str!("../../data/reference/koshizuka_oka1996_front_experiment_pysph.csv");
const ZHOU_P1_CSV: &str =
    include_str!("../../data/reference/zhou1999_buchner2002_P1_pressure_trixiparticles.csv");
const GHIA_U_CSV: &str = include_str!("../../data/reference/ghia1982_u_vertical_centreline_x0.5.csv");

/// A reference curve y(x), sorted by x (ascending, ties kept in file order).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSeries {
    /// Machine-friendly name, e.g. `"martin_moyce_1952_front"`.
    pub name: String,
    /// Short citation for a plot legend, e.g. `"Martin & Moyce (1952)"`.
    pub citation: String,
    /// Abscissa, ascending.
    pub x: Vec<f64>,
    /// Ordinate at each `x`.
    pub y: Vec<f64>,
}

impl ReferenceSeries {
    /// Series from unsorted pairs; sorts by x (stable) and checks the values are finite.
    pub fn from_pairs(name: &str, citation: &str, mut pairs: Vec<(f64, f64)>) -> Self {
        assert!(
            pairs.iter().all(|(a, b)| a.is_finite() && b.is_finite()),
            "reference series {name}: non-finite value"
        );
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (x, y) = pairs.into_iter().unzip();
        Self { name: name.to_string(), citation: citation.to_string(), x, y }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the series has no point.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Linear interpolation at `x`; `None` outside [x_first, x_last].
    pub fn at(&self, x: f64) -> Option<f64> {
        interpolate_linear(&self.x, &self.y, x)
    }

    /// Martin & Moyce (1952), Table 2, n² = 2 column: surge front X_f/L against t~ = t·sqrt(g/H).
    ///
    /// The table gives T = t·sqrt(2g/a) and Z = x/a with a = L the column base and H = 2a, so
    /// t~ = T/2 and X_f/L = Z. 15 points, t~ ∈ [0.205, 1.665].
    pub fn martin_moyce_1952_front() -> Self {
        let pairs = parse_csv(MARTIN_MOYCE_CSV, 2).map(|r| (0.5 * r[0], r[1])).collect();
        Self::from_pairs("martin_moyce_1952_front", "Martin & Moyce (1952)", pairs)
    }

    /// Koshizuka & Oka (1996) experiment, same n² = 2 column: X_f/L against t~ = t·sqrt(g/H).
    ///
    /// The file gives T = t·sqrt(2g/L) and Z = x/L; with H = 2L, t~ = T/2. 9 points, t~ ∈ [0, 1.548].
    pub fn koshizuka_oka_1996_front() -> Self {
        let pairs = parse_csv(KOSHIZUKA_OKA_CSV, 2).map(|r| (0.5 * r[0], r[1])).collect();
        Self::from_pairs("koshizuka_oka_1996_front", "Koshizuka & Oka (1996)", pairs)
    }

    /// Zhou, De Kat & Buchner (1999) dam break, sensor P1 on the far wall, digitised by Buchner (2002):
    /// p/(ρgH) against t~ = t·sqrt(g/H), H = 0.6 m. 98 points, sorted here (the file is not).
    /// The sensor centre is 0.16 m = 0.267H above the bed in the experiment.
    pub fn zhou_1999_p1_pressure() -> Self {
        let pairs = parse_csv(ZHOU_P1_CSV, 2).map(|r| (r[0], r[1])).collect();
        Self::from_pairs("zhou_1999_p1_pressure", "Zhou et al. (1999)", pairs)
    }

    /// Ghia, Ghia & Shin (1982) Table I: u/U on the vertical centreline x = 0.5 of the unit cavity, against
    /// y (ascending, 17 points including the walls), for `re` ∈ {100, 400, 1000}; `None` otherwise.
    pub fn ghia_1982_u_centreline(re: u32) -> Option<Self> {
        let col = match re {
            100 => 2,
            400 => 3,
            1000 => 4,
            _ => return None,
        };
        let pairs = parse_csv(GHIA_U_CSV, 5).map(|r| (r[1], r[col])).collect();
        Some(Self::from_pairs(
            &format!("ghia_1982_u_x0.5_re{re}"),
            &format!("Ghia et al. (1982), Re = {re}"),
            pairs,
        ))
    }
}

/// Rows of a comma-separated table with one header line and `ncols` numeric columns.
/// Panics on malformed data: the inputs are embedded at compile time and checked by the tests.
fn parse_csv(text: &'static str, ncols: usize) -> impl Iterator<Item = Vec<f64>> {
    text.lines().skip(1).filter(|l| !l.trim().is_empty()).map(move |line| {
        let row: Vec<f64> = line
            .split(',')
            .map(|f| f.trim().parse::<f64>().unwrap_or_else(|e| panic!("bad number {f:?} in {line:?}: {e}")))
            .collect();
        assert_eq!(row.len(), ncols, "expected {ncols} columns in {line:?}");
        row
    })
}

/// Linear interpolation of the table (xs, ys) at `x`, xs ascending; `None` outside [xs₀, xs_last]
/// or for an empty table. At a repeated abscissa the first matching segment is used.
pub fn interpolate_linear(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    assert_eq!(xs.len(), ys.len(), "interpolation table columns differ in length");
    let (&first, &last) = (xs.first()?, xs.last()?);
    if !(x >= first && x <= last) {
        return None;
    }
    // first index with xs[k] >= x
    let k = xs.partition_point(|&v| v < x);
    if xs[k] == x {
        return Some(ys[k]);
    }
    let (x0, x1, y0, y1) = (xs[k - 1], xs[k], ys[k - 1], ys[k]);
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// Lower and upper bound of the front-error window in the experiments' time T = 2·t~.
pub const FRONT_ERROR_T_WINDOW: (f64, f64) = (0.5, 2.5);

/// Result of [`front_error`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontError {
    /// Mean relative error (dimensionless); NaN when no point was used.
    pub mean_relative_error: f64,
    /// Number of reference points that entered the mean.
    pub points_used: usize,
}

/// Mean relative error of a simulated dam-break front against a reference front.
///
/// E = (1/N) Σ_k |X_sim(t~_k) − X_ref,k| / X_ref,k over the reference points k with
/// 0.5 ≤ T_k ≤ 2.5, T_k = 2·t~_k (the experiments' time t·sqrt(2g/L), [`FRONT_ERROR_T_WINDOW`], bounds
/// inclusive) **and** t~_k inside the simulated time range; X_sim(t~_k) is the linear interpolation of
/// the simulated series at the reference time. Both series are in the same units (X_f/L against
/// t~ = t·sqrt(g/H) for [`ReferenceSeries::martin_moyce_1952_front`]); the ratio does not depend on the
/// length scale. `sim_t` must be non-decreasing. Martin & Moyce uses 8 points, Koshizuka & Oka 5, when
/// the simulation covers t~ ∈ [0.25, 1.25].
pub fn front_error(sim_t: &[f64], sim_front: &[f64], reference: &ReferenceSeries) -> FrontError {
    assert_eq!(sim_t.len(), sim_front.len(), "simulated time and front differ in length");
    assert!(sim_t.windows(2).all(|w| w[0] <= w[1]), "simulated times must be non-decreasing");
    let (lo, hi) = FRONT_ERROR_T_WINDOW;
    let (mut sum, mut n) = (0.0, 0usize);
    for (&t, &x_ref) in reference.x.iter().zip(&reference.y) {
        let big_t = 2.0 * t;
        if big_t < lo || big_t > hi {
            continue;
        }
        if let Some(x_sim) = interpolate_linear(sim_t, sim_front, t) {
            sum += (x_sim - x_ref).abs() / x_ref;
            n += 1;
        }
    }
    FrontError { mean_relative_error: if n > 0 { sum / n as f64 } else { f64::NAN }, points_used: n }
}

/// Least-squares slope dX/dt~ of a front over the samples whose X lies in `band` (inclusive), in the
/// series' own units (X_f/L per t~ for the dam break). A band of positions, not of times, so that fronts
/// that run at different speeds are compared over the same stretch of the tank, before any of them
/// reaches the far wall. `None` unless the front crossed the whole band (a sample below it and one above
/// it, so that a run that stopped inside the band is not fitted on part of it) with at least 3 samples
/// inside.
pub fn front_speed(t: &[f64], x: &[f64], band: (f64, f64)) -> Option<f64> {
    assert_eq!(t.len(), x.len(), "time and front differ in length");
    if !(x.iter().any(|&v| v < band.0) && x.iter().any(|&v| v > band.1)) {
        return None;
    }
    let pts = || t.iter().zip(x).filter(|&(_, &x)| x >= band.0 && x <= band.1);
    let n = pts().count();
    if n < 3 {
        return None;
    }
    let (mt, mx) = pts().fold((0.0, 0.0), |(a, b), (&t, &x)| (a + t, b + x));
    let (mt, mx) = (mt / n as f64, mx / n as f64);
    let (sxy, sxx) =
        pts().fold((0.0, 0.0), |(a, b), (&t, &x)| (a + (t - mt) * (x - mx), b + (t - mt) * (t - mt)));
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The time shift Δ (t~) that minimises [`front_error`] when the simulated front is compared at
/// t~_k − Δ instead of t~_k (Δ > 0: the simulation is Δ ahead of the reference), searched on the grid
/// `range.0, range.0 + step, …, range.1`; only shifts at which every reference point of the window is
/// still inside the simulated time range, and the error is finite, count. Returns (Δ, the error at Δ), or
/// `None` if no shift counts or if the best one is the first or last that counts while the grid goes on
/// beyond it (a minimum set by where the run starts or stops, e.g. a run that failed early, not by the
/// fit). The first of equal minima (smallest Δ) is kept.
pub fn front_time_shift(
    sim_t: &[f64],
    sim_front: &[f64],
    reference: &ReferenceSeries,
    range: (f64, f64),
    step: f64,
) -> Option<(f64, FrontError)> {
    assert!(step > 0.0 && range.1 >= range.0, "bad shift grid");
    let (lo, hi) = FRONT_ERROR_T_WINDOW;
    let window = reference.x.iter().filter(|&&t| (lo..=hi).contains(&(2.0 * t))).count();
    let n = ((range.1 - range.0) / step).round() as usize;
    let (mut best, mut first, mut last): (Option<(usize, FrontError)>, Option<usize>, usize) =
        (None, None, 0);
    for k in 0..=n {
        let shift = range.0 + k as f64 * step;
        let shifted: Vec<f64> = sim_t.iter().map(|&t| t + shift).collect();
        let e = front_error(&shifted, sim_front, reference);
        if e.points_used != window || !e.mean_relative_error.is_finite() {
            continue;
        }
        first.get_or_insert(k);
        last = k;
        if best.is_none_or(|(_, b)| e.mean_relative_error < b.mean_relative_error) {
            best = Some((k, e));
        }
    }
    let (k, e) = best?;
    let on_edge = (Some(k) == first && k > 0) || (k == last && k < n);
    (!on_edge).then(|| (range.0 + k as f64 * step, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_speed_and_time_shift_of_exact_fronts() {
        // a straight front X = 1 + 2.8 t~: slope 2.8 over any band it crosses, whatever else it does
        let t: Vec<f64> = (0..=400).map(|k| k as f64 * 0.005).collect();
        let x: Vec<f64> = t.iter().map(|&t| if t < 0.5 { 1.0 } else { 1.0 + 2.8 * (t - 0.5) }).collect();
        let v = front_speed(&t, &x, (2.5, 3.5)).unwrap();
        assert!((v - 2.8).abs() < 1e-12, "{v}");
        assert_eq!(front_speed(&t, &x, (10.0, 11.0)), None);
        // the reference itself, 0.1 t~ early: the search finds 0.1 and the error there is rounding
        let mm = ReferenceSeries::martin_moyce_1952_front();
        let sim_t: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.001).collect();
        let sim_x: Vec<f64> = sim_t
            .iter()
            .map(|&t| interpolate_linear(&mm.x, &mm.y, (t + 0.1).clamp(mm.x[0], mm.x[mm.len() - 1])).unwrap())
            .collect();
        let unshifted = front_error(&sim_t, &sim_x, &mm).mean_relative_error;
        let (shift, e) = front_time_shift(&sim_t, &sim_x, &mm, (-0.3, 0.3), 0.001).unwrap();
        assert!((shift - 0.1).abs() < 1e-9, "{shift}");
        assert!(e.mean_relative_error < 1e-9 && unshifted > 0.05, "{e:?} {unshifted}");
        assert_eq!(e.points_used, 8);
        // a run that stopped at t~ = 1.0, before the window's last point (1.16): every shift it allows is
        // ≥ 0.16, and the reference 0.1 early is best at that edge, which says where the run stopped, not
        // how it fits: no shift
        let k = sim_t.iter().position(|&t| t > 1.0).unwrap();
        assert_eq!(front_time_shift(&sim_t[..k], &sim_x[..k], &mm, (-0.3, 0.3), 0.001), None);
        // nor a speed from a run that stopped inside the band
        let j = x.iter().position(|&v| v > 3.0).unwrap();
        assert_eq!(front_speed(&t[..j], &x[..j], (2.5, 3.5)), None);
        // Martin & Moyce's own speed down the tank: their five points with 2.5 ≤ Z ≤ 3.5, fitted by hand
        // (Σ(t − t̄)(x − x̄) = 0.1749, Σ(t − t̄)² = 0.06347): 2.7556 L per t~, 1.378 √(gH) with L = H/2
        let v = front_speed(&mm.x, &mm.y, (2.5, 3.5)).unwrap();
        assert!((v - 2.7556).abs() < 1e-4, "{v}");
    }

    fn sorted(s: &ReferenceSeries) -> bool {
        s.x.windows(2).all(|w| w[0] <= w[1])
    }

    #[test]
    fn embedded_series_have_the_documented_sizes_and_are_sorted() {
        let mm = ReferenceSeries::martin_moyce_1952_front();
        let ko = ReferenceSeries::koshizuka_oka_1996_front();
        let zh = ReferenceSeries::zhou_1999_p1_pressure();
        assert_eq!((mm.len(), ko.len(), zh.len()), (15, 9, 98));
        for re in [100, 400, 1000] {
            let g = ReferenceSeries::ghia_1982_u_centreline(re).unwrap();
            assert_eq!(g.len(), 17);
            assert!(sorted(&g));
            // no-slip bottom, lid on top
            assert_eq!((g.x[0], g.y[0], g.x[16], g.y[16]), (0.0, 0.0, 1.0, 1.0));
        }
        assert!(ReferenceSeries::ghia_1982_u_centreline(5000).is_none());
        assert!(sorted(&mm) && sorted(&ko) && sorted(&zh));
        assert_eq!(mm.citation, "Martin & Moyce (1952)");
    }

    #[test]
    fn scalings_follow_sources_md() {
        // Martin & Moyce first row T = 0.41, Z = 1.11 → t~ = 0.205; last T = 3.33 → 1.665.
        let mm = ReferenceSeries::martin_moyce_1952_front();
        assert_eq!((mm.x[0], mm.y[0]), (0.205, 1.11));
        assert_eq!((mm.x[14], mm.y[14]), (1.665, 4.11));
        // Koshizuka & Oka starts at the initial column face X_f = L.
        let ko = ReferenceSeries::koshizuka_oka_1996_front();
        assert_eq!((ko.x[0], ko.y[0]), (0.0, 1.0));
        // Ghia Re = 1000 at the cavity centre: u = −0.06080 (method.md §12.6).
        let g = ReferenceSeries::ghia_1982_u_centreline(1000).unwrap();
        assert_eq!(g.at(0.5), Some(-0.06080));
        // Zhou: the impact rises to p/(ρgH) of order 1 after t~ ≈ 2.5 (front travel 2.7H at ~2·sqrt(gH)).
        let zh = ReferenceSeries::zhou_1999_p1_pressure();
        let pmax = zh.y.iter().cloned().fold(f64::MIN, f64::max);
        assert!(pmax > 0.5 && pmax < 3.0, "max p/(ρgH) = {pmax}");
    }

    #[test]
    fn interpolation_is_linear_inside_and_none_outside() {
        let s = ReferenceSeries::from_pairs("t", "t", vec![(2.0, 4.0), (0.0, 0.0), (1.0, 1.0)]);
        assert_eq!(s.x, vec![0.0, 1.0, 2.0]);
        assert_eq!(s.at(0.0), Some(0.0));
        assert_eq!(s.at(2.0), Some(4.0));
        assert_eq!(s.at(0.25), Some(0.25));
        assert_eq!(s.at(1.5), Some(2.5));
        assert_eq!(s.at(-1e-12), None);
        assert_eq!(s.at(2.0 + 1e-12), None);
        assert_eq!(s.at(f64::NAN), None);
    }

    #[test]
    fn front_error_of_the_reference_itself_is_zero_and_of_a_scaled_copy_is_the_scale() {
        let mm = ReferenceSeries::martin_moyce_1952_front();
        let e = front_error(&mm.x, &mm.y, &mm);
        // T window [0.5, 2.5] holds T = 0.84 … 2.32: 8 points.
        assert_eq!(e.points_used, 8);
        assert_eq!(e.mean_relative_error, 0.0);
        // A front 3 % ahead everywhere gives 0.03 up to rounding.
        let ahead: Vec<f64> = mm.y.iter().map(|v| 1.03 * v).collect();
        let e = front_error(&mm.x, &ahead, &mm);
        assert!((e.mean_relative_error - 0.03).abs() < 1e-12);
        let ko = ReferenceSeries::koshizuka_oka_1996_front();
        assert_eq!(front_error(&ko.x, &ko.y, &ko).points_used, 5);
    }

    #[test]
    fn front_error_interpolates_the_simulation_and_skips_times_it_does_not_cover() {
        // A straight line X = 1 + 2 t~ sampled coarsely: interpolation is exact for it.
        let t: Vec<f64> = (0..=10).map(|k| 0.1 * k as f64).collect();
        let x: Vec<f64> = t.iter().map(|t| 1.0 + 2.0 * t).collect();
        let r = ReferenceSeries::from_pairs("r", "r", vec![(0.2, 1.4), (0.4, 2.0), (0.9, 2.8), (1.2, 5.0)]);
        // t~ = 0.2 → T = 0.4 is outside the window; 1.2 is beyond the simulation.
        let e = front_error(&t, &x, &r);
        assert_eq!(e.points_used, 2);
        let want = ((1.8f64 - 2.0).abs() / 2.0 + (2.8f64 - 2.8).abs() / 2.8) / 2.0;
        assert!((e.mean_relative_error - want).abs() < 1e-12, "{e:?}");
        let none = front_error(&t[..2], &x[..2], &r);
        assert_eq!(none.points_used, 0);
        assert!(none.mean_relative_error.is_nan());
    }
}
