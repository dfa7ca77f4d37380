//! Sloshing in a swaying tank (docs/method.md §12.4–12.5, §13): small amplitude against linear
//! theory (`sloshing_small`, Figs. 17–20) and violent sloshing with wall-pressure impacts
//! (`sloshing_violent`, Figs. 21–23).
//!
//! The tank [0, L] × [0, tank_height] sways as X_s(t) = a0(1 − cos ωt). The computation runs in the
//! tank-fixed frame, so the walls stay at rest and the body force is g_eff = (−Ẍ_s, −g)
//! (`BodyForce::Sway`): the frame belongs to the case, every method just reads g_eff(t). Water d deep
//! on a cell-centred lattice of M particles, at rest with hydrostatic pressure at t = 0. Time scale
//! t~ = t·sqrt(g/d) (§15 Q7). Imports core and sibling cases only.

use serde::{Deserialize, Serialize};

use super::error_measures::{elevation_error, moving_average};
use super::sloshing_analytic::{SloshingAnalytic, DEFAULT_SLOSHING_MODES};
use super::tank::{set_hydrostatic_pressure, FluidBlock, Tank, TankLayout, WallOffset};
use super::{lattice_for, Case, CaseError, CaseSetup, Metric, Overlay};
use crate::core::body_force::BodyForce;
use crate::core::probes::{Probe, ProbeKind, Series};
use crate::core::system::Physics;

/// First natural sloshing frequency ω1 = sqrt(g k1 tanh(k1 d)), k1 = π/L (rad/s), of water `d` deep
/// in a tank `l` long (linear dispersion relation, §12.4).
pub fn first_natural_frequency(l: f64, d: f64, g: f64) -> f64 {
    let k1 = std::f64::consts::PI / l;
    (g * k1 * (k1 * d).tanh()).sqrt()
}

fn check_positive(fields: &[(&str, f64)]) -> Result<(), CaseError> {
    check_fields(fields, |v| v > 0.0, "positive")
}

fn check_non_negative(fields: &[(&str, f64)]) -> Result<(), CaseError> {
    check_fields(fields, |v| v >= 0.0, "zero or positive")
}

/// The first field that is not finite or fails `ok`, as a located case error.
fn check_fields(fields: &[(&str, f64)], ok: impl Fn(f64) -> bool, what: &str) -> Result<(), CaseError> {
    for &(field, v) in fields {
        if !(ok(v) && v.is_finite()) {
            return Err(CaseError::Invalid {
                field: field.into(),
                reason: format!("must be {what}, got {v}"),
            });
        }
    }
    Ok(())
}

/// The tank, its particles at rest under a level surface at `depth`, and the lattice.
struct Built {
    setup_particles: crate::core::particles::Particles,
    layout: TankLayout,
    tank: Tank,
    s: f64,
    nx: usize,
}

#[allow(clippy::too_many_arguments)]
fn build_tank(
    particles: usize,
    length: f64,
    depth: f64,
    tank_height: f64,
    top_wall: bool,
    dummy_layers: usize,
    wall_offset: WallOffset,
    rho0: f64,
    g: f64,
) -> Result<Built, CaseError> {
    if tank_height <= depth {
        return Err(CaseError::Invalid {
            field: "tank_height".into(),
            reason: format!("must exceed the depth {depth}, got {tank_height}"),
        });
    }
    let (s, nx, ny) = lattice_for(particles, length, depth, &[length, tank_height])?;
    let tank = Tank { width: length, height: tank_height, top_wall, s, dummy_layers, wall_offset };
    let (mut p, layout) = tank.build(&[FluidBlock { origin: [0.0, 0.0], nx, ny }], rho0);
    set_hydrostatic_pressure(&mut p, rho0, g, |_| Some(depth));
    Ok(Built { setup_particles: p, layout, tank, s, nx })
}

// ---------------------------------------------------------------------------------------------
// small amplitude

/// Parameters of `sloshing_small`; defaults are §12.4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SloshingSmallParams {
    /// Fluid particles M (288, 450, 800, 1250, 1800, 3200, 5000, 7200 in the paper).
    #[serde(alias = "M")]
    pub particles: usize,
    /// Tank length L (m).
    pub length: f64,
    /// Still-water depth d (m).
    pub depth: f64,
    /// Tank height (m) [C: 2d, closed, method.md §12.4].
    pub tank_height: f64,
    /// A lid at `tank_height`.
    pub top_wall: bool,
    /// Sway amplitude over the depth, a0/d.
    pub a0_over_d: f64,
    /// Forcing frequency over the first natural frequency, ω/ω1 (ω1 from the dispersion relation).
    pub omega_ratio: f64,
    /// Run length in t~ = t·sqrt(g/d).
    pub duration: f64,
    /// Odd modes of the analytic series (§12.4, §14.4).
    pub analytic_modes: usize,
    /// h/s.
    pub h_over_s: f64,
    /// Rows of dummy particles.
    pub dummy_layers: usize,
    /// Wall rows on the walls or half a spacing outside (§8.1).
    pub wall_offset: WallOffset,
    /// ρ0 (kg/m³).
    pub rho0: f64,
    /// g (m/s²).
    pub g: f64,
    /// ν (m²/s).
    pub nu: f64,
}

impl Default for SloshingSmallParams {
    fn default() -> Self {
        Self {
            particles: 800,
            length: 1.0,
            depth: 0.5,
            tank_height: 1.0,
            top_wall: true,
            a0_over_d: 0.001,
            omega_ratio: 0.8,
            duration: 50.0,
            analytic_modes: DEFAULT_SLOSHING_MODES,
            h_over_s: 1.8,
            dummy_layers: 2,
            wall_offset: WallOffset::Auto,
            rho0: 1000.0,
            g: 9.81,
            nu: 1e-6,
        }
    }
}

/// The small-amplitude sloshing case.
#[derive(Debug, Clone, PartialEq)]
pub struct SloshingSmall {
    /// Its parameters.
    pub params: SloshingSmallParams,
}

