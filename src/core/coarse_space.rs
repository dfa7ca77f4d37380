//! Two-level correction of the pressure solve's BiCGSTAB preconditioner (ILU(0) or Jacobi, see
//! [`crate::core::linear_solver::CoarseCorrection`]): a coarse space of aggregates of
//! unknowns, built from the matrix alone (plain aggregation, Vaněk, Mandel & Brezina 1996, without the
//! smoothing of the prolongator), the Galerkin coarse matrix A_c = Pᵀ (DA) P with P the piecewise-constant
//! prolongation (P_iI = 1 when unknown i is in aggregate I), factored by a banded LU.
//!
//! ILU(0) and Jacobi damp the error at the particle scale in a few iterations but the smooth error of a
//! Poisson system only slowly; the coarse solve removes the smooth part at the aggregates' scale, so the Krylov
//! iterations fall. Everything is serial and in a fixed order, so the result does not depend on the thread
//! count. Its buffers grow with half again as much room, so that warm steps allocate nothing.

/// No aggregate yet.
const NONE: u32 = u32::MAX;

/// Clears `v` and makes room for `len` entries, half as many again when it must grow, so that a system a
/// little larger than the largest seen so far does not allocate.
pub(crate) fn clear_with_room<T>(v: &mut Vec<T>, len: usize) {
    v.clear();
    if v.capacity() < len {
        v.reserve_exact(len + len / 2);
    }
}

/// Aggregates, the coarse matrix and its banded LU.
#[derive(Default)]
pub(crate) struct CoarseSpace {
    /// Aggregate of each unknown.
    aggregate: Vec<u32>,
    /// Strong neighbours of each row (CSR) and their |da_ij|.
    s_off: Vec<usize>,
    s_col: Vec<u32>,
    s_val: Vec<f64>,
    /// Ordering scratch: unknowns by aggregate, the graph of A_c, marks, the Cuthill–McKee order.
    members_off: Vec<usize>,
    members: Vec<u32>,
    cursor: Vec<usize>,
    adj_off: Vec<usize>,
    adj: Vec<u32>,
    mark: Vec<u32>,
    order: Vec<u32>,
    /// DA·P in CSR (row i: the aggregates its entries fall in, with the summed values), for the residual
    /// after a coarse correction without a product by DA.
    ap_off: Vec<usize>,
    ap_col: Vec<u32>,
    ap_val: Vec<f64>,
    /// Position of each aggregate in the row of `ap_col` being built.
    ap_pos: Vec<usize>,
    /// Number of aggregates (coarse unknowns); 0 when the coarse space is off for this system.
    n_c: usize,
    /// Lower and upper bandwidth of A_c.
    lower: usize,
    upper: usize,
    /// A_c in band storage, row I at `I * width()`, entry (I, J) at column `J + lower − I`; after
    /// [`CoarseSpace::build`] its LU (L unit lower, multipliers in place).
    band: Vec<f64>,
}

impl CoarseSpace {
    fn width(&self) -> usize {
        self.lower + self.upper + 1
    }

    /// Number of aggregates of the last build (0: no coarse correction).
    pub(crate) fn len(&self) -> usize {
        self.n_c
    }

