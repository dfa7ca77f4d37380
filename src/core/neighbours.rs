//! Cell-linked-list neighbour search (docs/method.md §2: support 2h).
//!
//! Particles are binned into square cells of side ≥ the search radius, with the cell
//! order sorted by a counting sort, and each particle's neighbours (every other particle
//! closer than the radius) are gathered from the 3×3 block of cells around it into a
//! compressed row list (offsets + indices), in ascending cell order. The list is rebuilt
//! each step into buffers that are reused, so a rebuild allocates only when the total
//! neighbour count grows past every earlier one. Positions outside the grid are clamped
//! into the border cells, which keeps the search exact (clamping is monotone).
//! Imports std and rayon only.

use rayon::prelude::*;

/// Neighbours of every particle as compressed rows: `indices[offsets[i]..offsets[i+1]]`.
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    /// Row offsets, length n + 1.
    pub offsets: Vec<u32>,
    /// Neighbour indices, ascending by cell, each row excluding the particle itself.
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// Neighbours of particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of particles the list covers.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the list covers no particle.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of (ordered) neighbour entries: each unordered pair counts twice.
    pub fn total(&self) -> usize {
        self.indices.len()
    }
}

/// The cell grid and its scratch buffers, kept between rebuilds.
#[derive(Debug, Clone)]
pub struct CellGrid {
    origin: [f64; 2],
    cell: f64,
    /// Cells searched on each side: the cell side is radius / reach.
    reach: usize,
    nx: usize,
    ny: usize,
    /// Start of each cell's run in `sorted`, length nx·ny + 1.
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell.
    sorted: Vec<u32>,
    /// Positions in the same order as `sorted`, so candidate scans read contiguous memory.
    spos: Vec<[f64; 2]>,
    /// Cell of each particle.
    cell_of: Vec<u32>,
    counts: Vec<u32>,
    /// The processor has AVX2 (the counting scan uses it).
    avx2: bool,
    /// Parallel work: rows are filled in chunks when `threads > 1`.
    threads: usize,
}

impl CellGrid {
    /// Grid covering `[lo, hi]` with cells of side at least `radius`.
    pub fn new(lo: [f64; 2], hi: [f64; 2], radius: f64) -> Self {
        assert!(radius > 0.0, "neighbour radius must be positive");
        // cells of half the radius, searched two on each side: 25 cells of (r/2)² hold about 30 %
        // fewer candidates than 9 cells of r², and each row of 5 cells is one contiguous run
        let reach = 2;
        let cell = radius / reach as f64;
        let nx = (((hi[0] - lo[0]) / cell).floor() as usize + 1).max(1);
        let ny = (((hi[1] - lo[1]) / cell).floor() as usize + 1).max(1);
        Self {
            origin: lo,
            cell,
            reach,
            nx,
            ny,
            cell_start: vec![0; nx * ny + 1],
            sorted: Vec::new(),
            spos: Vec::new(),
            cell_of: Vec::new(),
            counts: vec![0; nx * ny],
            avx2: {
                #[cfg(target_arch = "x86_64")]
                {
                    std::is_x86_feature_detected!("avx2")
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    false
                }
            },
            threads: 1,
        }
    }

    /// Use rayon for the row fill (the caller's pool) when `threads > 1`.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Largest search radius (m): the cell side times the reach.
    pub fn max_radius(&self) -> f64 {
        self.cell * self.reach as f64
    }

    #[inline]
    fn cell_xy(&self, p: [f64; 2]) -> (usize, usize) {
        let cx = ((p[0] - self.origin[0]) / self.cell).floor();
        let cy = ((p[1] - self.origin[1]) / self.cell).floor();
        // NaN positions land in cell 0; the divergence check reports them.
        let cx = if cx.is_nan() { 0.0 } else { cx.clamp(0.0, (self.nx - 1) as f64) };
        let cy = if cy.is_nan() { 0.0 } else { cy.clamp(0.0, (self.ny - 1) as f64) };
        (cx as usize, cy as usize)
    }

