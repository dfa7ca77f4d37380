//! Particle storage as a structure of arrays (docs/method.md §1, §8.1).
//!
//! Every particle has a kind (fluid, wall, dummy), position, velocity, density, pressure,
//! mass and, for walls, an inward unit normal. Wall and dummy particles never move in the
//! computational frame; their velocity field carries the wall velocity U (the cavity lid).
//! Imports nothing but std.

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// Moves with the flow.
    Fluid = 0,
    /// Sits on a physical wall; carries a pressure unknown and a normal.
    Wall = 1,
    /// Outside a wall, in kernel sums only.
    Dummy = 2,
}

impl Kind {
    /// Short lower-case name, as stored in snapshots.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Fluid => "fluid",
            Kind::Wall => "wall",
            Kind::Dummy => "dummy",
        }
    }
}

/// The particle set of one job.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Kind of each particle.
    pub kind: Vec<Kind>,
    /// Position (m).
    pub pos: Vec<[f64; 2]>,
    /// Velocity (m/s); for wall and dummy particles the wall velocity U.
    pub vel: Vec<[f64; 2]>,
    /// Density (kg/m³).
    pub rho: Vec<f64>,
    /// Pressure (Pa).
    pub p: Vec<f64>,
    /// Mass (kg per metre of depth).
    pub mass: Vec<f64>,
    /// Inward unit wall normal (walls; zero elsewhere).
    pub normal: Vec<[f64; 2]>,
    /// Flagged as a free-surface particle at the last detection.
    pub free_surface: Vec<bool>,
    /// Stable particle number, assigned at creation (kept when storage is reordered).
    pub id: Vec<u32>,
}

impl Particles {
    /// Empty set with room for `n` particles.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            kind: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            rho: Vec::with_capacity(n),
            p: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            normal: Vec::with_capacity(n),
            free_surface: Vec::with_capacity(n),
            id: Vec::with_capacity(n),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Append one particle at rest with density `rho`, mass `mass` and zero pressure.
    pub fn push(&mut self, kind: Kind, pos: [f64; 2], rho: f64, mass: f64, normal: [f64; 2]) {
        let id = self.pos.len() as u32;
        self.kind.push(kind);
        self.pos.push(pos);
        self.vel.push([0.0, 0.0]);
        self.rho.push(rho);
        self.p.push(0.0);
        self.mass.push(mass);
        self.normal.push(normal);
        self.free_surface.push(false);
        self.id.push(id);
    }

    /// Number of particles of a kind.
    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }

    /// Indices of the fluid particles.
    pub fn fluid_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.kind.iter().enumerate().filter(|(_, &k)| k == Kind::Fluid).map(|(i, _)| i)
    }

    /// Axis-aligned bounding box of all particles: (min, max).
    pub fn bounding_box(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in &self.pos {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }
}