impl SloshingSmall {
    /// Probe: η/d at the left wall, mean vertical displacement of the wall column's surface particles.
    pub const ETA: &'static str = "eta_over_d";
    /// Series column written beside it: the linear analytic η/d at the left wall (x = −L/2).
    pub const ETA_ANALYTIC: &'static str = "eta_analytic_over_d";
    /// Diagnostic probe: the same at the column whose centre is nearest a quarter of the tank
    /// from the left wall, away from the wall's boundary particles.
    pub const ETA_QUARTER: &'static str = "eta_quarter_over_d";
    /// Series column beside it: the analytic η/d at that column's centre.
    pub const ETA_QUARTER_ANALYTIC: &'static str = "eta_quarter_analytic_over_d";
    /// Second reading of η/d at the left wall, Eulerian: the top of the fluid in the wall column at each
    /// time (highest fluid particle within one spacing of the wall, plus s/2, minus d), whichever particle
    /// that is. [`Self::ETA`] follows the particles that were on top at t = 0; where the one next to the
    /// wall is drawn under the surface, the two part.
    pub const ETA_TOP: &'static str = "eta_top_over_d";
    /// Start of the "late" window of the amplitude ratio (t~): after about three forcing periods
    /// (2π/ω = 6.5 t~ at the defaults), where §12.4 says SPH starts to dissipate.
    pub const LATE_START: f64 = 30.0;
    /// Sampling step (t~) of the analytic overlay drawn in figures.
    pub const OVERLAY_STEP: f64 = 0.01;

    /// First natural frequency ω1 (rad/s).
    pub fn omega1(&self) -> f64 {
        first_natural_frequency(self.params.length, self.params.depth, self.params.g)
    }

    /// Forcing frequency ω = (ω/ω1)·ω1 (rad/s).
    pub fn omega(&self) -> f64 {
        self.params.omega_ratio * self.omega1()
    }

    /// Sway amplitude a0 (m).
    pub fn a0(&self) -> f64 {
        self.params.a0_over_d * self.params.depth
    }

    /// Time unit sqrt(d/g) (s).
    pub fn t_ref(&self) -> f64 {
        (self.params.depth / self.params.g).sqrt()
    }

    /// The linear solution for these parameters.
    pub fn analytic(&self) -> SloshingAnalytic {
        let q = &self.params;
        SloshingAnalytic::new(q.length, q.depth, self.a0(), self.omega(), q.g, q.analytic_modes.max(1))
    }

    /// Analytic η/d at the left wall at the times `t_tilde`.
    pub fn analytic_eta_over_d(&self, t_tilde: &[f64]) -> Vec<f64> {
        let a = self.analytic();
        let (t_ref, d) = (self.t_ref(), self.params.depth);
        t_tilde.iter().map(|&t| a.eta_left_wall(t * t_ref) / d).collect()
    }

    /// Analytic η/d at `x` (m from the left wall) at the times `t_tilde`.
    pub fn analytic_eta_at(&self, x: f64, t_tilde: &[f64]) -> Vec<f64> {
        let a = self.analytic();
        let (t_ref, d, half) = (self.t_ref(), self.params.depth, 0.5 * self.params.length);
        t_tilde.iter().map(|&t| a.eta(x - half, t * t_ref) / d).collect()
    }

    /// Spacing s and cells along x of the lattice, if the particle count gives one.
    fn lattice(&self) -> Option<(f64, usize)> {
        let q = &self.params;
        lattice_for(q.particles, q.length, q.depth, &[q.length, q.tank_height]).ok().map(|(s, nx, _)| (s, nx))
    }

    /// Column index of the quarter probe and its centre (m from the left wall).
    fn quarter_column(s: f64, nx: usize) -> (usize, f64) {
        let i = ((nx as f64 / 4.0 - 0.5).round().max(0.0) as usize).min(nx - 1);
        (i, (i as f64 + 0.5) * s)
    }

    fn check(&self) -> Result<(), CaseError> {
        let q = &self.params;
        check_positive(&[
            ("length", q.length),
            ("depth", q.depth),
            ("tank_height", q.tank_height),
            ("omega_ratio", q.omega_ratio),
            ("duration", q.duration),
            ("h_over_s", q.h_over_s),
            ("rho0", q.rho0),
            ("g", q.g),
        ])?;
        check_non_negative(&[("a0_over_d", q.a0_over_d)])?;
        if q.analytic_modes == 0 {
            return Err(CaseError::Invalid {
                field: "analytic_modes".into(),
                reason: "must be at least 1".into(),
            });
        }
        // the series has a pole at every odd natural frequency
        let l = q.length;
        let w = self.omega();
        for n in (1..2 * q.analytic_modes).step_by(2) {
            let k = n as f64 * std::f64::consts::PI / l;
            let wn = (q.g * k * (k * q.depth).tanh()).sqrt();
            if (wn - w).abs() <= 1e-6 * wn {
                return Err(CaseError::Invalid {
                    field: "omega_ratio".into(),
                    reason: format!("forcing at resonance with mode {n}: the linear solution is unbounded"),
                });
            }
            if wn > 10.0 * w {
                break;
            }
        }
        Ok(())
    }
}