    /// Particle indices sorted by cell (x fastest), from the last rebuild.
    pub fn sorted(&self) -> &[u32] {
        &self.sorted
    }

    /// Bin `pos` and fill `out` with every pair closer than `radius` (strictly).
    pub fn build(&mut self, pos: &[[f64; 2]], radius: f64, out: &mut NeighbourList) {
        assert!(radius <= self.max_radius() * (1.0 + 1e-12), "radius larger than the grid's search radius");
        let n = pos.len();
        // take the buffer out so the closure can borrow `self` (no allocation: the Vec is moved back)
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.clear();
        cell_of.extend(pos.iter().map(|&p| {
            let (cx, cy) = self.cell_xy(p);
            (cy * self.nx + cx) as u32
        }));
        self.cell_of = cell_of;
        // counting sort by cell
        self.counts.iter_mut().for_each(|c| *c = 0);
        for &c in &self.cell_of {
            self.counts[c as usize] += 1;
        }
        let mut acc = 0u32;
        for (k, c) in self.counts.iter().enumerate() {
            self.cell_start[k] = acc;
            acc += c;
        }
        self.cell_start[self.counts.len()] = acc;
        self.sorted.resize(n, 0);
        self.counts.iter_mut().for_each(|c| *c = 0);
        self.spos.resize(n, [0.0; 2]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = self.cell_start[c as usize] + self.counts[c as usize];
            self.sorted[slot as usize] = i as u32;
            self.spos[slot as usize] = pos[i];
            self.counts[c as usize] += 1;
        }

        // pass 1: count the neighbours of every particle
        let r2 = radius * radius;
        out.offsets.resize(n + 1, 0);
        let grid = &*self;
        let count_row = |i: usize| -> u32 { grid.count_within(i, pos[i], r2) };
        if self.threads > 1 {
            out.offsets[1..]
                .par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .for_each(|(i, o)| *o = count_row(i));
        } else {
            for i in 0..n {
                out.offsets[i + 1] = count_row(i);
            }
        }
        out.offsets[0] = 0;
        for i in 0..n {
            out.offsets[i + 1] += out.offsets[i];
        }
        // pass 2: fill the rows
        let total = out.offsets[n] as usize;
        out.indices.resize(total, 0);
        let fill_row = |i: usize, row: &mut [u32]| grid.fill_within(i, pos[i], r2, row);
        if self.threads > 1 {
            // split the index buffer into rows without allocating: walk rows in chunks
            let offsets = &out.offsets;
            let chunk = 256usize;
            let nchunks = n.div_ceil(chunk);
            let base = out.indices.as_mut_ptr() as usize;
            (0..nchunks).into_par_iter().for_each(|c| {
                let a = c * chunk;
                let b = ((c + 1) * chunk).min(n);
                for i in a..b {
                    let (s, e) = (offsets[i] as usize, offsets[i + 1] as usize);
                    // SAFETY: rows [s, e) are disjoint across i, and every i is visited once.
                    let row = unsafe { std::slice::from_raw_parts_mut((base as *mut u32).add(s), e - s) };
                    fill_row(i, row);
                }
            });
        } else {
            for i in 0..n {
                let (s, e) = (out.offsets[i] as usize, out.offsets[i + 1] as usize);
                fill_row(i, &mut out.indices[s..e]);
            }
        }
    }

    /// The three candidate runs (one per cell row) around particle `i`'s cell: index ranges
    /// into `sorted` / `spos`.
    #[inline]
    fn candidate_runs(&self, i: usize) -> [(usize, usize); 5] {
        let c = self.cell_of[i] as usize;
        self.runs_around(c % self.nx, c / self.nx)
    }

