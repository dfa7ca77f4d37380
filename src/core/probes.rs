//! Probes: quantities measured from the particle state at output steps, and the time
//! series they fill (docs/method.md §12.1–12.2).
//!
//! A probe's raw value is in SI units; it is stored divided by its `scale` (for example
//! L for the front, ρ0·g·H for pressure), so column names carry the scaling. Wall pressure
//! is the linear interpolation between the wall particles that bracket the probe height [C].
//! Imports core only.

use super::kernel::CubicSpline;
use super::particles::{Kind, Particles};

/// What a probe measures.
#[derive(Debug, Clone, PartialEq)]
pub enum ProbeKind {
    /// Surge front: max x of the fluid particles plus s/2, minus `x0` (the wall behind the column).
    FrontX { x0: f64 },
    /// Column height at a wall: max y of the fluid particles within one spacing of the wall at
    /// `x_wall` (on the side given by `inward`, +1 for a left wall), plus s/2, minus `y0`.
    ColumnHeight { x_wall: f64, inward: f64, y0: f64 },
    /// Pressure on a wall at height `y` (m): interpolated between the two wall particles
    /// (indices in `wall`, sorted by y) that bracket it.
    WallPressure { wall: Vec<usize>, y: f64 },
    /// Mean vertical displacement y(t) − y(0) of a set of particles chosen at t = 0 (the
    /// surface particles of the column next to a wall), with their initial heights.
    SurfaceElevation { particles: Vec<usize>, y_initial: Vec<f64> },
    /// Largest distance of any of `particles` from its initial position `initial`.
    MaxDisplacement { particles: Vec<usize>, initial: Vec<[f64; 2]> },
    /// Spread max y − min y over `particles` (e.g. the initial free-surface row).
    HeightSpread { particles: Vec<usize> },
    /// Mean pressure over `particles`.
    MeanPressure { particles: Vec<usize> },
    /// Pressure of the fluid at a point (e.g. on a wall): the Shepard average
    /// Σ p_j W_j V_j / Σ W_j V_j over fluid particles within the support of `kernel`
    /// (V_j = m_j/ρ_j); 0 where that weight Σ W_j V_j is below `min_weight` (a dry point).
    /// Unlike [`ProbeKind::WallPressure`] it reads no wall particle, whose state may be stale
    /// where the fluid has left (WCSPH's boundary particles keep their density when dry).
    FluidPressure { point: [f64; 2], kernel: CubicSpline, min_weight: f64 },
}

/// A named probe with its scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    /// Column name in the time series, e.g. `x_front_over_l` or `p1`.
    pub name: String,
    /// What it measures.
    pub kind: ProbeKind,
    /// Stored value = raw value / scale.
    pub scale: f64,
}

impl Probe {
    /// The probe's value for the current state, already divided by `scale`.
    pub fn measure(&self, p: &Particles, s: f64) -> f64 {
        let raw = match &self.kind {
            ProbeKind::FrontX { x0 } => {
                let mut xmax = f64::NEG_INFINITY;
                for (k, x) in p.kind.iter().zip(&p.pos) {
                    if *k == Kind::Fluid {
                        xmax = xmax.max(x[0]);
                    }
                }
                xmax + 0.5 * s - x0
            }
            ProbeKind::ColumnHeight { x_wall, inward, y0 } => {
                let mut ymax = f64::NEG_INFINITY;
                for (k, x) in p.kind.iter().zip(&p.pos) {
                    let d = (x[0] - x_wall) * inward;
                    if *k == Kind::Fluid && (0.0..s).contains(&d) {
                        ymax = ymax.max(x[1]);
                    }
                }
                if ymax.is_finite() {
                    ymax + 0.5 * s - y0
                } else {
                    0.0
                }
            }
            ProbeKind::WallPressure { wall, y } => interpolate_on_wall(p, wall, *y),
            ProbeKind::MaxDisplacement { particles, initial } => particles
                .iter()
                .zip(initial)
                .map(|(&i, x0)| (p.pos[i][0] - x0[0]).hypot(p.pos[i][1] - x0[1]))
                .fold(0.0, f64::max),
            ProbeKind::HeightSpread { particles } => {
                let (lo, hi) = particles.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &i| {
                    (lo.min(p.pos[i][1]), hi.max(p.pos[i][1]))
                });
                hi - lo
            }
            ProbeKind::MeanPressure { particles } => {
                particles.iter().map(|&i| p.p[i]).sum::<f64>() / particles.len().max(1) as f64
            }
            ProbeKind::FluidPressure { point, kernel, min_weight } => {
                let r2max = kernel.support() * kernel.support();
                let (mut sw, mut swp) = (0.0, 0.0);
                for i in 0..p.len() {
                    if p.kind[i] != Kind::Fluid {
                        continue;
                    }
                    let (dx, dy) = (p.pos[i][0] - point[0], p.pos[i][1] - point[1]);
                    let r2 = dx * dx + dy * dy;
                    if r2 < r2max {
                        let wv = kernel.w(r2.sqrt()) * p.mass[i] / p.rho[i];
                        sw += wv;
                        swp += wv * p.p[i];
                    }
                }
                if sw >= *min_weight && sw > 0.0 {
                    swp / sw
                } else {
                    0.0
                }
            }
            ProbeKind::SurfaceElevation { particles, y_initial } => {
                if particles.is_empty() {
                    f64::NAN
                } else {
                    let sum: f64 = particles.iter().zip(y_initial).map(|(&i, &y0)| p.pos[i][1] - y0).sum();
                    sum / particles.len() as f64
                }
            }
        };
        raw / self.scale
    }
}

