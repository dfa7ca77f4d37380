//! Dam break in a tank, non-breaking (A) and breaking in a closed tank (B)
//! (docs/method.md §12.1–12.2).
//!
//! A water column L × H (default 0.5 m × 1 m) at the left of a tank D wide (2 m) with a lid at
//! 2H; M fluid particles on a cell-centred lattice, s = sqrt(L·H/M). Scalings: t~ = t·sqrt(g/H),
//! front over L, column height over H, pressure over ρ0·g·H. Reference: Martin & Moyce (1952)
//! front (T = 2·t~). Imports core and sibling cases only.

use serde::{Deserialize, Serialize};

use super::error_measures::roughness;
use super::reference::{front_error, front_speed, front_time_shift, ReferenceSeries};
use super::tank::{set_hydrostatic_pressure, FluidBlock, Tank, WallOffset};
use super::{lattice_for, Case, CaseError, CaseSetup, Metric, Overlay};
use crate::core::body_force::BodyForce;
use crate::core::probes::{Probe, ProbeKind, Series};
use crate::core::system::Physics;

/// A pressure sensor on a wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSensor {
    /// Column name in the results, e.g. `p1`.
    pub name: String,
    /// `left` or `right`.
    pub wall: WallSide,
    /// Height above the bottom over H.
    pub height_over_h: f64,
}

/// Which vertical wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WallSide {
    /// x = 0.
    Left,
    /// x = D.
    Right,
}

/// Dam-break parameters; defaults are §12.1–12.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DamBreakParams {
    /// Fluid particles M (800, 1250, 1800, 3200, 5000, 7200 in the paper).
    #[serde(alias = "M")]
    pub particles: usize,
    /// Column width L (m).
    pub column_width: f64,
    /// Column height H (m).
    pub column_height: f64,
    /// Tank width D (m).
    pub tank_width: f64,
    /// Tank height (m); the lid sits here when `top_wall`.
    pub tank_height: f64,
    /// Closed tank.
    pub top_wall: bool,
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
    /// Wall pressure sensors.
    pub sensors: Vec<WallSensor>,
}

impl Default for DamBreakParams {
    fn default() -> Self {
        Self {
            particles: 800,
            column_width: 0.5,
            column_height: 1.0,
            tank_width: 2.0,
            tank_height: 2.0,
            top_wall: true,
            h_over_s: 1.8,
            dummy_layers: 2,
            wall_offset: WallOffset::Auto,
            rho0: 1000.0,
            g: 9.81,
            nu: 1e-6,
            sensors: vec![
                WallSensor { name: "p1".into(), wall: WallSide::Left, height_over_h: 0.1 },
                WallSensor { name: "p2".into(), wall: WallSide::Right, height_over_h: 0.05 },
            ],
        }
    }
}

/// The dam-break case.
#[derive(Debug, Clone, PartialEq)]
pub struct DamBreak {
    /// Its parameters.
    pub params: DamBreakParams,
}

impl DamBreak {
    /// Probe column names.
    pub const FRONT: &'static str = "x_front_over_l";
    /// Column height at the left wall over H.
    pub const HEIGHT: &'static str = "y_top_over_h";
    /// Moving-average window of the pressure roughness metrics (t~).
    pub const ROUGHNESS_WINDOW: f64 = 0.1;
    /// Start of the pressure roughness metrics (t~): after the impulsive start.
    pub const ROUGHNESS_START: f64 = 0.1;
    /// Shifts searched by `front_time_shift_martin_moyce` (t~), every 0.001.
    pub const FRONT_SHIFT_RANGE: (f64, f64) = (-0.4, 0.4);
    /// Positions X_f/L over which `front_speed_over_sqrt_gh` is fitted: down the tank, before the far
    /// wall (X_f/L = 4 in the paper's tank). Martin & Moyce's five points there give 1.378 (test in
    /// reference.rs).
    pub const FRONT_SPEED_BAND: (f64, f64) = (2.5, 3.5);
    /// Suffix of a sensor's second column: the fluid's pressure at the sensor point on the wall (Shepard
    /// average of the fluid particles, `ProbeKind::FluidPressure`), beside the wall particles'
    /// interpolated pressure in the column named after the sensor. WCSPH's wall particles keep the density
    /// an impact gave them (dam break B, M = 7200, t~ = 4: wall particles at p2 5.0 ρgH beside fluid at
    /// 0.52 ρgH), so only this column compares the methods fairly.
    pub const FLUID_SUFFIX: &'static str = "_fluid";
    /// Kernel weight Σ W V below which the fluid-side sensor reads 0 (dry), as for the violent sloshing.
    pub const DRY_WEIGHT: f64 = 0.1;
}