    /// Up to 2·reach + 1 runs of cells (one per cell row) around cell (cx, cy).
    #[inline]
    fn runs_around(&self, cx: usize, cy: usize) -> [(usize, usize); 5] {
        let r = self.reach;
        let x0 = cx.saturating_sub(r);
        let x1 = (cx + r).min(self.nx - 1);
        let mut runs = [(0, 0); 5];
        let y0 = cy.saturating_sub(r);
        let y1 = (cy + r).min(self.ny - 1);
        for (k, yy) in (y0..=y1).enumerate() {
            runs[k] = (
                self.cell_start[yy * self.nx + x0] as usize,
                self.cell_start[yy * self.nx + x1 + 1] as usize,
            );
        }
        runs
    }

    /// Number of particles j ≠ i closer than sqrt(r2) to `xi`: the AVX2 build of the scan
    /// where the processor has it (checked once per grid), else the portable one.
    #[inline]
    fn count_within(&self, i: usize, xi: [f64; 2], r2: f64) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is true only where the processor reports AVX2.
            return unsafe { self.count_within_avx2(i, xi, r2) };
        }
        self.count_within_portable(i, xi, r2)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn count_within_avx2(&self, i: usize, xi: [f64; 2], r2: f64) -> u32 {
        self.count_within_portable(i, xi, r2)
    }

    /// The branch-free scan behind `count_within`.
    #[inline(always)]
    fn count_within_portable(&self, i: usize, xi: [f64; 2], r2: f64) -> u32 {
        let mut c = 0u32;
        for (a, b) in self.candidate_runs(i) {
            for q in &self.spos[a..b] {
                let dx = q[0] - xi[0];
                let dy = q[1] - xi[1];
                c += (dx * dx + dy * dy < r2) as u32;
            }
        }
        c - 1 // particle i itself is at distance 0
    }

    /// Write the particles j ≠ i closer than sqrt(r2) to `xi` into `row` (exactly its length).
    #[inline]
    fn fill_within(&self, i: usize, xi: [f64; 2], r2: f64, row: &mut [u32]) {
        // branch-free: write every candidate, advance only on hits; a stack buffer takes the
        // overshoot, with a plain loop for the (never seen) case of a crowded neighbourhood
        const CAP: usize = 2048;
        let runs = self.candidate_runs(i);
        let total: usize = runs.iter().map(|r| r.1 - r.0).sum();
        if total + 1 > CAP {
            let mut k = 0;
            for (a, b) in runs {
                for (q, &j) in self.spos[a..b].iter().zip(&self.sorted[a..b]) {
                    let (dx, dy) = (q[0] - xi[0], q[1] - xi[1]);
                    if dx * dx + dy * dy < r2 && j as usize != i {
                        row[k] = j;
                        k += 1;
                    }
                }
            }
            return;
        }
        // uninitialised: zeroing 8 KB per particle would cost more than the scan itself
        let mut buf = [std::mem::MaybeUninit::<u32>::uninit(); CAP];
        let mut k = 0usize;
        for (a, b) in runs {
            for (q, &j) in self.spos[a..b].iter().zip(&self.sorted[a..b]) {
                let dx = q[0] - xi[0];
                let dy = q[1] - xi[1];
                buf[k] = std::mem::MaybeUninit::new(j);
                k += (dx * dx + dy * dy < r2 && j as usize != i) as usize;
            }
        }
        debug_assert_eq!(k, row.len());
        for (r, b) in row.iter_mut().zip(&buf[..k]) {
            // SAFETY: slots 0..k were written in the scan above (each hit advances k past a write).
            *r = unsafe { b.assume_init() };
        }
    }

    /// Neighbours of an arbitrary point `x` closer than `radius` (≤ `max_radius`), into `out`.
    pub fn query_point(&self, pos: &[[f64; 2]], x: [f64; 2], radius: f64, out: &mut Vec<u32>) {
        debug_assert!(radius <= self.max_radius() * (1.0 + 1e-12));
        out.clear();
        let (cx, cy) = self.cell_xy(x);
        let r2 = radius * radius;
        for (a, b) in self.runs_around(cx, cy) {
            for &j in &self.sorted[a..b] {
                if dist2(pos[j as usize], x) < r2 {
                    out.push(j);
                }
            }
        }
    }
}