/// Pressure at height `y` on a wall given by particle indices sorted by y.
fn interpolate_on_wall(p: &Particles, wall: &[usize], y: f64) -> f64 {
    if wall.is_empty() {
        return f64::NAN;
    }
    let first = wall[0];
    if y <= p.pos[first][1] {
        return p.p[first];
    }
    for w in wall.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (ya, yb) = (p.pos[a][1], p.pos[b][1]);
        if y <= yb {
            let f = (y - ya) / (yb - ya);
            return p.p[a] + f * (p.p[b] - p.p[a]);
        }
    }
    p.p[*wall.last().unwrap()]
}

/// Probe values over time: one row per output step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Probe names, one per value column.
    pub names: Vec<String>,
    /// Step number of each row.
    pub step: Vec<u64>,
    /// Nondimensional time of each row.
    pub t_tilde: Vec<f64>,
    /// `values[k][row]` for probe k.
    pub values: Vec<Vec<f64>>,
}

impl Series {
    /// An empty series for these probes.
    pub fn new(probes: &[Probe]) -> Self {
        Self {
            names: probes.iter().map(|p| p.name.clone()).collect(),
            step: Vec::new(),
            t_tilde: Vec::new(),
            values: vec![Vec::new(); probes.len()],
        }
    }

    /// Append a row measured from the current state.
    pub fn record(&mut self, probes: &[Probe], p: &Particles, s: f64, step: u64, t_tilde: f64) {
        self.step.push(step);
        self.t_tilde.push(t_tilde);
        for (k, probe) in probes.iter().enumerate() {
            self.values[k].push(probe.measure(p, s));
        }
    }

    /// The column of a probe by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|k| self.values[k].as_slice())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_tilde.len()
    }

    /// True when no row has been recorded.
    pub fn is_empty(&self) -> bool {
        self.t_tilde.is_empty()
    }
}

/// All particles at one instant, for snapshots.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// Nondimensional time.
    pub t_tilde: f64,
    /// Step number.
    pub step: u64,
    /// Particle ids.
    pub id: Vec<u32>,
    /// Kind of each particle.
    pub kind: Vec<Kind>,
    /// Positions (m).
    pub pos: Vec<[f64; 2]>,
    /// Velocities (m/s).
    pub vel: Vec<[f64; 2]>,
    /// Pressures (Pa).
    pub p: Vec<f64>,
    /// Free-surface flags.
    pub free_surface: Vec<bool>,
}

impl Snapshot {
    /// Copy the current state (fluid and wall particles; dummies are left out).
    pub fn take(p: &Particles, step: u64, t_tilde: f64) -> Self {
        let keep: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] != Kind::Dummy).collect();
        Self {
            t_tilde,
            step,
            id: keep.iter().map(|&i| p.id[i]).collect(),
            kind: keep.iter().map(|&i| p.kind[i]).collect(),
            pos: keep.iter().map(|&i| p.pos[i]).collect(),
            vel: keep.iter().map(|&i| p.vel[i]).collect(),
            p: keep.iter().map(|&i| p.p[i]).collect(),
            free_surface: keep.iter().map(|&i| p.free_surface[i]).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 × 20 lattice of fluid over [0, 1]², spacing 0.05, with p = ρ g (1 − y).
    fn block() -> Particles {
        let s = 0.05;
        let mut p = Particles::with_capacity(400);
        for j in 0..20 {
            for i in 0..20 {
                p.push(
                    Kind::Fluid,
                    [(i as f64 + 0.5) * s, (j as f64 + 0.5) * s],
                    1000.0,
                    1000.0 * s * s,
                    [0.0; 2],
                );
            }
        }
        for i in 0..p.len() {
            p.p[i] = 1000.0 * 9.81 * (1.0 - p.pos[i][1]);
        }
        p
    }

    #[test]
    fn fluid_pressure_on_a_wall_reproduces_a_hydrostatic_field() {
        let p = block();
        let kernel = CubicSpline::from_spacing(0.05, 1.8);
        let probe = |point: [f64; 2]| Probe {
            name: "p".into(),
            kind: ProbeKind::FluidPressure { point, kernel, min_weight: 0.1 },
            scale: 1000.0 * 9.81,
        };
        // on the wall x = 0 at mid-height: the one-sided support is symmetric in y, so a field
        // linear in y is reproduced exactly
        let v = probe([0.0, 0.5]).measure(&p, 0.05);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
        // in the interior, at a point between particles, also exact (symmetric support)
        let v = probe([0.5, 0.5]).measure(&p, 0.05);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
        // a point with no fluid within the support is dry
        assert_eq!(probe([3.0, 0.5]).measure(&p, 0.05), 0.0);
        // a point at the edge of the support sees a weight below the threshold: dry too
        let edge = probe([-2.0 * kernel.h + 0.03, 0.5]).measure(&p, 0.05);
        assert_eq!(edge, 0.0);
    }
}