    /// Aggregates the unknowns of the CSR matrix (`offsets`, `cols`, the scaled values `da`) and factors
    /// A_c. j is a strong neighbour of i when |da_ij| ≥ `strength` · max_{k≠i} |da_ik|. Pass 1 makes an
    /// aggregate of each unknown whose strong neighbours are all free, with them; pass 2 puts each unknown
    /// left into the aggregate of its strongest pass-1 neighbour; pass 3 makes aggregates of what is still
    /// left. The aggregates are then numbered by reverse Cuthill–McKee on the graph of A_c, which keeps
    /// its band narrow. Returns false (and leaves the coarse space off) if a pivot of the banded LU is not
    /// above 1e-12 of its row's largest entry.
    pub(crate) fn build(&mut self, offsets: &[usize], cols: &[u32], da: &[f64], strength: f64) -> bool {
        let n = offsets.len() - 1;
        self.n_c = 0;
        // strong neighbours of each row
        let nnz = offsets[n];
        clear_with_room(&mut self.s_off, n + 1);
        self.s_off.push(0);
        clear_with_room(&mut self.s_col, nnz);
        clear_with_room(&mut self.s_val, nnz);
        for i in 0..n {
            let range = offsets[i]..offsets[i + 1];
            let (row_cols, row_vals) = (&cols[range.clone()], &da[range]);
            let max = row_cols
                .iter()
                .zip(row_vals)
                .filter(|(&j, _)| j as usize != i)
                .fold(0.0f64, |m, (_, v)| m.max(v.abs()));
            // a row with no off-diagonal entry has no strong neighbour
            if max > 0.0 {
                let t = strength * max;
                for (&j, v) in row_cols.iter().zip(row_vals) {
                    if j as usize != i && v.abs() >= t {
                        self.s_col.push(j);
                        self.s_val.push(v.abs());
                    }
                }
            }
            self.s_off.push(self.s_col.len());
        }
        let (s_off, s_col, s_val) = (&self.s_off, &self.s_col, &self.s_val);
        let strong = |i: usize| s_col[s_off[i]..s_off[i + 1]].iter().map(|&j| j as usize);
        let agg = &mut self.aggregate;
        clear_with_room(agg, n);
        agg.resize(n, NONE);
        let mut n_agg = 0u32;
        // pass 1: an unknown whose strong neighbours are all free seeds an aggregate with them
        for i in 0..n {
            if agg[i] != NONE || strong(i).any(|j| agg[j] != NONE) {
                continue;
            }
            agg[i] = n_agg;
            for j in strong(i) {
                agg[j] = n_agg;
            }
            n_agg += 1;
        }
        let after_pass1 = n_agg;
        // pass 2: join the strongest neighbour's pass-1 aggregate; marked by the top bit until the pass
        // ends, so that no unknown joins through one that joined in this pass
        const JOINED: u32 = 1 << 31;
        for i in 0..n {
            if agg[i] != NONE {
                continue;
            }
            let mut best = (NONE, 0.0f64);
            for (j, &v) in strong(i).zip(&s_val[s_off[i]..s_off[i + 1]]) {
                if agg[j] < after_pass1 && v > best.1 {
                    best = (agg[j], v);
                }
            }
            if best.0 != NONE {
                agg[i] = best.0 | JOINED;
            }
        }
        for a in agg.iter_mut().filter(|a| **a != NONE) {
            *a &= !JOINED;
        }
        // pass 3: what is left forms aggregates with its free strong neighbours
        for i in 0..n {
            if agg[i] != NONE {
                continue;
            }
            agg[i] = n_agg;
            for j in strong(i) {
                if agg[j] == NONE {
                    agg[j] = n_agg;
                }
            }
            n_agg += 1;
        }
        let n_c = n_agg as usize;
        self.build_ap(offsets, cols, da, n_c);
        self.order_aggregates(n_c);
        // bandwidths of A_c in the new numbering, then A_c = Pᵀ (DA P)
        let (mut lower, mut upper) = (0usize, 0usize);
        for i in 0..n {
            let ai = self.aggregate[i] as usize;
            for &b in &self.ap_col[self.ap_off[i]..self.ap_off[i + 1]] {
                let b = b as usize;
                if b < ai {
                    lower = lower.max(ai - b);
                } else {
                    upper = upper.max(b - ai);
                }
            }
        }
        (self.lower, self.upper) = (lower, upper);
        let w = self.width();
        clear_with_room(&mut self.band, n_c * w);
        self.band.resize(n_c * w, 0.0);
        for i in 0..n {
            let ai = self.aggregate[i] as usize;
            let range = self.ap_off[i]..self.ap_off[i + 1];
            for (&b, &v) in self.ap_col[range.clone()].iter().zip(&self.ap_val[range]) {
                self.band[ai * w + b as usize + lower - ai] += v;
            }
        }
        // banded LU without pivoting
        for k in 0..n_c {
            let row_max = self.band[k * w..(k + 1) * w].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let pivot = self.band[k * w + lower];
            if !(pivot.abs() > 1e-12 * row_max) {
                return false;
            }
            let inv = 1.0 / pivot;
            let span = upper.min(n_c - 1 - k);
            let (head, tail) = self.band.split_at_mut((k + 1) * w);
            let row_k = &head[k * w..];
            for (d, row_i) in tail.chunks_exact_mut(w).take(lower).enumerate() {
                // (i, k) of row i = k + 1 + d sits at k + lower − i; (i, j) at (k, j)'s position − (i − k)
                let ik = lower - 1 - d;
                let l = row_i[ik] * inv;
                row_i[ik] = l;
                if l == 0.0 {
                    continue;
                }
                let (src, dst) = (&row_k[lower + 1..lower + 1 + span], &mut row_i[ik + 1..ik + 1 + span]);
                dst.iter_mut().zip(src).for_each(|(a, b)| *a -= l * b);
            }
        }
        self.n_c = n_c;
        true
    }