/// Cells per search radius across a row of cells (x), and up the rows (y).
const REACH_X: usize = 4;
const REACH_Y: usize = 2;

/// Points binned into cells of radius/4 × radius/2 (a counting sort by cell, x fastest,
/// stable in input order), for pair loops that sweep cells instead of reading neighbour lists.
///
/// A point's candidates are contiguous runs of sorted slots, one per cell row of the 9×5 block
/// of cells around its cell: `forward_runs` gives the forward half of that block (the rest of
/// its own cell row, then the two rows above), so that a sweep over every slot meets each
/// unordered pair closer than the radius exactly once; `runs_around_cell` gives the whole block
/// in a second set binned on the same grid (`same_grid`). Candidates farther than the radius are
/// part of the runs; the caller's kernel, which vanishes there, discards them. Positions
/// outside the grid are clamped into the border cells, which keeps the sweep exact. (Narrow
/// cells make shorter runs: at 8 lanes a vector, 16 % fewer vectors at h = 1.8 s than square
/// cells of radius/2, 5 % fewer at h = 1.3 s.)
#[derive(Debug, Clone)]
pub struct CellBins {
    origin: [f64; 2],
    /// Cell width and height.
    cell: [f64; 2],
    inv_cell: [f64; 2],
    nx: usize,
    ny: usize,
    /// Start of each cell's run of slots, length nx·ny + 1.
    cell_start: Vec<u32>,
    counts: Vec<u32>,
    /// The cells `bin` last wrote (`cell_start` is 0 below them and the count above).
    written: (usize, usize),
    /// Cell of each input point, and its column and row.
    cell_of: Vec<u32>,
    xy_of: Vec<[u32; 2]>,
    /// Input index of each sorted slot.
    order: Vec<u32>,
    /// Cell column and row of each sorted slot.
    slot_xy: Vec<[u32; 2]>,
}

impl CellBins {
    /// Bins covering `[lo, hi]` for pairs closer than `radius`.
    pub fn new(lo: [f64; 2], hi: [f64; 2], radius: f64) -> Self {
        assert!(radius > 0.0, "neighbour radius must be positive");
        let cell = [radius / REACH_X as f64, radius / REACH_Y as f64];
        let nx = (((hi[0] - lo[0]) / cell[0]).floor() as usize + 1).max(1);
        let ny = (((hi[1] - lo[1]) / cell[1]).floor() as usize + 1).max(1);
        Self {
            origin: lo,
            cell,
            inv_cell: [1.0 / cell[0], 1.0 / cell[1]],
            nx,
            ny,
            cell_start: vec![0; nx * ny + 1],
            counts: vec![0; nx * ny],
            written: (0, nx * ny),
            cell_of: Vec::new(),
            xy_of: Vec::new(),
            order: Vec::new(),
            slot_xy: Vec::new(),
        }
    }

    /// Whether `other` has the same cells (so that its cell indices mean the same here).
    pub fn same_grid(&self, other: &CellBins) -> bool {
        self.origin == other.origin && self.cell == other.cell && self.nx == other.nx && self.ny == other.ny
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nx * self.ny
    }

    #[inline]
    fn cell_xy(&self, p: [f64; 2]) -> [u32; 2] {
        // floor of a non-negative value by truncation; `max` sends NaN to cell 0 (the
        // divergence check reports it) and `as` saturates far outside
        let cx = ((p[0] - self.origin[0]) * self.inv_cell[0]).max(0.0) as usize;
        let cy = ((p[1] - self.origin[1]) * self.inv_cell[1]).max(0.0) as usize;
        [cx.min(self.nx - 1) as u32, cy.min(self.ny - 1) as u32]
    }

