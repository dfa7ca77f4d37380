//! Free-surface particle identification after Zheng, Duan & Ma (2012) (docs/method.md §9, §15 Q2).
//!
//! Candidates (free-surface particles of the previous one or two steps and their neighbours) are tested
//! in order (a)–(e) with the density ratio ρ*/ρ0, the count NumA of previously flagged neighbours and the
//! counts NumB (quadrants) and NumC (90° sectors) of occupied directions; neighbours are all kinds within
//! 2h. Angles are measured from +x, counter-clockwise; partitions are half-open. Allocation-free.

use crate::core::neighbours::NeighbourList;
use crate::core::particles::Kind;
use rayon::prelude::*;

/// How free-surface flags are obtained (`fs.mode`, method.md §11.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FsMode {
    /// Tests (a)–(e) of Zheng, Duan & Ma (2012) on the candidates (default).
    Zheng2012,
    /// Every fluid particle with ρ*/ρ0 ≤ `rho_threshold` (the Fig. 5 baseline).
    DensityOnly,
    /// Nothing is re-detected: the flags of the previous step are kept (non-breaking cases).
    Static,
}

/// Which neighbour kinds fill the quadrants (NumB) and sectors (NumC) (method.md §9, §15 Q2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FsDirectionKinds {
    /// Fluid, wall and dummy particles for both counts [C, default]: no false detections along walls.
    All,
    /// The paper's wording: all particles for NumB, fluid particles only for NumC.
    FluidOnlySectors,
    /// Fluid particles only for both counts.
    FluidOnly,
}

/// Free-surface detection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsParams {
    /// Detection method.
    pub mode: FsMode,
    /// Threshold on ρ*/ρ0 (dimensionless), 0.90 [P]; "low density" means ρ*/ρ0 ≤ threshold.
    pub rho_threshold: f64,
    /// Steps of flag history that make a particle (and its neighbours) a candidate: 1 or 2 [P: 2].
    pub candidate_history_steps: usize,
    /// Neighbour kinds counted in NumB and NumC.
    pub direction_kinds: FsDirectionKinds,
    /// Under [`FsMode::Zheng2012`], a fluid particle with ρ*/ρ0 at or below this is flagged whatever the
    /// tests say, candidate or not: a void opening inside the fluid, where no particle was on the surface
    /// in the last steps. 0 (default) is off [C, not in the paper].
    pub rho_floor: f64,
}

impl Default for FsParams {
    fn default() -> Self {
        Self {
            mode: FsMode::Zheng2012,
            rho_threshold: 0.90,
            candidate_history_steps: 2,
            direction_kinds: FsDirectionKinds::All,
            rho_floor: 0.0,
        }
    }
}

/// The test of §9 that flagged a particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FsTest {
    /// (a) no inner fluid particle in the domain besides I: isolated particles and droplets.
    Isolated = 0,
    /// (b) ρ*/ρ0 ≤ threshold and NumA ≥ 1: thin layer next to the existing surface.
    LowDensityNextToSurface = 1,
    /// (c) ρ*/ρ0 > threshold, NumA ≥ 1 and NumB < 4: a quadrant is empty (surface near 45°, corners).
    EmptyQuadrant = 2,
    /// (d) ρ*/ρ0 > threshold, NumA ≥ 1 and NumC < 4: a sector is empty (flat surface, trough).
    EmptySector = 3,
    /// (e) ρ*/ρ0 ≤ threshold, NumB ≤ 2 and NumC ≤ 2: newly exposed thin jets.
    NewJet = 4,
}

/// What one detection call did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FsCounts {
    /// Fluid particles that were candidates (Zheng2012 only; otherwise 0).
    pub candidates: usize,
    /// Fluid particles flagged as free surface.
    pub flagged: usize,
    /// Flagged particles per test (a)–(e), indexed by `FsTest as usize` (Zheng2012 only).
    pub by_test: [usize; 5],
}

impl FsCounts {
    fn add(mut self, o: Self) -> Self {
        self.candidates += o.candidates;
        self.flagged += o.flagged;
        for k in 0..5 {
            self.by_test[k] += o.by_test[k];
        }
        self
    }
}

/// The particle data one detection reads; every slice is indexed by particle, length n.
#[derive(Debug, Clone, Copy)]
pub struct FsInput<'a> {
    /// Positions (m), normally the predicted r*.
    pub pos: &'a [[f64; 2]],
    /// Particle kinds.
    pub kind: &'a [Kind],
    /// Density ratio ρ*_i/ρ0 by kernel summation over all kinds (dimensionless).
    pub rho_ratio: &'a [f64],
    /// Neighbours within the kernel support 2h, all kinds, excluding the particle itself.
    pub neighbours: &'a NeighbourList,
    /// Flags of the previous step (n − 1).
    pub previous: &'a [bool],
    /// Flags of the step before (n − 2); used when `candidate_history_steps` = 2.
    pub before_previous: &'a [bool],
    /// Which wall and dummy particles fill their direction in NumB and NumC (`None`: all of them, as
    /// [`FsDirectionKinds`] says). The caller marks the walls that stand for the fluid's container
    /// below the surface; a wall above the water (air, as far as the surface is concerned) is left out.
    pub walls_fill: Option<&'a [bool]>,
}