impl Case for SloshingSmall {
    fn name(&self) -> &'static str {
        "sloshing_small"
    }

    fn setup(&self) -> Result<CaseSetup, CaseError> {
        self.check()?;
        let q = &self.params;
        let b = build_tank(
            q.particles,
            q.length,
            q.depth,
            q.tank_height,
            q.top_wall,
            q.dummy_layers,
            q.wall_offset,
            q.rho0,
            q.g,
        )?;
        // the surface particles of a lattice column: in its top row, one particle (index (ny − 1)·nx + i)
        let column_top = |col: usize| -> ProbeKind {
            let particles: Vec<usize> = (0..b.layout.fluid)
                .filter(|&i| i % b.nx == col && b.setup_particles.pos[i][1] > q.depth - b.s)
                .collect();
            let y_initial = particles.iter().map(|&i| b.setup_particles.pos[i][1]).collect();
            ProbeKind::SurfaceElevation { particles, y_initial }
        };
        let probes = vec![
            Probe { name: Self::ETA.into(), kind: column_top(0), scale: q.depth },
            Probe {
                name: Self::ETA_QUARTER.into(),
                kind: column_top(Self::quarter_column(b.s, b.nx).0),
                scale: q.depth,
            },
            Probe {
                name: Self::ETA_TOP.into(),
                kind: ProbeKind::ColumnHeight { x_wall: 0.0, inward: 1.0, y0: q.depth },
                scale: q.depth,
            },
        ];
        Ok(CaseSetup {
            particles: b.setup_particles,
            s: b.s,
            h_over_s: q.h_over_s,
            physics: Physics { rho0: q.rho0, g: q.g, nu: q.nu, l_ref: q.depth },
            body_force: BodyForce::Sway { g: q.g, a0: self.a0(), omega: self.omega() },
            domain: b.tank.domain(),
            probes,
        })
    }

    fn duration(&self) -> Option<f64> {
        Some(self.params.duration)
    }

    fn reference_columns(&self, series: &Series) -> Vec<(String, Vec<f64>)> {
        let mut out = vec![(Self::ETA_ANALYTIC.into(), self.analytic_eta_over_d(&series.t_tilde))];
        if let Some((s, nx)) = self.lattice() {
            let x = Self::quarter_column(s, nx).1;
            out.push((Self::ETA_QUARTER_ANALYTIC.into(), self.analytic_eta_at(x, &series.t_tilde)));
        }
        out
    }

    /// `e_r_eta` (E_rη, §13: mean over the recorded times of |η − η_a|/d, η_a at x = −L/2),
    /// `e_r_eta_probe_offset` (the same between η_a at the wall and at x = −L/2 + s/2, the
    /// centre of the probed column: the part of E_rη the probe position alone explains),
    /// `eta_max_over_d`, `eta_analytic_max_over_d` (max |η|/d over the run),
    /// `eta_amplitude_ratio_late` (max |η| / max |η_a| over t~ ≥ `LATE_START`) and, for the
    /// quarter probe, `e_r_eta_quarter` (E_rη against η_a at that column's centre), and `e_r_eta_top`
    /// (E_rη of the Eulerian wall-column top [`Self::ETA_TOP`] against η_a at x = −L/2).
    fn metrics(&self, series: &Series) -> Vec<Metric> {
        let Some(eta) = series.column(Self::ETA) else { return Vec::new() };
        if eta.is_empty() {
            return Vec::new();
        }
        let t = &series.t_tilde;
        let a = self.analytic_eta_over_d(t);
        let mut out = vec![("e_r_eta".to_string(), elevation_error(eta, &a, 1.0))];
        if let Some((s, nx)) = self.lattice() {
            let shifted = self.analytic_eta_at(0.5 * s, t);
            out.push(("e_r_eta_probe_offset".into(), elevation_error(&shifted, &a, 1.0)));
            if let Some(eq) = series.column(Self::ETA_QUARTER) {
                let aq = self.analytic_eta_at(Self::quarter_column(s, nx).1, t);
                out.push(("e_r_eta_quarter".into(), elevation_error(eq, &aq, 1.0)));
            }
        }
        if let Some(top) = series.column(Self::ETA_TOP) {
            out.push(("e_r_eta_top".into(), elevation_error(top, &a, 1.0)));
        }
        let amax = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        out.push(("eta_max_over_d".into(), amax(eta)));
        out.push(("eta_analytic_max_over_d".into(), amax(&a)));
        let k0 = t.iter().position(|&t| t >= Self::LATE_START).unwrap_or(t.len());
        let ratio = if k0 < t.len() { amax(&eta[k0..]) / amax(&a[k0..]) } else { f64::NAN };
        out.push(("eta_amplitude_ratio_late".into(), ratio));
        out
    }

    fn overlays(&self) -> Vec<Overlay> {
        let n = (self.params.duration / Self::OVERLAY_STEP).round() as usize;
        let t: Vec<f64> = (0..=n).map(|k| k as f64 * Self::OVERLAY_STEP).collect();
        let label = format!(
            "linear theory (§12.4, {} modes), a0/d = {}, ω/ω1 = {}",
            self.params.analytic_modes, self.params.a0_over_d, self.params.omega_ratio
        );
        let wall: Vec<(f64, f64)> = t.iter().copied().zip(self.analytic_eta_over_d(&t)).collect();
        let mut out = vec![
            Overlay { probe: Self::ETA.into(), label: label.clone(), points: wall.clone(), line: true },
            Overlay { probe: Self::ETA_TOP.into(), label: label.clone(), points: wall, line: true },
        ];
        if let Some((s, nx)) = self.lattice() {
            let x = Self::quarter_column(s, nx).1;
            out.push(Overlay {
                probe: Self::ETA_QUARTER.into(),
                label: format!("{label}, x = {x:.4} m"),
                points: t.iter().copied().zip(self.analytic_eta_at(x, &t)).collect(),
                line: true,
            });
        }
        out
    }

    fn time_label(&self) -> &'static str {
        "t~ = t·√(g/d)"
    }

    fn pressure_scale(&self) -> (f64, &'static str) {
        (self.params.rho0 * self.params.g * self.params.depth, "p / (ρ0 g d)")
    }
}

// ---------------------------------------------------------------------------------------------
// violent

/// A pressure sensor on the left wall of the violent-sloshing tank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeftWallSensor {
    /// Column name in the results.
    pub name: String,
    /// Height above the bottom (m).
    pub height: f64,
}

