//! Rectangular tank geometry shared by the dam-break, still-water and sloshing cases
//! (docs/method.md §8.1).
//!
//! Fluid blocks are cell-centred lattices of spacing s. One row of wall particles lies on
//! each wall at spacing s (corners carry the bisector normal), and `dummy_layers` rows of
//! dummy particles lie outside at s, 2s, …, extended round the corners. Normals point into
//! the fluid. Imports core only.

use crate::core::particles::{Kind, Particles};

/// A closed or open rectangular tank [0, width] × [0, height].
#[derive(Debug, Clone, PartialEq)]
pub struct Tank {
    /// Inner width (m).
    pub width: f64,
    /// Inner height (m); walls reach this height.
    pub height: f64,
    /// A rigid lid at y = height.
    pub top_wall: bool,
    /// Particle spacing s (m).
    pub s: f64,
    /// Rows of dummy particles outside each wall (2 by default).
    pub dummy_layers: usize,
    /// Where the wall rows sit.
    pub wall_offset: WallOffset,
}

/// Where the wall particle rows sit relative to the physical walls (docs/method.md §8.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallOffset {
    /// The method's preference (`methods::default_wall_offset`), resolved when a job is
    /// expanded: `lattice` for WCSPH's dynamic boundary particles, `on_wall` for the
    /// projection methods. Taken as `on_wall` if it reaches the geometry unresolved.
    #[default]
    Auto,
    /// On the walls: the gap to the first fluid row is s/2 [C].
    OnWall,
    /// Half a spacing outside, so fluid, wall and dummy rows form one lattice.
    Lattice,
}

/// A block of fluid: `nx × ny` cells of side s with lower-left corner `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidBlock {
    /// Lower-left corner (m).
    pub origin: [f64; 2],
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
}

/// Where the walls' particles are, for probes and wall conditions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TankLayout {
    /// Wall particles on the left wall (x = 0), sorted by y, corners included.
    pub left_wall: Vec<usize>,
    /// Wall particles on the right wall (x = width), sorted by y, corners included.
    pub right_wall: Vec<usize>,
    /// Wall particles on the bottom (y = 0), sorted by x.
    pub bottom_wall: Vec<usize>,
    /// Wall particles on the lid, sorted by x (empty for an open tank).
    pub top_wall: Vec<usize>,
    /// Number of fluid particles.
    pub fluid: usize,
}

/// Number of spacings `len/s` when it is an integer (within 1e-9), else None.
pub fn whole_cells(len: f64, s: f64) -> Option<usize> {
    let n = len / s;
    let r = n.round();
    ((n - r).abs() < 1e-9 * n.max(1.0) && r >= 1.0).then_some(r as usize)
}

impl Tank {
    /// Distance of the wall rows outside the physical walls: 0 (`on_wall`) or s/2 (`lattice`).
    pub fn offset(&self) -> f64 {
        match self.wall_offset {
            WallOffset::OnWall | WallOffset::Auto => 0.0,
            WallOffset::Lattice => 0.5 * self.s,
        }
    }

