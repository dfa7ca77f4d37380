//! Still water in a tank at rest: the hydrostatic regression case (issue "solver core").
//!
//! A tank `width` wide holding water `depth` deep, open at the top by default, particles on a
//! cell-centred lattice. Probes: largest displacement over s, spread of the initial surface row
//! over s, mean pressure of the bottom wall row over ρ0·g·d and of the lowest fluid row over
//! ρ0·g·(d − s/2). Scalings t~ = t·sqrt(g/d). Imports core and sibling cases only.

use serde::{Deserialize, Serialize};

use super::tank::{set_hydrostatic_pressure, FluidBlock, Tank, WallOffset};
use super::{lattice_for, Case, CaseError, CaseSetup, Metric};
use crate::core::body_force::BodyForce;
use crate::core::probes::{Probe, ProbeKind, Series};
use crate::core::system::Physics;

/// Still-water parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StillWaterParams {
    /// Fluid particles M.
    #[serde(alias = "M")]
    pub particles: usize,
    /// Tank width (m).
    pub width: f64,
    /// Water depth d (m).
    pub depth: f64,
    /// Tank height (m).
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
}

impl Default for StillWaterParams {
    fn default() -> Self {
        Self {
            particles: 800,
            width: 1.0,
            depth: 0.5,
            tank_height: 1.0,
            top_wall: false,
            h_over_s: 1.8,
            dummy_layers: 2,
            wall_offset: WallOffset::Auto,
            rho0: 1000.0,
            g: 9.81,
            nu: 1e-6,
        }
    }
}

/// The still-water case.
#[derive(Debug, Clone, PartialEq)]
pub struct StillWater {
    /// Its parameters.
    pub params: StillWaterParams,
}

impl StillWater {
    /// Largest fluid displacement over s.
    pub const DISPLACEMENT: &'static str = "max_displacement_over_s";
    /// Spread of the initial surface row over s.
    pub const SPREAD: &'static str = "surface_spread_over_s";
    /// Bottom wall row pressure over ρ0 g d.
    pub const P_WALL: &'static str = "p_bottom_wall_over_rho_g_d";
    /// Lowest fluid row pressure over ρ0 g (d − s/2).
    pub const P_FLUID: &'static str = "p_bottom_fluid_over_hydrostatic";
}

impl Case for StillWater {
    fn name(&self) -> &'static str {
        "still_water"
    }

    fn setup(&self) -> Result<CaseSetup, CaseError> {
        let q = &self.params;
        let (s, nx, ny) = lattice_for(q.particles, q.width, q.depth, &[q.width, q.tank_height])?;
        let tank = Tank {
            width: q.width,
            height: q.tank_height,
            top_wall: q.top_wall,
            s,
            dummy_layers: q.dummy_layers,
            wall_offset: q.wall_offset,
        };
        let (mut particles, layout) = tank.build(&[FluidBlock { origin: [0.0, 0.0], nx, ny }], q.rho0);
        let d = q.depth;
        set_hydrostatic_pressure(&mut particles, q.rho0, q.g, |_| Some(d));
        let fluid: Vec<usize> = (0..layout.fluid).collect();
        let initial: Vec<[f64; 2]> = fluid.iter().map(|&i| particles.pos[i]).collect();
        let top_row: Vec<usize> = (layout.fluid - nx..layout.fluid).collect();
        let bottom_row: Vec<usize> = (0..nx).collect();
        let scale_p = q.rho0 * q.g * d;
        let probes = vec![
            Probe {
                name: Self::DISPLACEMENT.into(),
                kind: ProbeKind::MaxDisplacement { particles: fluid, initial },
                scale: s,
            },
            Probe {
                name: Self::SPREAD.into(),
                kind: ProbeKind::HeightSpread { particles: top_row },
                scale: s,
            },
            Probe {
                name: Self::P_WALL.into(),
                kind: ProbeKind::MeanPressure { particles: layout.bottom_wall.clone() },
                scale: scale_p,
            },
            Probe {
                name: Self::P_FLUID.into(),
                kind: ProbeKind::MeanPressure { particles: bottom_row },
                scale: q.rho0 * q.g * (d - 0.5 * s),
            },
        ];
        let _ = ny;
        Ok(CaseSetup {
            particles,
            s,
            h_over_s: q.h_over_s,
            physics: Physics { rho0: q.rho0, g: q.g, nu: q.nu, l_ref: d },
            body_force: BodyForce::Constant([0.0, -q.g]),
            domain: tank.domain(),
            probes,
        })
    }

    fn time_label(&self) -> &'static str {
        "t~ = t·√(g/d)"
    }

    fn pressure_scale(&self) -> (f64, &'static str) {
        (self.params.rho0 * self.params.g * self.params.depth, "p / (ρ0 g d)")
    }

    fn metrics(&self, series: &Series) -> Vec<Metric> {
        let mut out = Vec::new();
        let last = |name: &str| series.column(name).and_then(|c| c.last().copied()).unwrap_or(f64::NAN);
        let max = |name: &str| {
            series.column(name).map(|c| c.iter().copied().fold(f64::NAN, f64::max)).unwrap_or(f64::NAN)
        };
        out.push(("max_displacement_over_s".into(), max(Self::DISPLACEMENT)));
        out.push(("max_surface_spread_over_s".into(), max(Self::SPREAD)));
        out.push(("final_p_bottom_wall_over_rho_g_d".into(), last(Self::P_WALL)));
        out.push(("final_p_bottom_fluid_over_hydrostatic".into(), last(Self::P_FLUID)));
        out
    }
}