    /// Bin the `n` points `pos(0)`, …, `pos(n − 1)`, finding their cells on rayon's threads
    /// when `parallel` (the counting sort itself is serial). Reuses its buffers: allocates only
    /// when `n` grows past every earlier one. The counting sort runs over the cells from the
    /// lowest to the highest occupied one (and those the last binning wrote), not the whole grid.
    pub fn bin(&mut self, n: usize, pos: impl Fn(usize) -> [f64; 2] + Sync, parallel: bool) {
        let mut xy_of = std::mem::take(&mut self.xy_of);
        let mut cell_of = std::mem::take(&mut self.cell_of);
        xy_of.resize(n, [0; 2]);
        cell_of.resize(n, 0);
        let nx = self.nx as u32;
        let one = |k: usize, xy: &mut [u32; 2], c: &mut u32| {
            *xy = self.cell_xy(pos(k));
            *c = xy[1] * nx + xy[0];
            *c
        };
        let range = |(a, b): (u32, u32), c: u32| (a.min(c), b.max(c));
        let (c0, c1) = if parallel {
            xy_of
                .par_iter_mut()
                .zip(cell_of.par_iter_mut())
                .enumerate()
                .with_min_len(1024)
                .map(|(k, (xy, c))| one(k, xy, c))
                .fold(|| (u32::MAX, 0), range)
                .reduce(|| (u32::MAX, 0), |a, b| (a.0.min(b.0), a.1.max(b.1)))
        } else {
            xy_of
                .iter_mut()
                .zip(cell_of.iter_mut())
                .enumerate()
                .map(|(k, (xy, c))| one(k, xy, c))
                .fold((u32::MAX, 0), range)
        };
        self.xy_of = xy_of;
        self.cell_of = cell_of;
        // the cells to write: the occupied range and the one written last (so that cells
        // outside both keep 0 below and n above); a change of n rewrites everything
        let (lo, hi) = if n == self.len() && n > 0 {
            (self.written.0.min(c0 as usize), self.written.1.max(c1 as usize + 1))
        } else {
            (0, self.cells())
        };
        self.counts[lo..hi].iter_mut().for_each(|c| *c = 0);
        for &c in &self.cell_of {
            self.counts[c as usize] += 1;
        }
        let mut acc = 0u32;
        for (start, count) in self.cell_start[lo..hi].iter_mut().zip(self.counts[lo..hi].iter_mut()) {
            *start = acc;
            acc += *count;
            // from here on `counts` is the next free slot of each cell
            *count = *start;
        }
        self.cell_start[hi] = acc;
        self.written = if n > 0 { (c0 as usize, c1 as usize + 1) } else { (0, 0) };
        self.order.resize(n, 0);
        self.slot_xy.resize(n, [0; 2]);
        for (k, (&c, &xy)) in self.cell_of.iter().zip(&self.xy_of).enumerate() {
            let slot = self.counts[c as usize] as usize;
            self.order[slot] = k as u32;
            self.slot_xy[slot] = xy;
            self.counts[c as usize] += 1;
        }
    }

    /// Number of points binned.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// True when no point is binned.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Input index of every sorted slot.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Cell of sorted slot `k`.
    #[inline]
    pub fn slot_cell(&self, k: usize) -> usize {
        let [cx, cy] = self.slot_xy[k];
        cy as usize * self.nx + cx as usize
    }

    /// The slots of cell `c`, as a range.
    #[inline]
    pub fn cell_slots(&self, c: usize) -> (usize, usize) {
        (self.cell_start[c] as usize, self.cell_start[c + 1] as usize)
    }

    /// Cell column and row of sorted slot `k`.
    #[inline]
    pub fn slot_xy(&self, k: usize) -> (usize, usize) {
        let [cx, cy] = self.slot_xy[k];
        (cx as usize, cy as usize)
    }