/// Relative tolerance under which a direction is taken to lie exactly on a partition boundary
/// (|component| ≤ 1e−9·(|dx| + |dy|), i.e. within ~1e−9 rad): lattice neighbours at nominal 0°, ±45°,
/// 90° … are then classified by the half-open rule, not by round-off in r_j − r_i.
pub const DIRECTION_SNAP_RTOL: f64 = 1e-9;

/// Quadrant of (x, y) with half-open angular intervals [0°, 90°), [90°, 180°), [180°, 270°),
/// [270°, 360°) → 0, 1, 2, 3; `None` for the zero vector.
#[inline]
fn quadrant(x: f64, y: f64) -> Option<usize> {
    if x > 0.0 && y >= 0.0 {
        Some(0)
    } else if x <= 0.0 && y > 0.0 {
        Some(1)
    } else if x < 0.0 && y <= 0.0 {
        Some(2)
    } else if x >= 0.0 && y < 0.0 {
        Some(3)
    } else {
        None
    }
}

#[inline]
fn snap(v: f64, scale: f64) -> f64 {
    if v.abs() <= DIRECTION_SNAP_RTOL * scale {
        0.0
    } else {
        v
    }
}

/// Bit masks of the occupied quadrants Q1–Q4 (bit m−1) and sectors S1 = [−45°, 45°), S2 = [45°, 135°),
/// S3 = [135°, 225°), S4 = [225°, 315°) (bit k−1) for the direction (dx, dy); (0, 0) for coincident points.
#[inline]
fn direction_bits(dx: f64, dy: f64) -> (u8, u8) {
    let scale = dx.abs() + dy.abs();
    if scale == 0.0 {
        return (0, 0);
    }
    let q = quadrant(snap(dx, scale), snap(dy, scale)).map_or(0, |m| 1u8 << m);
    // rotate by +45°: θ ∈ [−45°, 45°) ↦ [0°, 90°); the 1/√2 factor does not change the signs
    let s = quadrant(snap(dx - dy, scale), snap(dx + dy, scale)).map_or(0, |m| 1u8 << m);
    (q, s)
}

/// The counts of §9 for particle `i`, with whether it is a candidate. A particle that is not a candidate
/// passes no test whatever its counts, so they are left at 0 for it (most particles: the scan of
/// directions is the costly part).
struct Census {
    candidate: bool,
    /// A fluid neighbour that was not free surface at the previous step.
    inner_fluid_neighbour: bool,
    num_a: usize,
    num_b: u32,
    num_c: u32,
}

#[inline]
fn census(params: &FsParams, inp: &FsInput, i: usize) -> Census {
    let two = params.candidate_history_steps >= 2;
    let hist = |j: usize| inp.previous[j] || (two && inp.before_previous[j]);
    let candidate = hist(i) || inp.neighbours.of(i).iter().any(|&j| hist(j as usize));
    let mut c = Census { candidate, inner_fluid_neighbour: false, num_a: 0, num_b: 0, num_c: 0 };
    if !candidate {
        return c;
    }
    let (mut qb, mut sb) = (0u8, 0u8);
    let pi = inp.pos[i];
    let (b_fluid_only, c_fluid_only) = match params.direction_kinds {
        FsDirectionKinds::All => (false, false),
        FsDirectionKinds::FluidOnlySectors => (false, true),
        FsDirectionKinds::FluidOnly => (true, true),
    };
    for &j in inp.neighbours.of(i) {
        let j = j as usize;
        c.num_a += inp.previous[j] as usize;
        c.inner_fluid_neighbour |= inp.kind[j] == Kind::Fluid && !inp.previous[j];
        let (q, s) = direction_bits(inp.pos[j][0] - pi[0], inp.pos[j][1] - pi[1]);
        let fluid = inp.kind[j] == Kind::Fluid;
        let fills = fluid || inp.walls_fill.is_none_or(|m| m[j]);
        if fluid || (!b_fluid_only && fills) {
            qb |= q;
        }
        if fluid || (!c_fluid_only && fills) {
            sb |= s;
        }
    }
    c.num_b = qb.count_ones();
    c.num_c = sb.count_ones();
    c
}

/// The test (a)–(e) that flags fluid particle `i` under [`FsMode::Zheng2012`], or `None` when `i` is
/// not a candidate or passes no test (inner). Tests, with ρ̃ = ρ*/ρ0, low = (ρ̃ ≤ threshold):
/// (a) no fluid neighbour that was inner at the previous step; (b) low ∧ NumA ≥ 1;
/// (c) ¬low ∧ NumA ≥ 1 ∧ NumB < 4; (d) ¬low ∧ NumA ≥ 1 ∧ NumC < 4; (e) low ∧ NumB ≤ 2 ∧ NumC ≤ 2.
/// NumA counts neighbours flagged at the previous step (not `i` itself).
pub fn zheng2012_test(params: &FsParams, input: &FsInput, i: usize) -> Option<FsTest> {
    if input.kind[i] != Kind::Fluid {
        return None;
    }
    test_of_census(params, input, i, &census(params, input, i))
}