    /// Particles for this tank holding `blocks` of fluid at density `rho0`, mass ρ0·s².
    /// Fluid particles come first, in block order, row by row.
    pub fn build(&self, blocks: &[FluidBlock], rho0: f64) -> (Particles, TankLayout) {
        let s = self.s;
        let m = rho0 * s * s;
        let o = self.offset();
        whole_cells(self.width, s).expect("tank width is a whole number of spacings");
        whole_cells(self.height, s).expect("tank height is a whole number of spacings");
        // wall particles along the bottom: x = −o + i·s, i = 0..nb; up the sides: y = −o + j·s, j = 1..=ns
        let nb = ((self.width + 2.0 * o) / s).round() as usize;
        let ns = ((self.height + 2.0 * o) / s).round() as usize;
        let mut p = Particles::with_capacity(
            blocks.iter().map(|b| b.nx * b.ny).sum::<usize>() + (nb + ns) * 2 * (1 + self.dummy_layers) + 64,
        );
        let mut layout = TankLayout::default();
        for b in blocks {
            for j in 0..b.ny {
                for i in 0..b.nx {
                    let x = b.origin[0] + (i as f64 + 0.5) * s;
                    let y = b.origin[1] + (j as f64 + 0.5) * s;
                    p.push(Kind::Fluid, [x, y], rho0, m, [0.0, 0.0]);
                }
            }
        }
        layout.fluid = p.len();
        let r2 = std::f64::consts::FRAC_1_SQRT_2;
        let (w, h) = (self.width, self.height);
        let xw = |i: i64| -o + i as f64 * s;
        // bottom wall, corners included
        for i in 0..=nb {
            let n = if i == 0 {
                [r2, r2]
            } else if i == nb {
                [-r2, r2]
            } else {
                [0.0, 1.0]
            };
            layout.bottom_wall.push(p.len());
            p.push(Kind::Wall, [xw(i as i64), -o], rho0, m, n);
        }
        // side walls from the bottom row up to the top (the top corners belong to the sides)
        for j in 1..=ns {
            let y = xw(j as i64);
            let top_corner = j == ns && self.top_wall;
            layout.left_wall.push(p.len());
            p.push(Kind::Wall, [-o, y], rho0, m, if top_corner { [r2, -r2] } else { [1.0, 0.0] });
            layout.right_wall.push(p.len());
            p.push(Kind::Wall, [w + o, y], rho0, m, if top_corner { [-r2, -r2] } else { [-1.0, 0.0] });
        }
        layout.left_wall.insert(0, layout.bottom_wall[0]);
        layout.right_wall.insert(0, *layout.bottom_wall.last().unwrap());
        if self.top_wall {
            layout.top_wall.push(*layout.left_wall.last().unwrap());
            for i in 1..nb {
                layout.top_wall.push(p.len());
                p.push(Kind::Wall, [xw(i as i64), h + o], rho0, m, [0.0, -1.0]);
            }
            layout.top_wall.push(*layout.right_wall.last().unwrap());
        }
        // dummy layers, extended round the corners
        let nd = self.dummy_layers as i64;
        for l in 1..=nd {
            let d = o + l as f64 * s;
            for i in -nd..=(nb as i64 + nd) {
                p.push(Kind::Dummy, [xw(i), -d], rho0, m, [0.0, 0.0]);
                if self.top_wall {
                    p.push(Kind::Dummy, [xw(i), h + d], rho0, m, [0.0, 0.0]);
                }
            }
            for j in 0..=ns as i64 {
                p.push(Kind::Dummy, [-d, xw(j)], rho0, m, [0.0, 0.0]);
                p.push(Kind::Dummy, [w + d, xw(j)], rho0, m, [0.0, 0.0]);
            }
        }
        (p, layout)
    }

    /// Box that fluid must stay in: the tank inside its wall rows (beyond them it has leaked).
    pub fn domain(&self) -> ([f64; 2], [f64; 2]) {
        let o = self.offset();
        let top = if self.top_wall { self.height + o } else { self.height + 100.0 * self.s };
        ([-o, -o], [self.width + o, top])
    }
}

/// Hydrostatic pressure ρ0·g·(level − y) at every particle under a free surface at
/// `level(x)` (None where there is no fluid above), zero elsewhere.
pub fn set_hydrostatic_pressure(p: &mut Particles, rho0: f64, g: f64, level: impl Fn(f64) -> Option<f64>) {
    for i in 0..p.len() {
        let [x, y] = p.pos[i];
        p.p[i] = match level(x) {
            Some(l) if y < l => rho0 * g * (l - y),
            _ => 0.0,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_tank_has_no_duplicate_particles_and_unit_normals() {
        let tank = Tank {
            width: 1.0,
            height: 0.5,
            top_wall: true,
            s: 0.05,
            dummy_layers: 2,
            wall_offset: WallOffset::OnWall,
        };
        let blocks = [FluidBlock { origin: [0.0, 0.0], nx: 20, ny: 5 }];
        let (p, layout) = tank.build(&blocks, 1000.0);
        assert_eq!(layout.fluid, 100);
        assert_eq!(p.count(Kind::Fluid), 100);
        // walls: bottom 21 + sides 2·10 + top 19
        assert_eq!(p.count(Kind::Wall), 21 + 20 + 19);
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = (p.pos[i][0] - p.pos[j][0]).hypot(p.pos[i][1] - p.pos[j][1]);
                assert!(d > 0.5 * tank.s, "particles {i} and {j} coincide at {:?}", p.pos[i]);
            }
            if p.kind[i] == Kind::Wall {
                let n = p.normal[i];
                assert!((n[0].hypot(n[1]) - 1.0).abs() < 1e-12);
            }
        }
        assert_eq!(layout.left_wall.len(), 11);
        assert!(layout.left_wall.windows(2).all(|w| p.pos[w[0]][1] < p.pos[w[1]][1]));
        assert_eq!(layout.top_wall.len(), 21);
        // the lattice offset gives one more wall particle per wall and the same fluid
        let lat = Tank { wall_offset: WallOffset::Lattice, ..tank };
        let (q, l2) = lat.build(&blocks, 1000.0);
        assert_eq!(q.count(Kind::Wall), 22 + 22 + 20);
        assert_eq!(l2.left_wall.len(), 12);
        assert!((q.pos[l2.bottom_wall[0]][0] + 0.025).abs() < 1e-12);
    }
}