    /// DA·P in CSR from the aggregate numbers: row i holds each aggregate its entries fall in once, with
    /// the sum of those entries.
    fn build_ap(&mut self, offsets: &[usize], cols: &[u32], da: &[f64], n_c: usize) {
        let n = offsets.len() - 1;
        let nnz = offsets[n];
        clear_with_room(&mut self.ap_pos, n);
        self.ap_pos.resize(n_c, usize::MAX);
        clear_with_room(&mut self.ap_off, n + 1);
        self.ap_off.push(0);
        clear_with_room(&mut self.ap_col, nnz);
        clear_with_room(&mut self.ap_val, nnz);
        for i in 0..n {
            let start = self.ap_col.len();
            for (&j, &v) in cols[offsets[i]..offsets[i + 1]].iter().zip(&da[offsets[i]..offsets[i + 1]]) {
                let a = self.aggregate[j as usize];
                let pos = self.ap_pos[a as usize];
                if pos != usize::MAX && pos >= start {
                    self.ap_val[pos] += v;
                } else {
                    self.ap_pos[a as usize] = self.ap_col.len();
                    self.ap_col.push(a);
                    self.ap_val.push(v);
                }
            }
            self.ap_off.push(self.ap_col.len());
        }
    }

    /// Renumbers the aggregates (in `aggregate` and the columns of DA·P) by reverse Cuthill–McKee on the
    /// graph of A_c: breadth first from a node of least degree, each node's new neighbours taken by
    /// increasing degree (ties by number), each further component from its least-degree node; the order
    /// is then reversed.
    fn order_aggregates(&mut self, n_c: usize) {
        let n = self.aggregate.len();
        // fine unknowns grouped by aggregate
        clear_with_room(&mut self.members_off, n + 1);
        self.members_off.resize(n_c + 1, 0);
        for &a in &self.aggregate {
            self.members_off[a as usize + 1] += 1;
        }
        for k in 0..n_c {
            self.members_off[k + 1] += self.members_off[k];
        }
        clear_with_room(&mut self.members, n);
        self.members.resize(n, 0);
        clear_with_room(&mut self.cursor, n);
        self.cursor.extend_from_slice(&self.members_off[..n_c]);
        for (i, &a) in self.aggregate.iter().enumerate() {
            self.members[self.cursor[a as usize]] = i as u32;
            self.cursor[a as usize] += 1;
        }
        // graph of A_c (no self loops), from the rows of DA·P
        clear_with_room(&mut self.mark, n);
        self.mark.resize(n_c, NONE);
        clear_with_room(&mut self.adj_off, n + 1);
        self.adj_off.push(0);
        // each aggregate's neighbours are among the aggregates of its members' rows of DA·P
        clear_with_room(&mut self.adj, self.ap_col.len());
        for a in 0..n_c {
            for &i in &self.members[self.members_off[a]..self.members_off[a + 1]] {
                let i = i as usize;
                for &b in &self.ap_col[self.ap_off[i]..self.ap_off[i + 1]] {
                    if b as usize != a && self.mark[b as usize] != a as u32 {
                        self.mark[b as usize] = a as u32;
                        self.adj.push(b);
                    }
                }
            }
            self.adj_off.push(self.adj.len());
        }
        let degree = |a: usize| self.adj_off[a + 1] - self.adj_off[a];
        // Cuthill–McKee
        clear_with_room(&mut self.order, n);
        self.mark.fill(NONE);
        let mut head = 0;
        while self.order.len() < n_c {
            let start = (0..n_c)
                .filter(|&a| self.mark[a] == NONE)
                .min_by_key(|&a| (degree(a), a))
                .expect("an unnumbered aggregate is left");
            self.mark[start] = 0;
            self.order.push(start as u32);
            while head < self.order.len() {
                let a = self.order[head] as usize;
                head += 1;
                let first = self.order.len();
                for &b in &self.adj[self.adj_off[a]..self.adj_off[a + 1]] {
                    if self.mark[b as usize] == NONE {
                        self.mark[b as usize] = 0;
                        self.order.push(b);
                    }
                }
                self.order[first..].sort_unstable_by_key(|&b| (degree(b as usize), b));
            }
        }
        // reverse, and renumber
        for (new, &old) in self.order.iter().rev().enumerate() {
            self.mark[old as usize] = new as u32;
        }
        for a in self.aggregate.iter_mut().chain(self.ap_col.iter_mut()) {
            *a = self.mark[*a as usize];
        }
    }