impl Case for DamBreak {
    fn name(&self) -> &'static str {
        "dam_break"
    }

    fn setup(&self) -> Result<CaseSetup, CaseError> {
        let q = &self.params;
        for (field, v) in [
            ("column_width", q.column_width),
            ("column_height", q.column_height),
            ("tank_width", q.tank_width),
            ("tank_height", q.tank_height),
            ("h_over_s", q.h_over_s),
            ("rho0", q.rho0),
            ("g", q.g),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(CaseError::Invalid {
                    field: field.into(),
                    reason: format!("must be positive, got {v}"),
                });
            }
        }
        if q.tank_width < q.column_width || q.tank_height < q.column_height {
            return Err(CaseError::Invalid {
                field: "tank_width".into(),
                reason: "the column must fit in the tank".into(),
            });
        }
        let (s, nx, ny) =
            lattice_for(q.particles, q.column_width, q.column_height, &[q.tank_width, q.tank_height])?;
        let tank = Tank {
            width: q.tank_width,
            height: q.tank_height,
            top_wall: q.top_wall,
            s,
            dummy_layers: q.dummy_layers,
            wall_offset: q.wall_offset,
        };
        let (mut particles, layout) = tank.build(&[FluidBlock { origin: [0.0, 0.0], nx, ny }], q.rho0);
        let (l, h) = (q.column_width, q.column_height);
        set_hydrostatic_pressure(&mut particles, q.rho0, q.g, |x| (x <= l).then_some(h));
        let mut probes = vec![
            Probe { name: Self::FRONT.into(), kind: ProbeKind::FrontX { x0: 0.0 }, scale: l },
            Probe {
                name: Self::HEIGHT.into(),
                kind: ProbeKind::ColumnHeight { x_wall: 0.0, inward: 1.0, y0: 0.0 },
                scale: h,
            },
        ];
        let kernel = crate::core::kernel::CubicSpline::from_spacing(s, q.h_over_s);
        for sensor in &q.sensors {
            let (wall, x) = match sensor.wall {
                WallSide::Left => (layout.left_wall.clone(), 0.0),
                WallSide::Right => (layout.right_wall.clone(), q.tank_width),
            };
            let y = sensor.height_over_h * h;
            probes.push(Probe {
                name: sensor.name.clone(),
                kind: ProbeKind::WallPressure { wall, y },
                scale: q.rho0 * q.g * h,
            });
            probes.push(Probe {
                name: format!("{}{}", sensor.name, Self::FLUID_SUFFIX),
                kind: ProbeKind::FluidPressure { point: [x, y], kernel, min_weight: Self::DRY_WEIGHT },
                scale: q.rho0 * q.g * h,
            });
        }
        Ok(CaseSetup {
            particles,
            s,
            h_over_s: q.h_over_s,
            physics: Physics { rho0: q.rho0, g: q.g, nu: q.nu, l_ref: h },
            body_force: BodyForce::Constant([0.0, -q.g]),
            domain: tank.domain(),
            probes,
        })
    }

    fn metrics(&self, series: &Series) -> Vec<Metric> {
        let mut out = Vec::new();
        if let Some(front) = series.column(Self::FRONT) {
            let e = front_error(&series.t_tilde, front, &ReferenceSeries::martin_moyce_1952_front());
            out.push(("front_error_martin_moyce".into(), e.mean_relative_error));
            out.push(("front_error_points".into(), e.points_used as f64));
            let e = front_error(&series.t_tilde, front, &ReferenceSeries::koshizuka_oka_1996_front());
            out.push(("front_error_koshizuka_oka".into(), e.mean_relative_error));
            // how the front differs from Martin & Moyce: by a lead taken at the start (a time shift) or by
            // its speed down the tank (X_f/L from 2.5 to 3.5, in √(gH))
            let mm = ReferenceSeries::martin_moyce_1952_front();
            let (shift, e) = front_time_shift(&series.t_tilde, front, &mm, Self::FRONT_SHIFT_RANGE, 0.001)
                .map_or((f64::NAN, f64::NAN), |(s, e)| (s, e.mean_relative_error));
            out.push(("front_time_shift_martin_moyce".into(), shift));
            out.push(("front_error_martin_moyce_shifted".into(), e));
            let scale = self.params.column_width / self.params.column_height;
            let v =
                front_speed(&series.t_tilde, front, Self::FRONT_SPEED_BAND).map_or(f64::NAN, |v| v * scale);
            out.push(("front_speed_over_sqrt_gh".into(), v));
        }
        // pressure roughness per sensor (docs/method.md §12.1–12.2 "oscillations"): RMS of p/(ρ0 g H) minus
        // its centred moving average over ROUGHNESS_WINDOW t~, on t~ ≥ ROUGHNESS_START (skips the start)
        let columns = self
            .params
            .sensors
            .iter()
            .flat_map(|sensor| [sensor.name.clone(), format!("{}{}", sensor.name, Self::FLUID_SUFFIX)]);
        for name in columns {
            let Some(col) = series.column(&name) else { continue };
            let t = &series.t_tilde;
            let k0 = t.iter().position(|&t| t >= Self::ROUGHNESS_START).unwrap_or(series.len());
            // the last record (the final step) may fall off the output grid: keep the uniform part
            let mut k1 = t.len();
            if k1 >= k0 + 3 {
                let dt = t[k0 + 1] - t[k0];
                while k1 > k0 + 2 && ((t[k1 - 1] - t[k1 - 2]) - dt).abs() > 1e-6 * dt.abs().max(1e-12) {
                    k1 -= 1;
                }
            }
            let r = roughness(&t[k0..k1], &col[k0..k1], Self::ROUGHNESS_WINDOW);
            out.push((format!("{name}_roughness"), r.map_or(f64::NAN, |r| r.rms)));
        }
        out
    }

    fn time_label(&self) -> &'static str {
        "t~ = t·√(g/H)"
    }

    fn pressure_scale(&self) -> (f64, &'static str) {
        (self.params.rho0 * self.params.g * self.params.column_height, "p / (ρ0 g H)")
    }

    fn overlays(&self) -> Vec<Overlay> {
        [ReferenceSeries::martin_moyce_1952_front(), ReferenceSeries::koshizuka_oka_1996_front()]
            .into_iter()
            .map(|r| Overlay {
                probe: Self::FRONT.into(),
                label: r.citation.clone(),
                points: r.x.iter().copied().zip(r.y.iter().copied()).collect(),
                line: false,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At t = 0 the column carries p = ρg(H − y): the fluid-side sensor p1_fluid at 0.1H on the left wall
    /// reads 0.9 ρgH (at M = 7200 its one-sided support lies clear of the bed, and the rows 11.5 s and
    /// 12.5 s sit symmetrically about 0.1H = 12 s, so the Shepard average of the linear field is exact),
    /// and p2_fluid on the dry right wall reads 0.
    #[test]
    fn fluid_side_sensors_read_the_initial_hydrostatic_column() {
        let case = DamBreak { params: DamBreakParams { particles: 7200, ..Default::default() } };
        let setup = case.setup().unwrap();
        let sys = setup.system(1);
        let read = |name: &str| {
            let probe = setup.probes.iter().find(|p| p.name == name).unwrap();
            probe.measure(&sys.particles, setup.s)
        };
        assert!((read("p1_fluid") - 0.9).abs() < 1e-9, "{}", read("p1_fluid"));
        assert_eq!(read("p2_fluid"), 0.0);
    }
}