/// Parameters of `sloshing_violent`; defaults are §12.5.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SloshingViolentParams {
    /// Fluid particles M (2880, 4500, 6480, 8820 in the paper).
    #[serde(alias = "M")]
    pub particles: usize,
    /// Tank length L (m).
    pub length: f64,
    /// Still-water depth d (m).
    pub depth: f64,
    /// Tank height h (m).
    pub tank_height: f64,
    /// A lid at `tank_height` [C: closed].
    pub top_wall: bool,
    /// Sway amplitude a0 (m).
    pub a0: f64,
    /// Forcing period T (s).
    pub period: f64,
    /// Run length in forcing periods.
    pub periods: f64,
    /// Left-wall pressure sensors.
    pub sensors: Vec<LeftWallSensor>,
    /// Impacts counted from this many forcing periods on (the start-up transient is skipped).
    pub impact_skip_periods: f64,
    /// An impact is an excursion of p − p_static above this fraction of its typical peak: the median over
    /// the forcing periods of each period's largest excess ([`median_period_peak`]).
    pub impact_threshold: f64,
    /// Width, in forcing periods, of the centred moving average ([`moving_average`]) through which impacts
    /// are found and their typical peak is taken: a spike of a step or two then neither counts as an
    /// impact nor raises the threshold over the humps. Each impact's peak is still read from the raw
    /// signal. 0: the raw signal (the rule before 2026-12-22).
    pub impact_smoothing: f64,
    /// h/s.
    pub h_over_s: f64,
    /// Rows of dummy particles.
    pub dummy_layers: usize,
    /// Wall rows on the walls or half a spacing outside (§8.1).
    pub wall_offset: WallOffset,
    /// ρ0 (kg/m³).
    pub rho0: f64,
    /// g (m/s²).
    pub g: f64,
    /// ν (m²/s).
    pub nu: f64,
}

impl Default for SloshingViolentParams {
    fn default() -> Self {
        Self {
            particles: 2880,
            length: 0.6,
            depth: 0.12,
            tank_height: 0.3,
            top_wall: true,
            a0: 0.05,
            period: 1.5,
            periods: 10.0,
            sensors: vec![
                LeftWallSensor { name: "p_left_100mm".into(), height: 0.1 },
                LeftWallSensor { name: "p_left_50mm".into(), height: 0.05 },
            ],
            impact_skip_periods: 2.0,
            impact_threshold: 0.5,
            impact_smoothing: 0.05,
            h_over_s: 1.8,
            dummy_layers: 2,
            wall_offset: WallOffset::Auto,
            rho0: 1000.0,
            g: 9.81,
            nu: 1e-6,
        }
    }
}

/// The violent sloshing case.
#[derive(Debug, Clone, PartialEq)]
pub struct SloshingViolent {
    /// Its parameters.
    pub params: SloshingViolentParams,
}

/// Impacts found in a pressure history by [`impacts`] or [`impacts_smoothed`].
#[derive(Debug, Clone, PartialEq)]
pub struct Impacts {
    /// Time (t~) of each impact, where the signal it was found in is largest, and the raw signal's
    /// largest value in the impact.
    pub peaks: Vec<(f64, f64)>,
    /// The largest value of the signal it was found in, per impact (the raw signal for [`impacts`], so
    /// then the same as the peak).
    pub humps: Vec<f64>,
}

impl Impacts {
    /// Mean interval between successive impacts (t~), NaN with fewer than two.
    pub fn period(&self) -> f64 {
        match self.peaks.len() {
            0 | 1 => f64::NAN,
            n => (self.peaks[n - 1].0 - self.peaks[0].0) / (n - 1) as f64,
        }
    }

    /// Mean of the impact maxima of the raw signal, NaN without impacts.
    pub fn mean_peak(&self) -> f64 {
        mean(self.peaks.iter().map(|p| p.1))
    }

    /// Mean of the impact maxima of the signal they were found in, NaN without impacts.
    pub fn mean_hump(&self) -> f64 {
        mean(self.humps.iter().copied())
    }
}

fn mean(v: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else {
        v.sum::<f64>() / n as f64
    }
}

/// The median over the forcing periods [t0 + kT, t0 + (k + 1)T) of the largest finite q in each: a
/// typical impact's height, which one spike (a single bad sample, a failing run's last steps) does not
/// move, unlike the maximum over the run. Only periods whose finite samples span at least half a period
/// count, so that the run's last sample alone (at t0 + nT) or a failing run's last few steps are not a
/// period. NaN without such a period.
pub fn median_period_peak(t: &[f64], q: &[f64], t0: f64, period: f64) -> f64 {
    assert_eq!(t.len(), q.len(), "time and signal differ in length");
    assert!(period > 0.0, "period must be positive");
    let mut maxima: Vec<f64> = Vec::new();
    // (window, first time, last time, largest q)
    let mut current: Option<(i64, f64, f64, f64)> = None;
    let mut close = |c: (i64, f64, f64, f64)| {
        if c.2 - c.1 >= 0.5 * period {
            maxima.push(c.3);
        }
    };
    for (&tk, &qk) in t.iter().zip(q) {
        if tk < t0 || !qk.is_finite() {
            continue;
        }
        let window = ((tk - t0) / period).floor() as i64;
        current = match current {
            Some((w, first, _, m)) if w == window => Some((w, first, tk, m.max(qk))),
            Some(c) => {
                close(c);
                Some((window, tk, tk, qk))
            }
            None => Some((window, tk, tk, qk)),
        };
    }
    if let Some(c) = current {
        close(c);
    }
    if maxima.is_empty() {
        return f64::NAN;
    }
    maxima.sort_by(f64::total_cmp);
    let n = maxima.len();
    if n % 2 == 1 {
        maxima[n / 2]
    } else {
        0.5 * (maxima[n / 2 - 1] + maxima[n / 2])
    }
}

/// Impacts in the excess pressure `q` (signal minus its static value) sampled at `t`, from `t0` on: the
/// maximal runs of samples with q > `level` (none unless `level` > 0), where runs closer than `merge_gap`
/// are one impact (noise dipping under the level inside one impact); each impact is reported at its
/// largest sample. [`impacts_smoothed`] with the raw signal as its own smoothing.
pub fn impacts(t: &[f64], q: &[f64], t0: f64, level: f64, merge_gap: f64) -> Impacts {
    impacts_smoothed(t, q, q, t0, level, merge_gap, 0.0)
}