/// [`zheng2012_test`] from the census of fluid particle `i`.
fn test_of_census(params: &FsParams, input: &FsInput, i: usize, c: &Census) -> Option<FsTest> {
    if !c.candidate {
        return None;
    }
    let low = input.rho_ratio[i] <= params.rho_threshold;
    let near_surface = c.num_a >= 1;
    if !c.inner_fluid_neighbour {
        Some(FsTest::Isolated)
    } else if low && near_surface {
        Some(FsTest::LowDensityNextToSurface)
    } else if !low && near_surface && c.num_b < 4 {
        Some(FsTest::EmptyQuadrant)
    } else if !low && near_surface && c.num_c < 4 {
        Some(FsTest::EmptySector)
    } else if low && c.num_b <= 2 && c.num_c <= 2 {
        Some(FsTest::NewJet)
    } else {
        None
    }
}

/// Flag the free-surface fluid particles into `out` (length n; wall and dummy entries set false).
///
/// [`FsMode::Zheng2012`]: [`zheng2012_test`] on every fluid particle; [`FsMode::DensityOnly`]:
/// ρ*/ρ0 ≤ threshold; [`FsMode::Static`]: `out` = `previous`. Each particle reads only the inputs, so the
/// result is identical with `parallel` (rayon, the caller's pool) or without. Allocates nothing.
pub fn detect_free_surface(params: &FsParams, input: &FsInput, out: &mut [bool], parallel: bool) -> FsCounts {
    let n = input.pos.len();
    assert!(
        input.kind.len() == n
            && input.rho_ratio.len() == n
            && input.previous.len() == n
            && input.before_previous.len() == n
            && input.neighbours.len() == n
            && out.len() == n,
        "free-surface inputs differ in length"
    );
    assert!(
        (1..=2).contains(&params.candidate_history_steps),
        "candidate_history_steps must be 1 or 2, got {}",
        params.candidate_history_steps
    );
    let one = |i: usize, o: &mut bool| -> FsCounts {
        let mut c = FsCounts::default();
        *o = false;
        if input.kind[i] != Kind::Fluid {
            return c;
        }
        match params.mode {
            FsMode::Zheng2012 => {
                let cen = census(params, input, i);
                if let Some(t) = test_of_census(params, input, i, &cen) {
                    c.by_test[t as usize] = 1;
                    *o = true;
                }
                c.candidates = cen.candidate as usize;
                if !*o && input.rho_ratio[i] <= params.rho_floor {
                    *o = true;
                }
            }
            FsMode::DensityOnly => *o = input.rho_ratio[i] <= params.rho_threshold,
            FsMode::Static => *o = input.previous[i],
        }
        c.flagged = *o as usize;
        c
    };
    if parallel {
        out.par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .map(|(i, o)| one(i, o))
            .reduce(FsCounts::default, FsCounts::add)
    } else {
        out.iter_mut().enumerate().fold(FsCounts::default(), |acc, (i, o)| acc.add(one(i, o)))
    }
}

/// Whether fluid particle `i` has fewer than `min` neighbours that its pressure row reads: fluid and wall
/// particles with `read[j]` (the walls `surface_walls: absent` leaves out of every row do not count, nor do
/// dummies). Such a particle (a splash, a filament, a particle beside a roof that no row reads) is made a
/// free-surface particle: its row would be empty or degenerate.
pub fn too_few_read_neighbours(
    i: usize,
    kind: &[Kind],
    read: &[bool],
    nbrs: &NeighbourList,
    min: usize,
) -> bool {
    let mut count = 0;
    for &j in nbrs.of(i) {
        let j = j as usize;
        if kind[j] != Kind::Dummy && read[j] {
            count += 1;
            if count >= min {
                return false;
            }
        }
    }
    true
}

/// Initial flags from a geometric rule: `out[i]` = fluid ∧ `is_surface(i, pos[i])`.
pub fn initial_flags_from_rule(
    pos: &[[f64; 2]],
    kind: &[Kind],
    is_surface: impl Fn(usize, [f64; 2]) -> bool,
    out: &mut [bool],
) {
    assert!(pos.len() == kind.len() && out.len() == pos.len(), "initial-flag inputs differ in length");
    for (i, o) in out.iter_mut().enumerate() {
        *o = kind[i] == Kind::Fluid && is_surface(i, pos[i]);
    }
}

/// Initial flags from a list of particle indices (non-fluid entries of the list are ignored).
pub fn initial_flags_from_list(kind: &[Kind], surface: &[usize], out: &mut [bool]) {
    assert_eq!(out.len(), kind.len(), "initial-flag inputs differ in length");
    out.iter_mut().for_each(|o| *o = false);
    for &i in surface {
        out[i] = kind[i] == Kind::Fluid;
    }
}