    /// c ← A_c⁻¹ Pᵀ y (forward and back substitution in `c[..len()]`).
    fn coarse_solve(&self, y: &[f64], c: &mut [f64]) {
        let n_c = self.n_c;
        let (w, lower) = (self.width(), self.lower);
        let c = &mut c[..n_c];
        c.fill(0.0);
        for (&a, &y_i) in self.aggregate.iter().zip(y) {
            c[a as usize] += y_i;
        }
        // forward: L unit lower
        for i in 0..n_c {
            let row = &self.band[i * w..(i + 1) * w];
            let k0 = i.saturating_sub(lower);
            let s: f64 = row[k0 + lower - i..lower].iter().zip(&c[k0..i]).map(|(l, c_k)| l * c_k).sum();
            c[i] -= s;
        }
        // backward: U
        for i in (0..n_c).rev() {
            let row = &self.band[i * w..(i + 1) * w];
            let j1 = n_c.min(i + self.upper + 1);
            let s: f64 =
                row[lower + 1..lower + j1 - i].iter().zip(&c[i + 1..j1]).map(|(u, c_j)| u * c_j).sum();
            c[i] = (c[i] - s) / row[lower];
        }
    }

    /// The coarse step of a multiplicative two-level preconditioner: z ← P A_c⁻¹ Pᵀ y and the residual
    /// r ← y − DA z it leaves, from DA·P (no product by DA). `c` is scratch of at least
    /// [`CoarseSpace::len`] entries; with no coarse space z = 0 and r = y.
    pub(crate) fn correct_first(&self, y: &[f64], z: &mut [f64], r: &mut [f64], c: &mut [f64]) {
        if self.n_c == 0 {
            z.fill(0.0);
            r.copy_from_slice(y);
            return;
        }
        self.coarse_solve(y, c);
        for (&a, z_i) in self.aggregate.iter().zip(z.iter_mut()) {
            *z_i = c[a as usize];
        }
        for (i, (r_i, &y_i)) in r.iter_mut().zip(y).enumerate() {
            let range = self.ap_off[i]..self.ap_off[i + 1];
            let s: f64 = self.ap_col[range.clone()]
                .iter()
                .zip(&self.ap_val[range])
                .map(|(&a, v)| v * c[a as usize])
                .sum();
            *r_i = y_i - s;
        }
    }