/// Impacts found in `smooth` (a smoothing of the raw excess pressure `q`, both sampled at `t`) from `t0`
/// on: the maximal runs of samples with smooth > `level` (none unless `level` > 0), runs closer than
/// `merge_gap` being one impact. Each impact is placed where `smooth` is largest in it, with that value
/// as its hump, and its peak is the largest raw q from `reach` before its first sample to `reach` after
/// its last (half the smoothing width: the raw samples that went into the run).
pub fn impacts_smoothed(
    t: &[f64],
    q: &[f64],
    smooth: &[f64],
    t0: f64,
    level: f64,
    merge_gap: f64,
    reach: f64,
) -> Impacts {
    assert_eq!(t.len(), q.len(), "time and signal differ in length");
    assert_eq!(t.len(), smooth.len(), "time and smoothed signal differ in length");
    let k0 = t.iter().position(|&x| x >= t0).unwrap_or(t.len());
    // (first sample, last sample, sample of the largest smooth) of each impact
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    if level > 0.0 {
        for k in k0..t.len() {
            if !(smooth[k] > level) {
                continue;
            }
            match runs.last_mut() {
                // the same impact: the run goes on (the previous sample was above) or resumes within the gap
                Some(r) if r.1 + 1 == k || t[k] - t[r.1] <= merge_gap => {
                    r.1 = k;
                    if smooth[k] > smooth[r.2] {
                        r.2 = k;
                    }
                }
                _ => runs.push((k, k, k)),
            }
        }
    }
    let mut out = Impacts { peaks: Vec::with_capacity(runs.len()), humps: Vec::with_capacity(runs.len()) };
    for (first, last, top) in runs {
        let lo = t.partition_point(|&x| x < t[first] - reach);
        let hi = t.partition_point(|&x| x <= t[last] + reach);
        let peak = q[lo..hi].iter().copied().filter(|v| v.is_finite()).fold(f64::NAN, f64::max);
        out.peaks.push((t[top], peak));
        out.humps.push(smooth[top]);
    }
    out
}

impl SloshingViolent {
    /// Probe: highest fluid particle within one spacing of the left wall, plus s/2, over d (run-up).
    pub const RUNUP: &'static str = "runup_left_over_d";
    /// Suffix of a sensor's second column: the fluid's pressure at the sensor point on the wall
    /// (Shepard average of the fluid particles, `ProbeKind::FluidPressure`), beside the wall
    /// particles' interpolated pressure in the column named after the sensor.
    pub const FLUID_SUFFIX: &'static str = "_fluid";
    /// Kernel weight Σ W V below which the fluid-side sensor reads 0 (dry): a fifth of the
    /// half-space value 0.5 at a wetted wall.
    pub const DRY_WEIGHT: f64 = 0.1;

    /// Forcing frequency ω = 2π/T (rad/s).
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.params.period
    }

    /// First natural frequency ω1 (rad/s).
    pub fn omega1(&self) -> f64 {
        first_natural_frequency(self.params.length, self.params.depth, self.params.g)
    }

    /// Time unit sqrt(d/g) (s).
    pub fn t_ref(&self) -> f64 {
        (self.params.depth / self.params.g).sqrt()
    }

    /// Forcing period in t~.
    pub fn period_tilde(&self) -> f64 {
        self.params.period / self.t_ref()
    }
}