/// The two previous steps' flags, rotated without allocating.
#[derive(Debug, Clone, Default)]
pub struct FsHistory {
    /// Flags at step n − 1.
    pub previous: Vec<bool>,
    /// Flags at step n − 2.
    pub before_previous: Vec<bool>,
}

impl FsHistory {
    /// History that starts from the initial flags in both slots.
    pub fn new(initial: &[bool]) -> Self {
        Self { previous: initial.to_vec(), before_previous: initial.to_vec() }
    }

    /// Make `current` the previous step's flags; `current` receives the discarded n − 2 buffer.
    pub fn advance(&mut self, current: &mut Vec<bool>) {
        std::mem::swap(&mut self.before_previous, &mut self.previous);
        std::mem::swap(&mut self.previous, current);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::kernel::CubicSpline;
    use crate::core::neighbours::CellGrid;
    use crate::core::rng::SplitMix64;

    /// A particle set with neighbours (2h) and ρ*/ρ0 = Σ_j s² W_ij (self included, m = ρ0 s²).
    struct Scene {
        pos: Vec<[f64; 2]>,
        kind: Vec<Kind>,
        rho_ratio: Vec<f64>,
        nl: NeighbourList,
        walls_fill: Option<Vec<bool>>,
    }

    impl Scene {
        fn new(pos: Vec<[f64; 2]>, kind: Vec<Kind>, s: f64) -> Self {
            let k = CubicSpline::from_spacing(s, 1.8);
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in &pos {
                for a in 0..2 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
            let mut grid = CellGrid::new(lo, hi, k.support());
            let mut nl = NeighbourList::default();
            grid.build(&pos, k.support(), &mut nl);
            let rho_ratio = (0..pos.len())
                .map(|i| {
                    let own = k.w(0.0);
                    let others: f64 = nl
                        .of(i)
                        .iter()
                        .map(|&j| {
                            let (dx, dy) = (pos[i][0] - pos[j as usize][0], pos[i][1] - pos[j as usize][1]);
                            k.w((dx * dx + dy * dy).sqrt())
                        })
                        .sum();
                    s * s * (own + others)
                })
                .collect();
            Self { pos, kind, rho_ratio, nl, walls_fill: None }
        }

        fn input<'a>(&'a self, h: &'a FsHistory) -> FsInput<'a> {
            FsInput {
                pos: &self.pos,
                kind: &self.kind,
                rho_ratio: &self.rho_ratio,
                neighbours: &self.nl,
                previous: &h.previous,
                before_previous: &h.before_previous,
                walls_fill: self.walls_fill.as_deref(),
            }
        }

        /// Run `steps` detections from `initial`, checking serial = parallel; returns the last flags
        /// and counts.
        fn iterate(&self, params: &FsParams, initial: &[bool], steps: usize) -> (Vec<bool>, FsCounts) {
            let mut hist = FsHistory::new(initial);
            let mut cur = vec![false; self.pos.len()];
            let mut par = vec![false; self.pos.len()];
            let mut counts = FsCounts::default();
            for _ in 0..steps {
                counts = detect_free_surface(params, &self.input(&hist), &mut cur, false);
                let pc = detect_free_surface(params, &self.input(&hist), &mut par, true);
                assert_eq!((&cur, counts), (&par, pc), "parallel detection differs");
                hist.advance(&mut cur);
            }
            (hist.previous, counts)
        }
    }

    /// Still tank: nx × ny fluid particles cell-centred in [0, nx s] × [0, ny s]; one wall row on the
    /// bottom and side walls (up to (ny + wall_rows_above)·s), two dummy rows outside. Returns the
    /// scene and, per particle, the fluid (column, row) or None.
    fn still_tank(
        nx: usize,
        ny: usize,
        s: f64,
        wall_rows_above: i64,
        jitter: Option<(u64, f64)>,
    ) -> (Scene, Vec<Option<(usize, usize)>>) {
        let mut pos = Vec::new();
        let mut kind = Vec::new();
        let mut cell = Vec::new();
        let mut rng = jitter.map(|(seed, _)| SplitMix64::new(seed));
        for j in 0..ny {
            for i in 0..nx {
                let mut p = [(i as f64 + 0.5) * s, (j as f64 + 0.5) * s];
                if let (Some(r), Some((_, amp))) = (rng.as_mut(), jitter) {
                    p[0] += amp * s * (r.next_f64() - 0.5);
                    p[1] += amp * s * (r.next_f64() - 0.5);
                }
                pos.push(p);
                kind.push(Kind::Fluid);
                cell.push(Some((i, j)));
            }
        }
        let top = ny as i64 + wall_rows_above;
        for j in -2..=top {
            for i in -2..=(nx as i64 + 2) {
                let inside = i > 0 && i < nx as i64 && j > 0;
                if inside {
                    continue;
                }
                let on_wall =
                    (j == 0 && (0..=nx as i64).contains(&i)) || (j > 0 && (i == 0 || i == nx as i64));
                pos.push([i as f64 * s, j as f64 * s]);
                kind.push(if on_wall { Kind::Wall } else { Kind::Dummy });
                cell.push(None);
            }
        }
        (Scene::new(pos, kind, s), cell)
    }

    fn rows_flagged(flags: &[bool], cell: &[Option<(usize, usize)>], ny: usize) -> Vec<usize> {
        let mut per_row = vec![0; ny];
        for (f, c) in flags.iter().zip(cell) {
            if let (true, Some((_, j))) = (*f, c) {
                per_row[*j] += 1;
            }
        }
        per_row
    }

    #[test]
    fn direction_partitions_are_half_open() {
        // quadrant boundaries 0°, 90°, 180°, 270° belong to the quadrant they open
        assert_eq!(direction_bits(1.0, 0.0).0, 0b0001);
        assert_eq!(direction_bits(0.0, 1.0).0, 0b0010);
        assert_eq!(direction_bits(-1.0, 0.0).0, 0b0100);
        assert_eq!(direction_bits(0.0, -1.0).0, 0b1000);
        // sector boundaries −45°, 45°, 135°, 225°: S1 = [−45°, 45°) …
        assert_eq!(direction_bits(1.0, -1.0).1, 0b0001);
        assert_eq!(direction_bits(1.0, 1.0).1, 0b0010);
        assert_eq!(direction_bits(-1.0, 1.0).1, 0b0100);
        assert_eq!(direction_bits(-1.0, -1.0).1, 0b1000);
        // round-off on a nominal diagonal is snapped onto the boundary
        let s = 0.0125;
        let (dx, dy) = ((3.0 + 0.5) * s - (2.0 + 0.5) * s, (7.0 + 0.5) * s - (6.0 + 0.5) * s);
        assert_eq!(direction_bits(dx, dy).1, 0b0010);
        assert_eq!(direction_bits(0.0, 0.0), (0, 0));
    }

    /// Flags of the top `depth` fluid rows as strings, top row first ('#' flagged).
    fn picture(
        flags: &[bool],
        cell: &[Option<(usize, usize)>],
        nx: usize,
        ny: usize,
        depth: usize,
    ) -> Vec<String> {
        let mut rows = vec![vec!['.'; nx]; depth];
        for (f, c) in flags.iter().zip(cell) {
            if let (true, Some((i, j))) = (*f, c) {
                if ny - 1 - j < depth {
                    rows[ny - 1 - j][*i] = '#';
                }
            }
        }
        rows.into_iter().map(|r| r.into_iter().collect()).collect()
    }

    fn top_row_flags(scene: &Scene, cell: &[Option<(usize, usize)>], ny: usize) -> Vec<bool> {
        let mut init = vec![false; scene.pos.len()];
        initial_flags_from_rule(
            &scene.pos,
            &scene.kind,
            |i, _| cell[i].is_some_and(|(_, j)| j == ny - 1),
            &mut init,
        );
        init
    }

    #[test]
    fn still_tank_density_profile_and_density_only_flags() {
        let (nx, ny, s) = (20, 12, 0.05);
        let (scene, cell) = still_tank(nx, ny, s, 4, None);
        let ratio_at =
            |i: usize, j: usize| scene.rho_ratio[cell.iter().position(|c| *c == Some((i, j))).unwrap()];
        let profile: Vec<f64> = (0..4).map(|d| ratio_at(nx / 2, ny - 1 - d)).collect();
        eprintln!(
            "still tank ρ*/ρ0, centre column from the top: {profile:.4?}; top corner {:.4}; mid-depth {:.5}",
            ratio_at(0, ny - 1),
            ratio_at(nx / 2, ny / 2)
        );
        // full lattice at h = 1.8s: Σ s²W = 1 to < 1e-3 (measured 1.0008)
        assert!((ratio_at(nx / 2, ny / 2) - 1.0).abs() < 1e-3);
        // only the top row lies below 0.9: the second row sees 2.6 of the 3.6 s support (measured 0.938)
        assert!(profile[0] < 0.9 && profile[1] > 0.9);
        let init = top_row_flags(&scene, &cell, ny);
        let dens = FsParams { mode: FsMode::DensityOnly, ..FsParams::default() };
        let (flags, counts) = scene.iterate(&dens, &init, 1);
        let pic = picture(&flags, &cell, nx, ny, 3);
        eprintln!("density_only: {} flagged\n  {}", counts.flagged, pic.join("\n  "));
        // the two top corners have the side wall and its dummies in their support: ρ*/ρ0 = 0.975 > 0.9
        assert_eq!(pic, vec![format!(".{}.", "#".repeat(nx - 2)), ".".repeat(nx), ".".repeat(nx)]);
        assert_eq!(counts.flagged, nx - 2);
    }

    #[test]
    fn still_tank_zheng2012_keeps_the_top_row_when_walls_end_at_the_surface() {
        let (nx, ny, s) = (20, 12, 0.05);
        let (scene, cell) = still_tank(nx, ny, s, 0, None);
        let init = top_row_flags(&scene, &cell, ny);
        let (flags, counts) = scene.iterate(&FsParams::default(), &init, 10);
        eprintln!("zheng2012, walls end at the surface, after 10 detections: {counts:?}");
        assert_eq!(flags, init, "zheng2012 must keep exactly the top row");
        assert_eq!(counts.by_test[FsTest::LowDensityNextToSurface as usize], nx);
        let stat = FsParams { mode: FsMode::Static, ..FsParams::default() };
        assert_eq!(scene.iterate(&stat, &init, 3).0, init);
    }

    #[test]
    fn still_tank_zheng2012_with_walls_above_the_surface_loses_the_left_top_corner() {
        // Walls 4 s above the surface (the benchmark tanks are taller than the water): the top particle
        // next to a wall has ρ*/ρ0 = 0.975 (wall + dummies in its support), and wall particles above it
        // occupy every quadrant and sector, so no test holds. The right corner is still caught by (c) only
        // because the quadrant [90°, 180°) is empty there under the half-open convention (its same-row
        // neighbours sit at exactly 180°). A limitation of the reconstructed rules, pinned here.
        let (nx, ny, s) = (20, 12, 0.05);
        let (scene, cell) = still_tank(nx, ny, s, 4, None);
        let init = top_row_flags(&scene, &cell, ny);
        let (flags, counts) = scene.iterate(&FsParams::default(), &init, 10);
        let pic = picture(&flags, &cell, nx, ny, 3);
        eprintln!("zheng2012, walls 4 s above the surface: {counts:?}\n  {}", pic.join("\n  "));
        assert_eq!(pic, vec![format!(".{}", "#".repeat(nx - 1)), ".".repeat(nx), ".".repeat(nx)]);
        assert_eq!(counts.by_test, [0, nx - 2, 1, 0, 0]);

        // Counting only fluid particles in the sectors (the paper's wording) or in both counts flags the
        // corner, but then every wall-adjacent particle near the surface has an empty sector towards the
        // wall and the flags creep down the side walls one row per step: why `All` is the default.
        for kinds in [FsDirectionKinds::FluidOnlySectors, FsDirectionKinds::FluidOnly] {
            let p = FsParams { direction_kinds: kinds, ..FsParams::default() };
            let (flags, counts) = scene.iterate(&p, &init, 10);
            let pic = picture(&flags, &cell, nx, ny, 5);
            eprintln!("{kinds:?}: {counts:?}\n  {}", pic.join("\n  "));
            assert_eq!(pic[0], "#".repeat(nx));
            assert!(pic[1..].iter().all(|r| r == &format!("#{}#", ".".repeat(nx - 2))), "{kinds:?}");
        }
    }

    #[test]
    fn walls_above_the_water_left_out_of_the_census_keep_both_top_corners() {
        // The same tank, with the walls and dummies that have no fluid higher than themselves (the wall
        // above the water, y ≥ d) marked as not filling their direction, as the projection methods do under
        // `fs_wall_directions: neumann` with `wall_surface: above_fluid`: the top particle next to each
        // wall then has an empty upward sector and (d) flags it; the walls below the surface still fill
        // the sideways sectors, so nothing creeps down the walls. Also with the fluid lowered by
        // 1e-6 s, as at the predicted positions r*, where the wall at y = d leaves the exact 135°.
        let (nx, ny, s) = (20, 12, 0.05);
        for drop in [0.0, 1e-6 * s] {
            let (mut scene, cell) = still_tank(nx, ny, s, 4, None);
            let top_fluid = (ny as f64 - 0.5) * s;
            let mask = (0..scene.pos.len())
                .map(|i| scene.kind[i] == Kind::Fluid || scene.pos[i][1] < top_fluid)
                .collect();
            for (p, c) in scene.pos.iter_mut().zip(&cell) {
                if c.is_some() {
                    p[1] -= drop;
                }
            }
            let init = top_row_flags(&scene, &cell, ny);
            let (flags, _) = scene.iterate(&FsParams::default(), &init, 10);
            assert_eq!(
                picture(&flags, &cell, nx, ny, 3)[0],
                ".".to_string() + &"#".repeat(nx - 1),
                "no mask"
            );
            scene.walls_fill = Some(mask);
            let (flags, counts) = scene.iterate(&FsParams::default(), &init, 10);
            let pic = picture(&flags, &cell, nx, ny, 4);
            eprintln!(
                "walls above the water left out, fluid lowered {drop:e}: {counts:?}\n  {}",
                pic.join("\n  ")
            );
            assert_eq!(pic, vec!["#".repeat(nx), ".".repeat(nx), ".".repeat(nx), ".".repeat(nx)]);
        }
    }

    #[test]
    fn flat_surface_is_held_by_the_direction_tests_alone() {
        // With the threshold below every surface density (0.5 < 0.69), (b) and (e) cannot fire: the flat
        // surface must be kept by (c)/(d) (an empty quadrant or the empty upward sector).
        let (nx, ny, s) = (20, 12, 0.05);
        let (scene, cell) = still_tank(nx, ny, s, 0, None);
        let init = top_row_flags(&scene, &cell, ny);
        let p = FsParams { rho_threshold: 0.5, ..FsParams::default() };
        let (flags, counts) = scene.iterate(&p, &init, 10);
        eprintln!("threshold 0.5: {counts:?}");
        assert_eq!(flags, init);
        assert_eq!(
            counts.by_test[FsTest::EmptyQuadrant as usize] + counts.by_test[FsTest::EmptySector as usize],
            nx
        );
    }

    #[test]
    fn middle_of_the_fluid_is_never_flagged_even_when_disordered() {
        let (nx, ny) = (20, 12);
        for &jitter in &[None, Some((5u64, 0.2))] {
            let (scene, cell) = still_tank(nx, ny, 0.05, 4, jitter);
            let mid = cell.iter().position(|c| *c == Some((nx / 2, ny / 2))).unwrap();
            let mut init = vec![false; scene.pos.len()];
            initial_flags_from_rule(
                &scene.pos,
                &scene.kind,
                |i, _| cell[i].is_some_and(|(_, j)| j == ny - 1),
                &mut init,
            );
            for mode in [FsMode::Zheng2012, FsMode::DensityOnly] {
                let params = FsParams { mode, ..FsParams::default() };
                let mut hist = FsHistory::new(&init);
                let mut cur = vec![false; scene.pos.len()];
                let mut deepest_flag = ny;
                for _ in 0..10 {
                    detect_free_surface(&params, &scene.input(&hist), &mut cur, true);
                    assert!(!cur[mid], "{mode:?}, jitter {jitter:?}: mid-depth particle flagged");
                    for (f, c) in cur.iter().zip(&cell) {
                        if let (true, Some((_, j))) = (*f, c) {
                            deepest_flag = deepest_flag.min(*j);
                        }
                    }
                    hist.advance(&mut cur);
                }
                let rows = rows_flagged(&hist.previous, &cell, ny);
                eprintln!(
                    "{mode:?}, jitter {jitter:?}: per row {rows:?}, deepest flagged row {deepest_flag}"
                );
                // no particle deeper than the support (3.6 s ⇒ rows ≥ ny − 4) may be flagged
                assert!(deepest_flag >= ny - 4, "{mode:?}: row {deepest_flag} flagged");
            }
        }
    }

    /// A void at mid depth (a 4 × 4 block of the still tank taken out): its rim is no candidate, since no
    /// particle near it was on the surface, so the tests of §9 never flag it. With `rho_floor` every
    /// fluid particle at or below the floor is flagged, and nothing else below the top rows.
    #[test]
    fn a_void_inside_the_fluid_is_flagged_only_with_the_density_floor() {
        let (nx, ny, s) = (20, 12, 0.05);
        let (full, cell) = still_tank(nx, ny, s, 4, None);
        let hole =
            |c: &Option<(usize, usize)>| c.is_some_and(|(i, j)| (8..12).contains(&i) && (3..7).contains(&j));
        let keep: Vec<usize> = (0..full.pos.len()).filter(|&k| !hole(&cell[k])).collect();
        let scene = Scene::new(
            keep.iter().map(|&k| full.pos[k]).collect(),
            keep.iter().map(|&k| full.kind[k]).collect(),
            s,
        );
        let cell: Vec<_> = keep.iter().map(|&k| cell[k]).collect();
        let init = top_row_flags(&scene, &cell, ny);
        let deep = |i: usize| cell[i].is_some_and(|(_, j)| j < ny - 4);
        let rim_min = (0..scene.pos.len())
            .filter(|&i| deep(i))
            .map(|i| scene.rho_ratio[i])
            .fold(f64::INFINITY, f64::min);
        let floor = 0.85;
        let below: Vec<usize> =
            (0..scene.pos.len()).filter(|&i| deep(i) && scene.rho_ratio[i] <= floor).collect();
        eprintln!(
            "void rim: smallest ρ*/ρ0 {rim_min:.3}, {} deep particles at or below {floor}",
            below.len()
        );
        assert!(!below.is_empty(), "the void lowers no density below {floor}");
        let (plain, _) = scene.iterate(&FsParams::default(), &init, 5);
        assert!((0..scene.pos.len()).all(|i| !(deep(i) && plain[i])), "the tests alone flagged the void");
        let params = FsParams { rho_floor: floor, ..FsParams::default() };
        let (with_floor, _) = scene.iterate(&params, &init, 5);
        let flagged: Vec<usize> = (0..scene.pos.len()).filter(|&i| deep(i) && with_floor[i]).collect();
        assert_eq!(flagged, below, "flagged deep particles are not exactly those at or below the floor");
    }

    fn droplet() -> Scene {
        // three particles at spacing s (an L), far from anything else
        let s = 0.05;
        let pos = vec![[0.0, 0.0], [s, 0.0], [s, s]];
        Scene::new(pos, vec![Kind::Fluid; 3], s)
    }

    #[test]
    fn isolated_droplet_is_flagged() {
        let d = droplet();
        eprintln!("droplet ρ*/ρ0: {:.3?}", d.rho_ratio);
        let p = FsParams::default();
        // flagged at the previous step (a droplet leaving the surface): test (a)
        let hist = FsHistory::new(&[true; 3]);
        let mut out = vec![false; 3];
        let c = detect_free_surface(&p, &d.input(&hist), &mut out, false);
        assert_eq!(out, vec![true; 3]);
        assert_eq!(c.by_test[FsTest::Isolated as usize], 3);
        // only one member flagged two steps ago: the others are its neighbours (candidates) and pass
        // (e) (low density, NumB ≤ 2, NumC ≤ 2) or (a)
        let hist = FsHistory { previous: vec![false; 3], before_previous: vec![true, false, false] };
        let c = detect_free_surface(&p, &d.input(&hist), &mut out, false);
        eprintln!("droplet from a two-step-old flag: {c:?}");
        assert_eq!(out, vec![true; 3]);
        // with one step of history the same droplet is not a candidate: nothing is flagged
        let p1 = FsParams { candidate_history_steps: 1, ..p };
        let c = detect_free_surface(&p1, &d.input(&hist), &mut out, false);
        assert_eq!((out, c.candidates), (vec![false; 3], 0));
    }

    #[test]
    fn neighbours_no_row_reads_do_not_keep_a_particle_inside() {
        // a fluid particle half a spacing under a roof of 7 wall particles, with 2 fluid neighbours (all
        // within the 3.6 s of the list)
        let s = 0.05;
        let mut pos = vec![[0.0, 0.0], [-s, 0.0], [s, 0.0]];
        let mut kind = vec![Kind::Fluid; 3];
        for k in -3..=3 {
            pos.push([k as f64 * s, 0.5 * s]);
            kind.push(Kind::Wall);
        }
        pos.push([0.0, 1.5 * s]);
        kind.push(Kind::Dummy);
        let mut grid = CellGrid::new([-1.0, -1.0], [1.0, 1.0], 3.6 * s);
        let mut nbrs = NeighbourList::default();
        grid.build(&pos, 3.6 * s, &mut nbrs);
        let n = pos.len();
        assert_eq!(nbrs.of(0).len(), n - 1, "every particle is a neighbour of particle 0");
        // every wall read: 2 fluid + 7 walls (the dummy never counts, even when marked read)
        let all = vec![true; n];
        assert!(!too_few_read_neighbours(0, &kind, &all, &nbrs, 6));
        assert!(!too_few_read_neighbours(0, &kind, &all, &nbrs, 9));
        assert!(too_few_read_neighbours(0, &kind, &all, &nbrs, 10));
        // the roof left out of the rows (`surface_walls: absent`): only the 2 fluid neighbours are read
        let fluid_only: Vec<bool> = (0..n).map(|j| kind[j] == Kind::Fluid).collect();
        assert!(too_few_read_neighbours(0, &kind, &fluid_only, &nbrs, 6));
        assert!(!too_few_read_neighbours(0, &kind, &fluid_only, &nbrs, 2));
        assert!(too_few_read_neighbours(0, &kind, &fluid_only, &nbrs, 3));
    }

    #[test]
    fn inclined_45_degree_block_keeps_its_perimeter() {
        // a 24 × 12 block of a square lattice rotated by 45°: all four faces are inclined at 45°
        let (na, nb, s) = (24usize, 12usize, 0.05);
        let (c, sn) = (std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2);
        let mut pos = Vec::new();
        let mut ring = Vec::new();
        for b in 0..nb {
            for a in 0..na {
                let (u, v) = (a as f64 * s, b as f64 * s);
                pos.push([c * u - sn * v, sn * u + c * v]);
                ring.push(a.min(na - 1 - a).min(b).min(nb - 1 - b));
            }
        }
        let scene = Scene::new(pos, vec![Kind::Fluid; na * nb], s);
        let mut init = vec![false; na * nb];
        initial_flags_from_rule(&scene.pos, &scene.kind, |i, _| ring[i] == 0, &mut init);
        let (flags, counts) = scene.iterate(&FsParams::default(), &init, 10);
        let mut per_ring = [0usize; 6];
        for (f, r) in flags.iter().zip(&ring) {
            if *f {
                per_ring[*r] += 1;
            }
        }
        eprintln!("45° block: flagged per ring (outermost first) {per_ring:?}; {counts:?}");
        let corners_of_ring1: Vec<(usize, usize)> =
            (0..na * nb).filter(|&k| flags[k] && ring[k] == 1).map(|k| (k % na, k / na)).collect();
        eprintln!("45° block: flagged ring-1 particles (a, b): {corners_of_ring1:?}");
        // every perimeter particle stays flagged; nothing beyond the support (ring ≥ 4) is flagged
        assert!(flags.iter().zip(&ring).all(|(f, r)| *r != 0 || *f), "perimeter lost");
        assert!(flags.iter().zip(&ring).all(|(f, r)| *r < 4 || !*f), "deep particle flagged");
        // the only extra flags are the four ring-1 particles diagonal to the block corners, where two
        // faces truncate the support (ρ*/ρ0 ≤ 0.9) and test (b) holds
        assert_eq!(corners_of_ring1, vec![(1, 1), (na - 2, 1), (1, nb - 2), (na - 2, nb - 2)]);
        assert_eq!(per_ring, [68, 4, 0, 0, 0, 0]);
    }
}