    /// The forward candidates of sorted slot `k`: the slots after `k` in its own cell row up
    /// to four cells to the right, then two runs of nine cells in the two rows above. Over all
    /// slots these meet every unordered pair of cells within four columns and two rows of each
    /// other once.
    #[inline(always)]
    pub fn forward_runs(&self, k: usize) -> [(usize, usize); 3] {
        let (cx, cy) = self.slot_xy(k);
        let x0 = cx.saturating_sub(REACH_X);
        let x1 = (cx + REACH_X).min(self.nx - 1);
        let row = |yy: usize| {
            if yy < self.ny {
                (self.cell_start[yy * self.nx + x0] as usize, self.cell_start[yy * self.nx + x1 + 1] as usize)
            } else {
                (0, 0)
            }
        };
        [(k + 1, self.cell_start[cy * self.nx + x1 + 1] as usize), row(cy + 1), row(cy + 2)]
    }

    /// One past the last slot that `forward_runs` reaches from any slot of cell `c`.
    #[inline]
    pub fn forward_extent(&self, c: usize) -> usize {
        let (cx, cy) = (c % self.nx, c / self.nx);
        let yy = (cy + REACH_Y).min(self.ny - 1);
        self.cell_start[yy * self.nx + (cx + REACH_X).min(self.nx - 1) + 1] as usize
    }

    /// The runs of this set's slots in the 9×5 block of cells around cell `c` (of a grid
    /// with the same cells), one per cell row; rows outside the grid are empty.
    #[inline]
    pub fn runs_around_cell(&self, c: usize) -> [(usize, usize); 5] {
        self.runs_around(c % self.nx, c / self.nx)
    }

    /// `runs_around_cell` for the cell in column `cx`, row `cy`.
    #[inline]
    pub fn runs_around(&self, cx: usize, cy: usize) -> [(usize, usize); 5] {
        let x0 = cx.saturating_sub(REACH_X);
        let x1 = (cx + REACH_X).min(self.nx - 1);
        let mut runs = [(0, 0); 2 * REACH_Y + 1];
        for (r, yy) in runs.iter_mut().zip(cy.saturating_sub(REACH_Y)..(cy + REACH_Y + 1).min(self.ny)) {
            *r = (
                self.cell_start[yy * self.nx + x0] as usize,
                self.cell_start[yy * self.nx + x1 + 1] as usize,
            );
        }
        runs
    }

    /// The slots that `runs_around_cell` can return for any cell in `[c0, c1]`, as a range.
    pub fn slots_around_cells(&self, c0: usize, c1: usize) -> (usize, usize) {
        let reach = REACH_Y * self.nx + REACH_X;
        let lo = c0.saturating_sub(reach);
        let hi = (c1 + reach).min(self.cells() - 1);
        (self.cell_start[lo] as usize, self.cell_start[hi + 1] as usize)
    }
}

#[inline]
fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