impl Case for SloshingViolent {
    fn name(&self) -> &'static str {
        "sloshing_violent"
    }

    fn setup(&self) -> Result<CaseSetup, CaseError> {
        let q = &self.params;
        check_positive(&[
            ("length", q.length),
            ("depth", q.depth),
            ("tank_height", q.tank_height),
            ("period", q.period),
            ("periods", q.periods),
            ("impact_threshold", q.impact_threshold),
            ("h_over_s", q.h_over_s),
            ("rho0", q.rho0),
            ("g", q.g),
        ])?;
        check_non_negative(&[("a0", q.a0)])?;
        check_non_negative(&[
            ("impact_skip_periods", q.impact_skip_periods),
            ("impact_smoothing", q.impact_smoothing),
        ])?;
        for (k, s) in q.sensors.iter().enumerate() {
            if !(s.height >= 0.0 && s.height <= q.tank_height) {
                return Err(CaseError::Invalid {
                    field: format!("sensors[{k}].height"),
                    reason: format!("must lie on the wall, in [0, {}], got {}", q.tank_height, s.height),
                });
            }
        }
        let b = build_tank(
            q.particles,
            q.length,
            q.depth,
            q.tank_height,
            q.top_wall,
            q.dummy_layers,
            q.wall_offset,
            q.rho0,
            q.g,
        )?;
        let mut probes = vec![Probe {
            name: Self::RUNUP.into(),
            kind: ProbeKind::ColumnHeight { x_wall: 0.0, inward: 1.0, y0: 0.0 },
            scale: q.depth,
        }];
        let kernel = crate::core::kernel::CubicSpline::from_spacing(b.s, q.h_over_s);
        for s in &q.sensors {
            probes.push(Probe {
                name: s.name.clone(),
                kind: ProbeKind::WallPressure { wall: b.layout.left_wall.clone(), y: s.height },
                scale: q.rho0 * q.g * q.depth,
            });
            probes.push(Probe {
                name: format!("{}{}", s.name, Self::FLUID_SUFFIX),
                kind: ProbeKind::FluidPressure {
                    point: [0.0, s.height],
                    kernel,
                    min_weight: Self::DRY_WEIGHT,
                },
                scale: q.rho0 * q.g * q.depth,
            });
        }
        Ok(CaseSetup {
            particles: b.setup_particles,
            s: b.s,
            h_over_s: q.h_over_s,
            physics: Physics { rho0: q.rho0, g: q.g, nu: q.nu, l_ref: q.depth },
            body_force: BodyForce::Sway { g: q.g, a0: q.a0, omega: self.omega() },
            domain: b.tank.domain(),
            probes,
        })
    }

    fn duration(&self) -> Option<f64> {
        Some(self.params.periods * self.period_tilde())
    }

    /// Per sensor column `<name>` (the wall particles' pressure, and `<name>_fluid`, the fluid's):
    /// `<name>_peak` (largest p/(ρ0 g d) over the run), and over
    /// t~ ≥ `impact_skip_periods`·T~, with q = p/(ρ0 g d) − (d − y_sensor)/d the excess over the
    /// still hydrostatic value and q̄ its moving average over `impact_smoothing`·T~ ([`moving_average`]):
    /// `<name>_impacts` (runs of q̄ above `impact_threshold` times the median over the forcing periods of
    /// each period's largest q̄, [`median_period_peak`], merged when closer than T~/4,
    /// [`impacts_smoothed`]), `<name>_impact_period` (mean interval between successive impacts, in forcing
    /// periods), `<name>_impact_peak_mean` (mean p/(ρ0 g d) at the impacts' raw maxima) and
    /// `<name>_impact_hump_mean` (the same at the maxima of q̄).
    fn metrics(&self, series: &Series) -> Vec<Metric> {
        let q = &self.params;
        let tt = self.period_tilde();
        let mut out = Vec::new();
        for s in &q.sensors {
            for name in [s.name.clone(), format!("{}{}", s.name, Self::FLUID_SUFFIX)] {
                let Some(p) = series.column(&name) else { continue };
                let peak = p.iter().copied().filter(|v| v.is_finite()).fold(f64::NAN, f64::max);
                out.push((format!("{name}_peak"), peak));
                let p_static = (q.depth - s.height).max(0.0) / q.depth;
                let excess: Vec<f64> = p.iter().map(|v| v - p_static).collect();
                let width = q.impact_smoothing * tt;
                let smooth = moving_average(&series.t_tilde, &excess, width);
                let t0 = q.impact_skip_periods * tt;
                let level = q.impact_threshold * median_period_peak(&series.t_tilde, &smooth, t0, tt);
                let imp =
                    impacts_smoothed(&series.t_tilde, &excess, &smooth, t0, level, 0.25 * tt, 0.5 * width);
                out.push((format!("{name}_impacts"), imp.peaks.len() as f64));
                out.push((format!("{name}_impact_period"), imp.period() / tt));
                out.push((format!("{name}_impact_peak_mean"), imp.mean_peak() + p_static));
                out.push((format!("{name}_impact_hump_mean"), imp.mean_hump() + p_static));
            }
        }
        out
    }

    fn time_label(&self) -> &'static str {
        "t~ = t·√(g/d)"
    }

    fn pressure_scale(&self) -> (f64, &'static str) {
        (self.params.rho0 * self.params.g * self.params.depth, "p / (ρ0 g d)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::particles::Kind;

    #[test]
    fn first_natural_frequencies_follow_the_dispersion_relation() {
        // §12.4: ω1 = 5.31655 rad/s (T1 = 1.1818 s) for L = 1, d = 0.5; ω = 0.8 ω1 = 4.25324
        let small = SloshingSmall { params: SloshingSmallParams::default() };
        assert!((small.omega1() - 5.316553).abs() < 1e-6, "{}", small.omega1());
        assert!((small.omega() - 4.253243).abs() < 1e-6, "{}", small.omega());
        assert!((2.0 * std::f64::consts::PI / small.omega1() - 1.1818).abs() < 5e-5);
        // and it is the first mode of the analytic module
        assert_eq!(small.analytic().omega_n(1), small.omega1());
        // §12.5: ω1 = 5.3483 rad/s (T1 = 1.1748 s) for L = 0.6, d = 0.12; ω/ω1 = 0.783
        let violent = SloshingViolent { params: SloshingViolentParams::default() };
        assert!((violent.omega1() - 5.3483).abs() < 5e-5, "{}", violent.omega1());
        assert!((violent.omega() - 4.18879).abs() < 5e-6);
        assert!((violent.omega() / violent.omega1() - 0.783).abs() < 5e-4);
        // deep water limit: ω1² → g k1
        let deep = first_natural_frequency(1.0, 100.0, 9.81);
        assert!((deep * deep - 9.81 * std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn every_paper_particle_count_has_a_lattice_and_others_name_the_nearest() {
        for m in [288, 450, 800, 1250, 1800, 3200, 5000, 7200] {
            let c = SloshingSmall { params: SloshingSmallParams { particles: m, ..Default::default() } };
            let setup = c.setup().unwrap_or_else(|e| panic!("M = {m}: {e}"));
            assert_eq!(setup.particles.count(Kind::Fluid), m);
            let ny = ((m / 2) as f64).sqrt().round();
            assert!((setup.s - 0.5 / ny).abs() < 1e-15, "M = {m}: s = {}", setup.s);
        }
        let c = SloshingSmall { params: SloshingSmallParams { particles: 1000, ..Default::default() } };
        assert_eq!(c.setup().unwrap_err(), CaseError::NoLattice { m: 1000, below: 968, above: 1058 });
        for (m, s) in [(2880, 0.005), (4500, 0.004), (6480, 0.6 / 180.0), (8820, 0.6 / 210.0)] {
            let c = SloshingViolent { params: SloshingViolentParams { particles: m, ..Default::default() } };
            let setup = c.setup().unwrap_or_else(|e| panic!("M = {m}: {e}"));
            assert_eq!(setup.particles.count(Kind::Fluid), m);
            assert!((setup.s - s).abs() < 1e-15);
        }
    }

    #[test]
    fn small_case_probes_the_top_particle_of_the_wall_column_and_sways() {
        for offset in [WallOffset::OnWall, WallOffset::Lattice] {
            let c = SloshingSmall {
                params: SloshingSmallParams { particles: 288, wall_offset: offset, ..Default::default() },
            };
            let setup = c.setup().unwrap();
            let ProbeKind::SurfaceElevation { particles, y_initial } = &setup.probes[0].kind else {
                panic!("expected a surface-elevation probe")
            };
            let s = setup.s;
            let ProbeKind::SurfaceElevation { particles: pq, .. } = &setup.probes[1].kind else {
                panic!("expected a surface-elevation probe")
            };
            assert_eq!(pq.len(), 1);
            assert!((setup.particles.pos[pq[0]][0] - 6.5 * s).abs() < 1e-12);
            assert_eq!(particles.len(), 1);
            let x = setup.particles.pos[particles[0]];
            assert!((x[0] - 0.5 * s).abs() < 1e-15 && (x[1] - (0.5 - 0.5 * s)).abs() < 1e-15, "{x:?}");
            assert_eq!(y_initial[0], x[1]);
            assert_eq!(setup.probes[0].measure(&setup.particles, s), 0.0);
            // the Eulerian reading: 0 at rest; when the top particle of the wall column is drawn under
            // (here to mid-depth), the particle-following probe follows it, the column top does not
            let top = &setup.probes[2];
            assert_eq!(top.name, SloshingSmall::ETA_TOP);
            assert!(top.measure(&setup.particles, s).abs() < 1e-15);
            let mut moved = setup.particles.clone();
            moved.pos[particles[0]][1] = 0.25;
            let (follow, column) = (setup.probes[0].measure(&moved, s), top.measure(&moved, s));
            assert!((follow - (0.25 - x[1]) / 0.5).abs() < 1e-15, "{follow}");
            assert!((column + s / 0.5).abs() < 1e-12, "{column}");
            assert_eq!(setup.physics.l_ref, 0.5);
            let BodyForce::Sway { g, a0, omega } = setup.body_force else { panic!("not swaying") };
            assert_eq!((g, a0), (9.81, 0.0005));
            assert!((omega - 4.253243).abs() < 1e-6);
            // closed tank, height 2d: the lid's wall row lies at 1 m (+ s/2 with the lattice offset)
            let ytop = (0..setup.particles.len())
                .filter(|&i| setup.particles.kind[i] == Kind::Wall)
                .map(|i| setup.particles.pos[i][1])
                .fold(f64::NEG_INFINITY, f64::max);
            let o = if offset == WallOffset::Lattice { 0.5 * s } else { 0.0 };
            assert!((ytop - (1.0 + o)).abs() < 1e-12, "{ytop}");
        }
        assert_eq!(SloshingSmall { params: Default::default() }.duration(), Some(50.0));
    }

    #[test]
    fn small_case_metrics_of_the_analytic_series_itself() {
        let c = SloshingSmall { params: SloshingSmallParams { particles: 288, ..Default::default() } };
        let t: Vec<f64> = (0..=5000).map(|k| k as f64 * 0.01).collect();
        let a = c.analytic_eta_over_d(&t);
        let series = Series {
            names: vec![SloshingSmall::ETA.into()],
            step: (0..t.len() as u64).collect(),
            t_tilde: t.clone(),
            values: vec![a.iter().map(|v| v + 1e-4).collect()],
        };
        let m = c.metrics(&series);
        let get = |k: &str| m.iter().find(|x| x.0 == k).unwrap_or_else(|| panic!("{k}")).1;
        // a constant offset of 1e-4 d gives E_rη = 1e-4 exactly (to rounding)
        assert!((get("e_r_eta") - 1e-4).abs() < 1e-15);
        // max |η_a|/d over [0, 50] sampled at 0.01: method.md §14.4 gives 4.487e-3; the mode
        // cut gives 4.48893e-3 at the peak, and sampling at 0.01 t~ loses ≤ (ω t_ref 0.01)²/8 ≈ 1e-6
        assert!(
            (get("eta_analytic_max_over_d") - 4.4889e-3).abs() < 1e-6,
            "{}",
            get("eta_analytic_max_over_d")
        );
        // the probe sits s/2 from the wall. The forced part of η has a slope at the wall (the odd
        // cosine modes with C_n ~ n⁻² sum to a tilted surface), so this bias is first order in s:
        // halving s (M = 288 → 1152) should halve it
        let off = get("e_r_eta_probe_offset");
        let c4 = SloshingSmall { params: SloshingSmallParams { particles: 1152, ..Default::default() } };
        let off4 = c4.metrics(&series).iter().find(|x| x.0 == "e_r_eta_probe_offset").unwrap().1;
        eprintln!("probe-offset E_rη: M = 288 (s = 0.0417) {off:.3e}, M = 1152 (s = 0.0208) {off4:.3e}");
        assert!(off > 0.0 && (off / off4 - 2.0).abs() < 0.3, "{off} {off4}");
        let cols = c.reference_columns(&series);
        assert_eq!(cols[0].0, SloshingSmall::ETA_ANALYTIC);
        assert_eq!(cols[0].1, a);
        // the quarter column of M = 288 (24 columns of 1/24 m) is column 6, centred 0.2708 m from the wall
        assert_eq!(SloshingSmall::quarter_column(1.0 / 24.0, 24), (6, 6.5 / 24.0));
        assert_eq!(cols[1].0, SloshingSmall::ETA_QUARTER_ANALYTIC);
        assert_eq!(cols[1].1, c.analytic_eta_at(6.5 / 24.0, &t));
    }

    #[test]
    fn impacts_are_runs_above_the_threshold_merged_across_short_dips() {
        // bumps of height 1 at t = 1, 3, 5, 7 with a noisy dip splitting the one at 5
        let t: Vec<f64> = (0..=800).map(|k| k as f64 * 0.01).collect();
        let q: Vec<f64> = t
            .iter()
            .map(|&t| {
                let b: f64 = [1.0, 3.0, 5.0, 7.0].iter().map(|c| (-(t - c) * (t - c) / 0.01).exp()).sum();
                if (t - 5.02).abs() < 0.005 {
                    0.1
                } else {
                    b
                }
            })
            .collect();
        let imp = impacts(&t, &q, 0.5, 0.5, 0.5);
        assert_eq!(imp.peaks.len(), 4, "{:?}", imp.peaks);
        assert!((imp.period() - 2.0).abs() < 1e-9);
        assert!((imp.mean_peak() - 1.0).abs() < 1e-6);
        // without merging, the dip splits one impact into two
        assert_eq!(impacts(&t, &q, 0.5, 0.5, 0.0).peaks.len(), 5);
        // skipping the first 2 t~ drops the first bump
        assert_eq!(impacts(&t, &q, 2.0, 0.5, 0.5).peaks.len(), 3);
        assert!(impacts(&t, &vec![0.0; t.len()], 0.0, 0.5, 0.5).peaks.is_empty());
    }

    /// One spike 50× the ordinary impacts: measured against the run's largest excess it hides them all,
    /// against the median of the periods' maxima it is one impact among the others.
    #[test]
    fn a_spike_does_not_hide_the_impacts_under_the_median_of_period_peaks() {
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        // an impact of height 1 in the middle of each unit period, the one at 4.5 is 50 high
        let q: Vec<f64> = t
            .iter()
            .map(|&t| {
                (0..10)
                    .map(|k| {
                        let c = k as f64 + 0.5;
                        let h = if k == 4 { 50.0 } else { 1.0 };
                        h * (-(t - c) * (t - c) / 0.005).exp()
                    })
                    .sum()
            })
            .collect();
        // the rule before: half the run's largest excess
        let q_max = q.iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(impacts(&t, &q, 0.0, 0.5 * q_max, 0.25).peaks.len(), 1);
        let reference = median_period_peak(&t, &q, 0.0, 1.0);
        assert!((reference - 1.0).abs() < 1e-9, "{reference}");
        let imp = impacts(&t, &q, 0.0, 0.5 * reference, 0.25);
        assert_eq!(imp.peaks.len(), 10, "{:?}", imp.peaks);
        assert!((imp.period() - 1.0).abs() < 1e-9);
        // the median of an even count of periods is the mean of the middle two; NaN without samples
        let t4: Vec<f64> = (0..40).map(|k| k as f64 * 0.1).collect();
        let q4: Vec<f64> = t4.iter().map(|&t| [1.0, 3.0, 2.0, 8.0][t as usize] * (t - t.floor())).collect();
        assert!((median_period_peak(&t4, &q4, 0.0, 1.0) - 2.5 * 0.9).abs() < 1e-12);
        assert!(median_period_peak(&[0.0, 1.0], &[1.0, 2.0], 5.0, 1.0).is_nan());
        // a period whose samples span less than half of it does not count: the run's last sample alone
        // at t0 + nT (here 20, below every period's largest), or a failing run's last steps
        let mut t5 = t4.clone();
        let mut q5 = q4.clone();
        t5.push(4.0);
        q5.push(20.0);
        assert_eq!(median_period_peak(&t5, &q5, 0.0, 1.0), median_period_peak(&t4, &q4, 0.0, 1.0));
        t5.extend([4.1, 4.2, 4.3, 4.4]);
        q5.extend([0.0; 4]);
        assert_eq!(median_period_peak(&t5, &q5, 0.0, 1.0), median_period_peak(&t4, &q4, 0.0, 1.0));
        // one sample more, and it spans half a period
        t5.push(4.5);
        q5.push(0.0);
        assert!((median_period_peak(&t5, &q5, 0.0, 1.0) - 2.7).abs() < 1e-12);
    }

    /// Humps of height 1 once a unit period, six of them carrying a one-sample spike of 8 and the
    /// periods between carrying one-sample spikes of 3: on the raw signal the spikes set the threshold
    /// (half the median of the periods' maxima, here 4) and only the spiked humps count; through the
    /// moving average each hump is one impact, its peak the raw spike where it has one.
    #[test]
    fn impacts_through_the_moving_average_are_the_humps_not_the_spikes() {
        let dt = 0.002;
        let t: Vec<f64> = (0..=5000).map(|k| k as f64 * dt).collect();
        let spiked = [0, 1, 2, 4, 5, 7];
        let mut q: Vec<f64> = t
            .iter()
            .map(|&t| (0..10).map(|k| (-(t - (k as f64 + 0.3)).powi(2) / 0.002).exp()).sum())
            .collect();
        for k in 0..10 {
            if spiked.contains(&k) {
                q[((k as f64 + 0.3) / dt).round() as usize] = 8.0;
            }
            q[((k as f64 + 0.8) / dt).round() as usize] = 3.0;
        }
        let raw_level = 0.5 * median_period_peak(&t, &q, 0.0, 1.0);
        assert_eq!(raw_level, 4.0);
        let raw = impacts(&t, &q, 0.0, raw_level, 0.25);
        assert_eq!(raw.peaks.len(), spiked.len(), "{:?}", raw.peaks);
        assert!((raw.period() - 7.0 / 5.0).abs() < 1e-9, "{}", raw.period());

        let width = 0.05;
        let smooth = moving_average(&t, &q, width);
        let level = 0.5 * median_period_peak(&t, &smooth, 0.0, 1.0);
        assert!(level > 0.4 && level < 0.6, "{level}");
        let imp = impacts_smoothed(&t, &q, &smooth, 0.0, level, 0.25, 0.5 * width);
        assert_eq!(imp.peaks.len(), 10, "{:?}", imp.peaks);
        assert!((imp.period() - 1.0).abs() < 1e-9, "{}", imp.period());
        for (k, (&(tk, peak), &hump)) in imp.peaks.iter().zip(&imp.humps).enumerate() {
            assert!((tk - (k as f64 + 0.3)).abs() < 1e-9, "{k}: {tk}");
            assert_eq!(peak, if spiked.contains(&k) { 8.0 } else { 1.0 }, "{k}");
            assert!(hump > 0.9 && hump < 1.2, "{k}: {hump}");
        }
        assert!((imp.mean_peak() - (6.0 * 8.0 + 4.0) / 10.0).abs() < 1e-12);
        // the raw rule is the smoothed one with the signal as its own smoothing
        assert_eq!(impacts_smoothed(&t, &q, &q, 0.0, raw_level, 0.25, 0.0), raw);
    }

    #[test]
    fn violent_case_sensors_and_duration() {
        let c = SloshingViolent { params: SloshingViolentParams::default() };
        let setup = c.setup().unwrap();
        let names: Vec<&str> = setup.probes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            ["runup_left_over_d", "p_left_100mm", "p_left_100mm_fluid", "p_left_50mm", "p_left_50mm_fluid"]
        );
        // hydrostatic start: p at 0.05 m interpolated between wall particles at ρ g (d − y), and the
        // fluid's Shepard average there (one-sided support, symmetric in y: exact for p linear in y)
        for k in [3, 4] {
            let p = setup.probes[k].measure(&setup.particles, setup.s);
            assert!((p - (0.12 - 0.05) / 0.12).abs() < 1e-12, "{}: {p}", names[k]);
        }
        // 10 periods of 1.5 s in t~ = t·sqrt(g/d)
        assert!((c.duration().unwrap() - 15.0 / (0.12f64 / 9.81).sqrt()).abs() < 1e-9);
        let bad = SloshingViolent {
            params: SloshingViolentParams {
                sensors: vec![LeftWallSensor { name: "x".into(), height: 0.4 }],
                ..Default::default()
            },
        };
        assert!(matches!(bad.setup(), Err(CaseError::Invalid { field, .. }) if field == "sensors[0].height"));
    }
}