    /// z ← z + P A_c⁻¹ Pᵀ y; `c` is scratch of at least [`CoarseSpace::len`] entries.
    pub(crate) fn add_correction(&self, y: &[f64], z: &mut [f64], c: &mut [f64]) {
        if self.n_c == 0 {
            return;
        }
        self.coarse_solve(y, c);
        for (&a, z_i) in self.aggregate.iter().zip(z.iter_mut()) {
            *z_i += c[a as usize];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2D five-point Laplacian on a g × g grid, rows scaled by 1, 2, 3, 1, 2, 3, … (not symmetric), in
    /// CSR.
    fn laplacian(g: usize) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
        let (mut offsets, mut cols, mut vals) = (vec![0], Vec::new(), Vec::new());
        for i in 0..g * g {
            let (x, y) = ((i % g) as i64, (i / g) as i64);
            let f = (1 + i % 3) as f64;
            for (dx, dy, v) in [(0, -1, -1.0), (-1, 0, -1.0), (0, 0, 4.0), (1, 0, -1.0), (0, 1, -1.0)] {
                let (nx, ny) = (x + dx, y + dy);
                if (0..g as i64).contains(&nx) && (0..g as i64).contains(&ny) {
                    cols.push((ny * g as i64 + nx) as u32);
                    vals.push(f * v);
                }
            }
            offsets.push(cols.len());
        }
        (offsets, cols, vals)
    }

    /// Every unknown is in one aggregate, the aggregates are several times fewer than the unknowns, the
    /// banded LU solves A_c c = Pᵀ y with A_c = Pᵀ A P formed densely from the aggregates, and the coarse
    /// step's residual from A·P is y − A P c.
    #[test]
    fn coarse_solve_inverts_the_galerkin_matrix() {
        let g = 24;
        let (offsets, cols, vals) = laplacian(g);
        let n = g * g;
        let mut cs = CoarseSpace::default();
        assert!(cs.build(&offsets, &cols, &vals, 0.25));
        let n_c = cs.len();
        assert!(cs.aggregate.iter().all(|&a| (a as usize) < n_c));
        assert!((2..n / 3).contains(&n_c), "{n_c} aggregates of {n} unknowns");
        let mut dense = vec![0.0; n_c * n_c];
        for i in 0..n {
            for k in offsets[i]..offsets[i + 1] {
                dense[cs.aggregate[i] as usize * n_c + cs.aggregate[cols[k] as usize] as usize] += vals[k];
            }
        }
        let y: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
        let mut pty = vec![0.0; n_c];
        for i in 0..n {
            pty[cs.aggregate[i] as usize] += y[i];
        }
        let (mut z, mut r, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n_c]);
        cs.correct_first(&y, &mut z, &mut r, &mut c);
        let scale = pty.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for big_i in 0..n_c {
            let row: f64 = (0..n_c).map(|j| dense[big_i * n_c + j] * c[j]).sum();
            assert!((row - pty[big_i]).abs() <= 1e-12 * scale, "row {big_i}: {row} against {}", pty[big_i]);
        }
        for i in 0..n {
            assert_eq!(z[i], c[cs.aggregate[i] as usize]);
            let az: f64 = (offsets[i]..offsets[i + 1]).map(|k| vals[k] * z[cols[k] as usize]).sum();
            assert!((r[i] - (y[i] - az)).abs() <= 1e-12 * (1.0 + az.abs()), "residual of row {i}");
        }
        let mut z2 = vec![1.0; n];
        cs.add_correction(&y, &mut z2, &mut c);
        assert!(z2.iter().zip(&z).all(|(a, b)| *a == 1.0 + b));
    }

    /// A row with no off-diagonal entry is an aggregate of its own, and a singular A_c (the Laplacian
    /// with no boundary, constant null space) turns the coarse space off instead of failing.
    #[test]
    fn isolated_rows_and_a_singular_coarse_matrix() {
        let (offsets, cols, vals) = (vec![0, 1, 3, 5], vec![0, 1, 2, 1, 2], vec![2.0, 1.0, -1.0, -1.0, 1.0]);
        let mut cs = CoarseSpace::default();
        assert!(!cs.build(&offsets, &cols, &vals, 0.25), "A_c = [[2, 0], [0, 0]] is singular");
        assert_eq!(cs.len(), 0);
        let (mut z, mut r, mut c) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 2]);
        cs.correct_first(&[1.0, 2.0, 3.0], &mut z, &mut r, &mut c);
        assert_eq!((z, r), (vec![0.0; 3], vec![1.0, 2.0, 3.0]));
        let vals = vec![2.0, 2.0, -1.0, -1.0, 2.0];
        assert!(cs.build(&offsets, &cols, &vals, 0.25));
        assert_eq!(cs.len(), 2);
        assert_ne!(cs.aggregate[0], cs.aggregate[1]);
        assert_eq!(cs.aggregate[1], cs.aggregate[2]);
    }
}