/// Every pair closer than `radius`, by brute force: the oracle for tests.
pub fn brute_force(pos: &[[f64; 2]], radius: f64) -> Vec<Vec<u32>> {
    let r2 = radius * radius;
    (0..pos.len())
        .map(|i| (0..pos.len()).filter(|&j| j != i && dist2(pos[i], pos[j]) < r2).map(|j| j as u32).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::rng::SplitMix64;

    fn check(pos: &[[f64; 2]], lo: [f64; 2], hi: [f64; 2], radius: f64, threads: usize) {
        let mut grid = CellGrid::new(lo, hi, radius);
        grid.set_threads(threads);
        let mut list = NeighbourList::default();
        grid.build(pos, radius, &mut list);
        let oracle = brute_force(pos, radius);
        for (i, want) in oracle.iter().enumerate() {
            let mut got = list.of(i).to_vec();
            got.sort_unstable();
            assert_eq!(&got, want, "particle {i} at {:?}", pos[i]);
        }
    }

    #[test]
    fn random_sets_match_brute_force() {
        let mut rng = SplitMix64::new(7);
        for &(n, radius) in &[(50usize, 0.3), (400, 0.1), (1000, 0.05)] {
            let pos: Vec<[f64; 2]> = (0..n).map(|_| [rng.next_f64(), rng.next_f64()]).collect();
            check(&pos, [0.0, 0.0], [1.0, 1.0], radius, 1);
            check(&pos, [0.0, 0.0], [1.0, 1.0], radius, 2);
        }
    }

    #[test]
    fn cell_boundaries_and_corners() {
        // particles exactly on cell edges, at domain corners, at distance exactly r
        // (excluded, strict) and just below it (included), and outside the grid
        let r = 0.25;
        let mut pos = Vec::new();
        for i in 0..=8 {
            for j in 0..=8 {
                pos.push([i as f64 * 0.125, j as f64 * 0.125]);
            }
        }
        pos.push([1.0, 1.0]);
        pos.push([1.0 - 1e-12, 1.0]);
        pos.push([0.0, 0.0]);
        pos.push([0.0, r * (1.0 - 1e-12)]);
        pos.push([-0.3, 0.5]);
        pos.push([1.4, -0.2]);
        pos.push([1.2, -0.1]);
        check(&pos, [0.0, 0.0], [1.0, 1.0], r, 1);
        check(&pos, [0.0, 0.0], [1.0, 1.0], r, 2);
    }

    /// Sweep every slot's forward runs and keep the pairs closer than `radius`.
    fn half_sweep(bins: &CellBins, pos: &[[f64; 2]], radius: f64) -> Vec<(u32, u32)> {
        let order = bins.order();
        let mut pairs = Vec::new();
        for k in 0..bins.len() {
            let i = order[k];
            for (a, b) in bins.forward_runs(k) {
                assert!(b <= bins.forward_extent(bins.slot_cell(k)));
                for &j in &order[a..b] {
                    if dist2(pos[i as usize], pos[j as usize]) < radius * radius {
                        pairs.push((i.min(j), i.max(j)));
                    }
                }
            }
        }
        pairs
    }

    fn brute_pairs(pos: &[[f64; 2]], radius: f64) -> Vec<(u32, u32)> {
        let oracle = brute_force(pos, radius);
        let mut want: Vec<(u32, u32)> = (0..pos.len() as u32)
            .flat_map(|i| oracle[i as usize].iter().filter(move |&&j| j > i).map(move |&j| (i, j)))
            .collect();
        want.sort_unstable();
        want
    }

    #[test]
    fn cell_bins_forward_sweep_meets_each_pair_once() {
        let mut rng = SplitMix64::new(5);
        for &(n, radius) in &[(50usize, 0.3), (400, 0.1), (1000, 0.05)] {
            let pos: Vec<[f64; 2]> = (0..n).map(|_| [rng.next_f64(), rng.next_f64()]).collect();
            let mut bins = CellBins::new([0.0, 0.0], [1.0, 1.0], radius);
            bins.bin(n, |k| pos[k], false);
            let mut got = half_sweep(&bins, &pos, radius);
            let len = got.len();
            got.sort_unstable();
            got.dedup();
            assert_eq!(got.len(), len, "a pair was met twice");
            assert_eq!(got, brute_pairs(&pos, radius));
        }
        // cell edges, corners, exactly r apart (excluded) and just closer, outside the grid
        let r = 0.25;
        let mut pos = Vec::new();
        for i in 0..=8 {
            for j in 0..=8 {
                pos.push([i as f64 * 0.125, j as f64 * 0.125]);
            }
        }
        pos.extend([[1.0, 1.0], [1.0 - 1e-12, 1.0], [0.0, 0.0], [0.0, r * (1.0 - 1e-12)]]);
        pos.extend([[-0.3, 0.5], [1.4, -0.2], [1.2, -0.1]]);
        let mut bins = CellBins::new([0.0, 0.0], [1.0, 1.0], r);
        bins.bin(pos.len(), |k| pos[k], true);
        let mut got = half_sweep(&bins, &pos, r);
        got.sort_unstable();
        assert_eq!(got, brute_pairs(&pos, r));
    }

    #[test]
    fn cell_bins_rebinned_as_points_move() {
        // the counting sort only rewrites the cells it needs: bin the same set again after
        // small moves, a jump to the other corner and back, and check every sweep
        let mut rng = SplitMix64::new(3);
        let radius = 0.07;
        let mut pos: Vec<[f64; 2]> = (0..300).map(|_| [0.3 * rng.next_f64(), 0.3 * rng.next_f64()]).collect();
        let mut bins = CellBins::new([0.0, 0.0], [1.0, 1.0], radius);
        for step in 0..8 {
            match step {
                3 => pos.iter_mut().for_each(|p| *p = [p[0] + 0.65, p[1] + 0.68]),
                5 => pos.iter_mut().for_each(|p| *p = [p[0] - 0.6, p[1] - 0.5]),
                _ => pos.iter_mut().for_each(|p| {
                    p[0] += 0.02 * (rng.next_f64() - 0.3);
                    p[1] += 0.02 * (rng.next_f64() - 0.3);
                }),
            }
            bins.bin(pos.len(), |k| pos[k], true);
            let mut got = half_sweep(&bins, &pos, radius);
            got.sort_unstable();
            assert_eq!(got, brute_pairs(&pos, radius), "after move {step}");
            for c in 0..bins.cells() {
                let (a, b) = bins.cell_slots(c);
                assert!(a <= b && b <= pos.len());
                assert!((a..b).all(|k| bins.slot_cell(k) == c), "cell {c} after move {step}");
            }
        }
    }

    #[test]
    fn cell_bins_cross_runs_cover_a_second_set() {
        let mut rng = SplitMix64::new(9);
        let radius = 0.08;
        let a: Vec<[f64; 2]> = (0..500).map(|_| [rng.next_f64() * 1.2 - 0.1, rng.next_f64()]).collect();
        let b: Vec<[f64; 2]> = (0..300).map(|_| [rng.next_f64(), rng.next_f64() * 1.2 - 0.1]).collect();
        let mut ba = CellBins::new([0.0, 0.0], [1.0, 1.0], radius);
        let mut bb = CellBins::new([0.0, 0.0], [1.0, 1.0], radius);
        assert!(ba.same_grid(&bb));
        ba.bin(a.len(), |k| a[k], true);
        bb.bin(b.len(), |k| b[k], false);
        for k in 0..ba.len() {
            let i = ba.order()[k] as usize;
            let c = ba.slot_cell(k);
            let (lo, hi) = bb.slots_around_cells(c, c);
            let mut got: Vec<u32> = Vec::new();
            for (s, e) in bb.runs_around_cell(c) {
                assert!(s >= e || (s >= lo && e <= hi));
                got.extend(
                    bb.order()[s..e].iter().filter(|&&j| dist2(a[i], b[j as usize]) < radius * radius),
                );
            }
            got.sort_unstable();
            let want: Vec<u32> =
                (0..b.len() as u32).filter(|&j| dist2(a[i], b[j as usize]) < radius * radius).collect();
            assert_eq!(got, want, "point {i} at {:?}", a[i]);
        }
    }

    #[test]
    fn point_query_matches_brute_force() {
        let mut rng = SplitMix64::new(11);
        let pos: Vec<[f64; 2]> = (0..300).map(|_| [rng.next_f64(), rng.next_f64()]).collect();
        let mut grid = CellGrid::new([0.0, 0.0], [1.0, 1.0], 0.12);
        let mut list = NeighbourList::default();
        grid.build(&pos, 0.12, &mut list);
        let mut out = Vec::new();
        for _ in 0..50 {
            let x = [rng.next_f64() * 1.2 - 0.1, rng.next_f64() * 1.2 - 0.1];
            grid.query_point(&pos, x, 0.12, &mut out);
            out.sort_unstable();
            let want: Vec<u32> =
                (0..pos.len()).filter(|&j| dist2(pos[j], x) < 0.12 * 0.12).map(|j| j as u32).collect();
            assert_eq!(out, want);
        }
    }
}
