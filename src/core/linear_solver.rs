//! Sparse solve of the pressure system A p = b (docs/method.md §10, Eq. 31): A is non-symmetric, assembled
//! row by row into a [`CsrMatrix`], with interior rows ~ 1/s² and wall rows ~ 1/s, so each row is scaled by
//! its largest |a_ij| before solving. Two solvers: faer's sparse LU (`Par::Seq`, symbolic factorisation
//! reused while the pattern repeats) and BiCGSTAB (van der Vorst 1992) with ILU(0), Jacobi or no
//! preconditioner.
//!
//! The BiCGSTAB kernels work on a compact copy of the pattern (u32 columns; the ILU(0) factors split into
//! L rows in forward order and U rows in backward order, so each triangular sweep reads its arrays front to
//! back). Every sum runs over fixed lanes: a sparse row over 4 accumulators (entry k into lane k mod 4), a
//! dense inner product over 8, combined pairwise; with [`LinearSolver::set_parallel`] the matrix–vector
//! products split their rows over the rayon pool in fixed blocks. No sum depends on the split, so results
//! are the same for every thread count. Imports std, rayon, faer and thiserror only.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::linalg::LuError;
use faer::sparse::{FaerError, SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};
use rayon::prelude::*;

use crate::core::coarse_space::{clear_with_room, CoarseSpace};

/// Most LU solves per call: one solve plus up to two steps of iterative refinement
/// x ← x + (DA)⁻¹ D (b − A x), used only when the first solve misses `rtol`.
const LU_MAX_SOLVES: u32 = 3;

/// A BiCGSTAB inner product (u, w) counts as zero when |(u, w)| ≤ ε ‖u‖ ‖w‖, i.e. the cosine of the angle
/// between the vectors is below rounding.
const BREAKDOWN_COSINE: f64 = f64::EPSILON;

/// Rows per task of a parallel matrix–vector product.
const PAR_ROWS: usize = 512;

/// Sparse row sum Σ_k v_k x[c_k] over 4 lanes (entry k into lane k mod 4), combined (l0 + l1) + (l2 + l3).
#[inline(always)]
fn row_dot(cols: &[u32], vals: &[f64], x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut cc = cols.chunks_exact(4);
    let mut vc = vals.chunks_exact(4);
    for (c, v) in (&mut cc).zip(&mut vc) {
        for l in 0..4 {
            acc[l] += v[l] * x[c[l] as usize];
        }
    }
    for (l, (&c, &v)) in cc.remainder().iter().zip(vc.remainder()).enumerate() {
        acc[l] += v * x[c as usize];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Puts a row of (column, value) pairs in canonical form in place: sorted by column, pairs with the same
/// column summed in increasing order of value (so the sum does not depend on the order they came in).
/// Returns the number of pairs left at the front of `row`. In place and allocation-free.
pub fn canonical_row(row: &mut [(usize, f64)]) -> usize {
    // An insertion sort: a row is a few dozen pairs in a few ascending runs (the neighbour list's cell
    // order), where it moves few pairs and beats the library sort. The order is total (a tie is two equal
    // pairs), so any sort gives the same row.
    let before =
        |a: &(usize, f64), b: &(usize, f64)| a.0 < b.0 || (a.0 == b.0 && a.1.total_cmp(&b.1).is_lt());
    for k in 1..row.len() {
        let e = row[k];
        let mut m = k;
        while m > 0 && before(&e, &row[m - 1]) {
            row[m] = row[m - 1];
            m -= 1;
        }
        row[m] = e;
    }
    let mut w = 0;
    for r in 0..row.len() {
        if w > 0 && row[w - 1].0 == row[r].0 {
            row[w - 1].1 += row[r].1;
        } else {
            row[w] = row[r];
            w += 1;
        }
    }
    w
}

/// Square or rectangular sparse matrix in compressed sparse row form.
///
/// Row i holds the entries `col_indices[k], values[k]` for `k` in `row_offsets[i]..row_offsets[i + 1]`,
/// sorted by column with no repeated column. Explicit zeros are kept, so a pattern assembled from the same
/// neighbour pairs stays the same pattern whatever the values.
#[derive(Clone, Debug)]
pub struct CsrMatrix {
    n_cols: usize,
    row_offsets: Vec<usize>,
    col_indices: Vec<usize>,
    values: Vec<f64>,
    /// The row being pushed, sorted here before it is appended.
    row_scratch: Vec<(usize, f64)>,
}

impl PartialEq for CsrMatrix {
    fn eq(&self, other: &Self) -> bool {
        self.n_cols == other.n_cols
            && self.row_offsets == other.row_offsets
            && self.col_indices == other.col_indices
            && self.values == other.values
    }
}

impl Default for CsrMatrix {
    fn default() -> Self {
        Self::new(0)
    }
}

impl CsrMatrix {
    /// Empty matrix (zero rows) whose rows will have `n_cols` columns.
    pub fn new(n_cols: usize) -> Self {
        Self::with_capacity(n_cols, 0, 0)
    }

    /// Empty matrix with room for `rows` rows and `nnz` stored entries before reallocating.
    pub fn with_capacity(n_cols: usize, rows: usize, nnz: usize) -> Self {
        let mut row_offsets = Vec::with_capacity(rows + 1);
        row_offsets.push(0);
        Self {
            n_cols,
            row_offsets,
            col_indices: Vec::with_capacity(nnz),
            values: Vec::with_capacity(nnz),
            row_scratch: Vec::new(),
        }
    }

    /// Removes every row and sets the column count, keeping the allocated capacity: re-filling with a
    /// matrix no larger (in rows, stored entries and longest row) than any before does not reallocate.
    pub fn clear(&mut self, n_cols: usize) {
        self.n_cols = n_cols;
        self.row_offsets.clear();
        self.row_offsets.push(0);
        self.col_indices.clear();
        self.values.clear();
    }

    /// Appends the next row from `(column, value)` pairs in any order. Pairs with the same column are
    /// summed in increasing order of value, so the sum does not depend on the order they were pushed in.
    ///
    /// # Panics
    /// If a column is `>= n_cols`.
    pub fn push_row<I: IntoIterator<Item = (usize, f64)>>(&mut self, entries: I) {
        self.row_scratch.clear();
        for (col, value) in entries {
            assert!(col < self.n_cols, "column {col} out of range for {} columns", self.n_cols);
            self.row_scratch.push((col, value));
        }
        let len = canonical_row(&mut self.row_scratch);
        for &(col, value) in &self.row_scratch[..len] {
            self.col_indices.push(col);
            self.values.push(value);
        }
        self.row_offsets.push(self.col_indices.len());
    }

    /// Appends rows already in the form [`canonical_row`] gives (sorted by column, no repeated column):
    /// row r is the next `lengths[r]` pairs of `entries`. The same matrix as pushing each row with
    /// [`CsrMatrix::push_row`], without its sort; lets callers canonicalise rows in parallel.
    ///
    /// # Panics
    /// If a column is `>= n_cols`, a row is not sorted with distinct columns, or the lengths do not add
    /// up to `entries.len()`.
    pub fn extend_canonical_rows(&mut self, entries: &[(usize, f64)], lengths: &[u32]) {
        let (base, mut k) = (self.col_indices.len(), 0);
        for &len in lengths {
            let row = &entries[k..k + len as usize];
            k += len as usize;
            if let Some(&(last, _)) = row.last() {
                assert!(last < self.n_cols, "column {last} out of range for {} columns", self.n_cols);
            }
            assert!(row.windows(2).all(|w| w[0].0 < w[1].0), "row not sorted by distinct columns");
            self.row_offsets.push(base + k);
        }
        assert_eq!(k, entries.len(), "row lengths do not cover the entries");
        self.col_indices.extend(entries.iter().map(|e| e.0));
        self.values.extend(entries.iter().map(|e| e.1));
    }

    /// Number of rows pushed so far.
    pub fn n_rows(&self) -> usize {
        self.row_offsets.len() - 1
    }

    /// Number of columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    /// Number of stored entries (explicit zeros included).
    pub fn nnz(&self) -> usize {
        self.col_indices.len()
    }

    /// Row offsets, length `n_rows + 1`, starting at 0.
    pub fn row_offsets(&self) -> &[usize] {
        &self.row_offsets
    }

    /// Column index of each stored entry, sorted within each row.
    pub fn col_indices(&self) -> &[usize] {
        &self.col_indices
    }

    /// Value of each stored entry.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Values, to change them in place while keeping the pattern.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// Columns and values of row `i`.
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let range = self.row_offsets[i]..self.row_offsets[i + 1];
        (&self.col_indices[range.clone()], &self.values[range])
    }

    /// Allocated room as (rows, stored entries, entries of one row).
    pub fn capacity(&self) -> (usize, usize, usize) {
        let nnz = self.col_indices.capacity().min(self.values.capacity());
        (self.row_offsets.capacity() - 1, nnz, self.row_scratch.capacity())
    }

    /// The connected components of a square matrix's pattern (i and j joined when a_ij or a_ji is stored),
    /// and the one least anchored to what the system left out: for each component C the anchoring is
    /// Σ_{i∈C} |Σ_j a_ij| / Σ_{i∈C} |a_ii|. Rows that approximate a Laplacian or a Neumann condition sum to
    /// zero unless a neighbour's value was moved to the right-hand side (a free-surface particle at p = 0),
    /// so a component with anchoring 0 is singular (p fixed only up to a constant) and one with a tiny
    /// anchoring is nearly so. For the message of a failed solve; allocates.
    pub fn least_anchored_component(&self) -> Option<AnchoredComponent> {
        let n = self.n_rows();
        assert_eq!(n, self.n_cols, "not square");
        if n == 0 {
            return None;
        }
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        let mut parent: Vec<usize> = (0..n).collect();
        for i in 0..n {
            for &j in self.row(i).0 {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
        let mut sums = vec![(0.0f64, 0.0f64); n]; // (Σ |row sum|, Σ |diagonal|) per root
        let mut roots = Vec::with_capacity(n);
        for i in 0..n {
            let r = root(&mut parent, i);
            roots.push(r);
            sums[r].0 += self.row(i).1.iter().sum::<f64>().abs();
            sums[r].1 += self.abs_diagonal(i);
        }
        let components = (0..n).filter(|&i| roots[i] == i).count();
        let anchoring = |r: usize| if sums[r].1 > 0.0 { sums[r].0 / sums[r].1 } else { f64::INFINITY };
        let worst =
            (0..n).filter(|&i| roots[i] == i).min_by(|&a, &b| anchoring(a).total_cmp(&anchoring(b)))?;
        Some(AnchoredComponent {
            rows: (0..n).filter(|&i| roots[i] == worst).collect(),
            anchoring: anchoring(worst),
            components,
        })
    }

    /// The row whose |a_ii| is smallest against its largest |a_ij|, with that ratio (0 for a row without a
    /// stored diagonal); None for no rows. For the message of a failed solve.
    pub fn weakest_diagonal(&self) -> Option<(usize, f64)> {
        (0..self.n_rows())
            .map(|i| {
                let big = self.row(i).1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                (i, if big > 0.0 { self.abs_diagonal(i) / big } else { 0.0 })
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// |a_ii|, 0 if not stored.
    fn abs_diagonal(&self, i: usize) -> f64 {
        diagonal_position(self, i).map_or(0.0, |k| self.values[k].abs())
    }

    /// y = A x.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n_cols, "x has the wrong length");
        assert_eq!(y.len(), self.n_rows(), "y has the wrong length");
        for (i, y_i) in y.iter_mut().enumerate() {
            let (cols, vals) = self.row(i);
            *y_i = cols.iter().zip(vals).map(|(&j, &a_ij)| a_ij * x[j]).sum();
        }
    }
}

/// What [`CsrMatrix::least_anchored_component`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct AnchoredComponent {
    /// The rows of the least anchored component, ascending.
    pub rows: Vec<usize>,
    /// Σ |row sum| / Σ |diagonal| over those rows (0: singular for zero-sum rows).
    pub anchoring: f64,
    /// Number of connected components of the whole matrix.
    pub components: usize,
}

/// Preconditioner M ≈ A of BiCGSTAB, built from the row-scaled matrix DA.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preconditioner {
    /// Incomplete LU with the pattern of A (no fill): L unit lower and U upper triangular with
    /// (LU)_ij = a_ij wherever a_ij is stored (Saad 2003, Alg. 10.4). Exact for triangular and tridiagonal A.
    Ilu0,
    /// M = diag((DA)_ii). With the default row scaling this is the identity on rows whose diagonal is
    /// their largest entry, so it acts only on the other rows (and on signs).
    Jacobi,
    /// M = I.
    None,
}

/// Which solver [`LinearSolver::solve`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    /// faer's sparse LU with partial pivoting and a COLAMD column ordering, `Par::Seq`, of DA converted to
    /// CSC each call. The symbolic factorisation (COLAMD included) is reused while the CSR pattern equals
    /// the previous call's (checked by comparing offsets and indices); the numeric one is redone each call
    /// that needs a solve. Allocates inside faer (symbolic and numeric factors).
    SparseLu,
    /// Preconditioned BiCGSTAB (van der Vorst 1992). Allocates nothing after the first call at a size.
    Bicgstab {
        /// Preconditioner, factored once per call.
        preconditioner: Preconditioner,
    },
}

/// Knobs of [`LinearSolver::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams {
    /// Solver. Default [`SolverKind::SparseLu`] (method.md §10: LU for N ≲ 10⁴).
    pub kind: SolverKind,
    /// Converged when ‖D(b − A x)‖₂ ≤ rtol ‖D b‖₂, D the row scaling (identity if off). Default 1e-8.
    pub rtol: f64,
    /// Most BiCGSTAB iterations; for LU, most solves (capped at 3: one plus two refinement steps).
    /// Default 1000.
    pub max_iters: u32,
    /// Row scaling D = diag(1 / max_j |a_ij|): every row of DA has largest entry 1 in magnitude. Chosen over
    /// 1/|a_ii| because it is defined for every non-zero row, even where the diagonal is small. Default true.
    pub row_scaling: bool,
    /// BiCGSTAB: keep the preconditioner the last BiCGSTAB call built instead of building one from this
    /// matrix, if it is of the same kind and size. The caller asserts that the unknowns are the same and in
    /// the same order (the same system, or the next time step's with the same unknowns); M then
    /// approximates an earlier DA, which changes the iteration count, not the tolerance met. Ignored by LU.
    /// Default false.
    pub reuse_preconditioner: bool,
    /// BiCGSTAB with ILU(0): factor DA in this many diagonal blocks of consecutive rows (about as many
    /// stored entries each), dropping the entries that couple blocks (block Jacobi). The blocks are factored
    /// and applied in parallel when the solver is parallel, and the result does not depend on the thread
    /// count; more blocks is a weaker preconditioner (more iterations). 1 is plain ILU(0). Default 1.
    pub ilu_blocks: u32,
    /// BiCGSTAB with ILU(0): the relaxed modified ILU(0), MILU(ω) (Saad 2003, §10.3.5). The fill that ILU(0)
    /// drops from row i (within its block) is added, times ω, to u_ii; at ω = 1 every row sum of LU is that
    /// of DA (within the block), so M·1 = DA·1. In [0, 1]; 0 is plain ILU(0), bit for bit. Default 0.
    pub ilu_modified: f64,
    /// BiCGSTAB: two-level correction of the preconditioner by a coarse space of aggregates of unknowns
    /// (see [`CoarseCorrection`]). Default off.
    pub coarse_correction: CoarseCorrection,
    /// Strength threshold of the aggregation: j is a strong neighbour of i, and may join its aggregate,
    /// when |(DA)_ij| ≥ this times the largest off-diagonal |(DA)_ik| of row i. In [0, 1]; smaller gives
    /// fewer, larger aggregates. Default 0.25.
    pub coarse_strength: f64,
}

/// Two-level correction of the BiCGSTAB preconditioner M (ILU(0), Jacobi or none) by a coarse space:
/// Q = P A_c⁻¹ Pᵀ, P the piecewise-constant prolongation from aggregates of unknowns built from DA by plain
/// aggregation, A_c = Pᵀ DA P factored by a banded LU (Vaněk, Mandel & Brezina 1996; Saad 2003, §13). M
/// damps the error at the particle scale, Q its smooth part, which M alone removes slowly; the iterations
/// fall by a factor 2–10 on the pressure systems (docs/experiments.md, "Speed of the projection step").
/// Serial and in a fixed order: the result does not depend on the thread count. If A_c has a pivot too
/// small for the unpivoted banded LU, the correction is off for that system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CoarseCorrection {
    /// M alone.
    #[default]
    Off,
    /// Additive: z = M⁻¹ y + Q y.
    Additive,
    /// Multiplicative, M first: z₁ = M⁻¹ y, z = z₁ + Q (y − DA z₁); one more product by DA per
    /// application.
    FineFirst,
    /// Multiplicative, Q first: z₁ = Q y, z = z₁ + M⁻¹ (y − DA z₁), with DA z₁ from DA·P (no product by
    /// DA).
    CoarseFirst,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            kind: SolverKind::SparseLu,
            rtol: 1e-8,
            max_iters: 1000,
            row_scaling: true,
            reuse_preconditioner: false,
            ilu_blocks: 1,
            ilu_modified: 0.0,
            coarse_correction: CoarseCorrection::Off,
            coarse_strength: 0.25,
        }
    }
}

/// What a successful solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo {
    /// BiCGSTAB iterations, or LU solves (1, or 2–3 with refinement); 0 if the initial guess already met
    /// the tolerance.
    pub iterations: u32,
    /// True residual of the unscaled system, ‖b − A x‖₂ / ‖b‖₂, computed at the end.
    pub rel_residual: f64,
    /// ‖D(b − A x)‖₂ / ‖D b‖₂, the quantity compared with `rtol`.
    pub scaled_rel_residual: f64,
    /// Solver used.
    pub kind: SolverKind,
}

/// Why a solve failed. On every error `x` is finite: the last iterate, or the initial guess if an iterate
/// was not finite.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The tolerance was not met within `max_iters`; residuals as in [`SolveInfo`].
    #[error(
        "no convergence after {iterations} iterations: relative residual {rel_residual:.3e} \
         (row-scaled {scaled_rel_residual:.3e})"
    )]
    NoConvergence { iterations: u32, rel_residual: f64, scaled_rel_residual: f64 },
    /// The matrix, or a preconditioner built from it, is singular. `index` is the row for a zero row, a
    /// zero ILU(0) pivot or Jacobi diagonal; the elimination step for a structurally singular LU; the
    /// first non-finite entry of the LU solution when a pivot is zero in value only.
    #[error("singular system: {what} at index {index}")]
    Singular { index: usize, what: &'static str },
    /// BiCGSTAB could not continue: an inner product `what` vanished at the first iteration after a
    /// (re)start, where restarting cannot help.
    #[error("bicgstab breakdown at iteration {iterations}: {what} = {value:.3e}")]
    Breakdown { iterations: u32, what: &'static str, value: f64 },
    /// NaN or infinity in the input (`what` is "matrix", "right-hand side" or "initial guess") or in the
    /// computed solution.
    #[error("non-finite value in the {what} at index {index}")]
    NotFinite { what: &'static str, index: usize },
    /// faer failed for another reason (out of memory, index overflow).
    #[error("sparse lu failed: {0}")]
    Faer(FaerError),
}

/// Row scaling D and the scaled system DA, Db.
#[derive(Default)]
struct RowScaling {
    /// d_i = 1 / max_j |a_ij| (or 1 when scaling is off).
    d: Vec<f64>,
    /// d_i a_ij, in the CSR order of A.
    values: Vec<f64>,
}

/// BiCGSTAB vectors, length n, and the initial guess (restored if the iterate is not finite).
#[derive(Default)]
struct Krylov {
    x_initial: Vec<f64>,
    r: Vec<f64>,
    r_hat: Vec<f64>,
    p: Vec<f64>,
    p_hat: Vec<f64>,
    v: Vec<f64>,
    s: Vec<f64>,
    s_hat: Vec<f64>,
    t: Vec<f64>,
    /// Unscaled residual b − A x of the last `scaled_residual`.
    res: Vec<f64>,
    /// Scratch of the two-level preconditioner: two fine vectors and a coarse one.
    w: Vec<f64>,
    w2: Vec<f64>,
    c: Vec<f64>,
}

/// What a built preconditioner was built with: kind, size, ILU(0) block count, the bits of MILU's ω, and
/// the coarse correction with the bits of its strength.
type PreconditionerKey = (Preconditioner, usize, u32, u64, (CoarseCorrection, u64));

/// Factored preconditioner of DA.
#[derive(Default)]
struct PreconditionerFactors {
    /// ILU(0), one factorisation per diagonal block of rows (block Jacobi; one block is plain ILU(0)).
    /// Only the first `ilu_blocks` entries are in use; the rest keep their storage for a later call.
    ilu: Vec<IluBlock>,
    /// Blocks of the current ILU(0) factorisation.
    ilu_blocks: usize,
    /// Jacobi: 1 / (DA)_ii.
    inv_diag: Vec<f64>,
    /// Two-level correction and its mode (off when the last build had none).
    coarse: CoarseSpace,
    coarse_mode: CoarseCorrection,
}

/// ILU(0) of one diagonal block, rows and columns `r0..r1` of DA; entries coupling it to other blocks are
/// dropped. Positions are local: entry k of the block is CSR entry `offsets[r0] + k`, column c is `c − r0`.
#[derive(Default)]
struct IluBlock {
    r0: usize,
    r1: usize,
    /// The block's CSR values (then 8 spare slots): strict lower part L (unit diagonal implied), the rest U.
    values: Vec<f64>,
    /// Per row: first entry inside the block, the diagonal, one past the last entry inside the block.
    lo: Vec<u32>,
    diag: Vec<u32>,
    hi: Vec<u32>,
    /// Column → position in the current row, a spare slot elsewhere (factorisation only).
    position_of_col: Vec<u32>,
    /// For the sweeps: row i of L (strict lower part) at `l_off[i]..l_off[i + 1]` of `l_cols`, `l_vals`;
    /// row n − 1 − q of U (strict upper part) at `u_off[q]..u_off[q + 1]` of `u_cols`, `u_vals`; 1/u_ii
    /// in `u_inv_diag` (a multiply in the backward sweep's dependency chain, not a division). Local
    /// indices.
    l_off: Vec<u32>,
    l_cols: Vec<u32>,
    l_vals: Vec<f64>,
    u_off: Vec<u32>,
    u_cols: Vec<u32>,
    u_vals: Vec<f64>,
    u_inv_diag: Vec<f64>,
}

/// faer LU state kept between calls.
#[derive(Default)]
struct SparseLuCache {
    /// CSR pattern of the matrix the symbolic factorisation was made for.
    pattern_row_offsets: Vec<usize>,
    pattern_col_indices: Vec<usize>,
    /// CSC of DA: column pointers, row indices, values, and the CSR position of each CSC entry.
    csc_col_ptr: Vec<usize>,
    csc_row_idx: Vec<usize>,
    csc_values: Vec<f64>,
    csc_from_csr: Vec<usize>,
    symbolic: Option<SymbolicLu<usize>>,
    numeric: NumericLu<usize, f64>,
    workspace: Option<MemBuffer>,
    workspace_req: StackReq,
}

/// Solver for A x = b holding every scratch vector and the LU factorisation, created once and reused
/// each time step.
#[derive(Default)]
pub struct LinearSolver {
    /// Columns of the matrix being solved, as u32 (the BiCGSTAB kernels' copy of the pattern).
    cols: Vec<u32>,
    /// Split the matrix–vector products over the rayon pool.
    parallel: bool,
    scaling: RowScaling,
    krylov: Krylov,
    factors: PreconditionerFactors,
    /// Kind, size, ILU(0) block count, the bits of MILU's ω and the coarse correction with the bits of its
    /// strength of the preconditioner in `factors`, if one was built.
    factored: Option<PreconditionerKey>,
    /// Preconditioners built so far (reused ones not counted).
    preconditioner_builds: u64,
    lu: SparseLuCache,
    symbolic_factorisations: u64,
}

impl LinearSolver {
    /// Solver with no scratch allocated yet; the first call sizes it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Split the matrix–vector products of BiCGSTAB and of the residual over the current rayon pool (in
    /// fixed blocks of rows: the result does not change). Off by default.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// Best-of-`reps` seconds of the BiCGSTAB kernels on `a`: (row scaling and the u32 pattern, ILU(0)
    /// factorisation, one ILU(0) application, one matrix–vector product, the coarse space's build at
    /// strength 0.25, one application of its coarse step (`CoarseCorrection::CoarseFirst` before M)). For
    /// the projection benchmark (examples/projection_bench.rs).
    #[doc(hidden)]
    pub fn kernel_timings(&mut self, a: &CsrMatrix, reps: usize) -> [f64; 6] {
        let n = a.n_rows();
        self.krylov.resize(n);
        self.krylov.r.iter_mut().enumerate().for_each(|(i, r)| *r = (i as f64 * 0.37).sin());
        let mut best = [f64::INFINITY; 6];
        for _ in 0..reps {
            let t = std::time::Instant::now();
            self.scaling.fill(a, true).expect("non-zero rows");
            self.cols.clear();
            self.cols.extend(a.col_indices().iter().map(|&c| c as u32));
            best[0] = best[0].min(t.elapsed().as_secs_f64());
            let t = std::time::Instant::now();
            self.factors
                .factor(a, &self.cols, &self.scaling.values, Preconditioner::Ilu0, 1, 0.0, false)
                .expect("ilu(0)");
            self.factors.coarse_mode = CoarseCorrection::Off;
            let strength = SolverParams::default().coarse_strength;
            self.factored =
                Some((Preconditioner::Ilu0, n, 1, 0, (CoarseCorrection::Off, strength.to_bits())));
            best[1] = best[1].min(t.elapsed().as_secs_f64());
            let t = std::time::Instant::now();
            self.factors.apply(Preconditioner::Ilu0, &self.krylov.r, &mut self.krylov.p_hat, false);
            best[2] = best[2].min(t.elapsed().as_secs_f64());
            let ops = Ops { a, cols: &self.cols, parallel: self.parallel };
            let t = std::time::Instant::now();
            ops.scaled_mul_vec(&self.scaling.values, &self.krylov.p_hat, &mut self.krylov.v);
            best[3] = best[3].min(t.elapsed().as_secs_f64());
            let t = std::time::Instant::now();
            let built =
                self.factors.coarse.build(a.row_offsets(), &self.cols, &self.scaling.values, strength);
            best[4] = best[4].min(t.elapsed().as_secs_f64());
            if built {
                let k = &mut self.krylov;
                k.c.resize(self.factors.coarse.len(), 0.0);
                let t = std::time::Instant::now();
                self.factors.coarse.correct_first(&k.r, &mut k.p_hat, &mut k.w, &mut k.c);
                best[5] = best[5].min(t.elapsed().as_secs_f64());
            }
        }
        best
    }

    /// How many BiCGSTAB preconditioners were built so far (calls that reused one do not count).
    pub fn preconditioner_builds(&self) -> u64 {
        self.preconditioner_builds
    }

    /// How many symbolic LU factorisations were computed so far (one per change of pattern).
    pub fn symbolic_factorisations(&self) -> u64 {
        self.symbolic_factorisations
    }

    /// Solves A x = b. On entry `x` is the initial guess (warm start: the previous step's pressure); on
    /// success it meets ‖D(b − A x)‖₂ ≤ rtol ‖D b‖₂. A zero `b` gives x = 0 at once. A system singular up
    /// to a constant (enclosed cavity, method.md §10) must be pinned by the caller first.
    ///
    /// The BiCGSTAB path allocates nothing once the solver has seen a matrix at least as large (rows and
    /// stored entries); the LU path allocates inside faer.
    ///
    /// # Panics
    /// If A is not square or `b`, `x` do not have its size.
    pub fn solve(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        params: &SolverParams,
    ) -> Result<SolveInfo, SolveError> {
        let n = a.n_rows();
        assert_eq!(a.n_cols(), n, "matrix is not square");
        assert_eq!(b.len(), n, "right-hand side has the wrong length");
        assert_eq!(x.len(), n, "initial guess has the wrong length");
        assert!(n <= u32::MAX as usize, "more than u32::MAX unknowns");
        check_finite(a.values(), "matrix")?;
        check_finite(b, "right-hand side")?;
        check_finite(x, "initial guess")?;
        self.krylov.resize(n);
        self.krylov.x_initial.copy_from_slice(x);
        let b_norm = norm(b);
        if b_norm == 0.0 {
            x.fill(0.0);
            return Ok(SolveInfo {
                iterations: 0,
                rel_residual: 0.0,
                scaled_rel_residual: 0.0,
                kind: params.kind,
            });
        }

        self.scaling.fill(a, params.row_scaling)?;
        self.cols.clear();
        self.cols.extend(a.col_indices().iter().map(|&c| c as u32));
        let d = &self.scaling.d;
        let scaled_b_norm = norm_scaled(d, b);
        let tol = params.rtol * scaled_b_norm;
        let iterations = match params.kind {
            SolverKind::SparseLu => self.sparse_lu_solves(a, b, x, tol, params.max_iters)?,
            SolverKind::Bicgstab { preconditioner } => {
                let blocks = params.ilu_blocks.max(1);
                let omega = params.ilu_modified;
                assert!((0.0..=1.0).contains(&omega), "ilu_modified must be in [0, 1], not {omega}");
                let strength = params.coarse_strength;
                assert!((0.0..=1.0).contains(&strength), "coarse_strength must be in [0, 1], not {strength}");
                let coarse = (params.coarse_correction, strength.to_bits());
                let key = Some((preconditioner, n, blocks, omega.to_bits(), coarse));
                let keep = params.reuse_preconditioner && self.factored == key;
                if !keep {
                    self.factored = None;
                    let (values, par) = (&self.scaling.values, self.parallel);
                    self.factors.factor(
                        a,
                        &self.cols,
                        values,
                        preconditioner,
                        blocks as usize,
                        omega,
                        par,
                    )?;
                    self.factored = key;
                    self.preconditioner_builds += 1;
                    self.factors.coarse_mode = CoarseCorrection::Off;
                    if params.coarse_correction != CoarseCorrection::Off
                        && self.factors.coarse.build(a.row_offsets(), &self.cols, values, strength)
                    {
                        self.factors.coarse_mode = params.coarse_correction;
                        // with room (n_c varies from step to step), so that warm steps do not allocate
                        let n_c = self.factors.coarse.len();
                        clear_with_room(&mut self.krylov.c, n_c);
                        self.krylov.c.resize(n_c, 0.0);
                    }
                }
                bicgstab(
                    &Ops { a, cols: &self.cols, parallel: self.parallel },
                    &self.scaling,
                    &self.factors,
                    preconditioner,
                    &mut self.krylov,
                    b,
                    x,
                    tol,
                    params.max_iters,
                )?
            }
        };
        if let Err(e) = check_finite(x, "solution") {
            x.copy_from_slice(&self.krylov.x_initial);
            return Err(e);
        }

        let ops = Ops { a, cols: &self.cols, parallel: self.parallel };
        let (residual, scaled_residual) = ops.scaled_residual(&self.scaling.d, b, x, &mut self.krylov);
        let rel_residual = residual / b_norm;
        let scaled_rel_residual = scaled_residual / scaled_b_norm;
        if scaled_residual <= tol {
            Ok(SolveInfo { iterations, rel_residual, scaled_rel_residual, kind: params.kind })
        } else {
            Err(SolveError::NoConvergence { iterations, rel_residual, scaled_rel_residual })
        }
    }

    /// x ← x + (DA)⁻¹ D(b − A x) until the tolerance is met or `min(max_iters, 3)` solves were made;
    /// factors only if a solve is needed. Returns the number of solves.
    fn sparse_lu_solves(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iters: u32,
    ) -> Result<u32, SolveError> {
        let n = a.n_rows();
        let max_solves = max_iters.min(LU_MAX_SOLVES);
        let mut solves = 0;
        loop {
            let ops = Ops { a, cols: &self.cols, parallel: self.parallel };
            let (_, r_norm) = ops.scaled_residual(&self.scaling.d, b, x, &mut self.krylov);
            if r_norm <= tol || solves >= max_solves {
                return Ok(solves);
            }
            if solves == 0 {
                self.factor_lu(a)?;
            }
            let lu = &mut self.lu;
            let symbolic = lu.symbolic.as_ref().expect("factor_lu sets the symbolic factorisation");
            let stack = MemStack::new(lu.workspace.as_mut().expect("factor_lu sizes the workspace"));
            let r = &mut self.krylov.r;
            LuRef::new_unchecked(symbolic, &lu.numeric).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(r, n, 1),
                Par::Seq,
                stack,
            );
            // A pivot that is zero in value (not in pattern) passes faer and shows as inf/NaN here.
            if let Some(index) = r.iter().position(|v| !v.is_finite()) {
                return Err(SolveError::Singular {
                    index,
                    what: "non-finite sparse lu solution (zero pivot)",
                });
            }
            x.iter_mut().zip(r.iter()).for_each(|(x_i, delta_i)| *x_i += delta_i);
            solves += 1;
        }
    }

    /// Numeric LU of DA, after a symbolic one if the CSR pattern differs from the last one factored.
    fn factor_lu(&mut self, a: &CsrMatrix) -> Result<(), SolveError> {
        let n = a.n_rows();
        let lu = &mut self.lu;
        let same_pattern = lu.symbolic.is_some()
            && lu.pattern_row_offsets == a.row_offsets()
            && lu.pattern_col_indices == a.col_indices();
        if !same_pattern {
            lu.symbolic = None;
            // isphr fix: faer 0.24 keeps the previous size's L/U column pointers in a reused NumericLu and
            // panics in the solve when the system shrinks (col_ptr.len() = 817 vs n + 1 = 814); start afresh
            lu.numeric = NumericLu::new();
            transpose_pattern(a, &mut lu.csc_col_ptr, &mut lu.csc_row_idx, &mut lu.csc_from_csr);
            let pattern = SymbolicSparseColMatRef::new_checked(n, n, &lu.csc_col_ptr, None, &lu.csc_row_idx);
            lu.symbolic = Some(factorize_symbolic_lu(pattern, Default::default()).map_err(SolveError::Faer)?);
            lu.pattern_row_offsets.clear();
            lu.pattern_row_offsets.extend_from_slice(a.row_offsets());
            lu.pattern_col_indices.clear();
            lu.pattern_col_indices.extend_from_slice(a.col_indices());
            self.symbolic_factorisations += 1;
        }
        let symbolic = lu.symbolic.as_ref().expect("set above");

        lu.csc_values.clear();
        lu.csc_values.extend(lu.csc_from_csr.iter().map(|&k| self.scaling.values[k]));
        let req = symbolic
            .factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        if lu.workspace.is_none() || lu.workspace_req.or(req) != lu.workspace_req {
            lu.workspace_req = lu.workspace_req.or(req);
            lu.workspace = Some(
                MemBuffer::try_new(lu.workspace_req)
                    .map_err(|_| FaerError::OutOfMemory)
                    .map_err(SolveError::Faer)?,
            );
        }
        let stack = MemStack::new(lu.workspace.as_mut().expect("sized above"));
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &lu.csc_col_ptr, None, &lu.csc_row_idx);
        let da = SparseColMatRef::new(pattern, &lu.csc_values);
        match symbolic.factorize_numeric_lu(&mut lu.numeric, da, Par::Seq, stack, Default::default()) {
            Ok(_) => Ok(()),
            Err(LuError::SymbolicSingular { index }) => {
                Err(SolveError::Singular { index, what: "no pivot in sparse lu (structurally singular)" })
            }
            Err(LuError::Generic(e)) => Err(SolveError::Faer(e)),
        }
    }
}

impl RowScaling {
    /// d_i = 1 / max_j |a_ij| (1 if `row_scaling` is off) and d_i a_ij; a row with no non-zero is singular.
    fn fill(&mut self, a: &CsrMatrix, row_scaling: bool) -> Result<(), SolveError> {
        self.d.resize(a.n_rows(), 0.0);
        self.values.resize(a.nnz(), 0.0);
        for i in 0..a.n_rows() {
            let range = a.row_offsets()[i]..a.row_offsets()[i + 1];
            let row_max = a.values()[range.clone()].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            if row_max == 0.0 {
                return Err(SolveError::Singular { index: i, what: "zero row" });
            }
            let d_i = if row_scaling { 1.0 / row_max } else { 1.0 };
            self.d[i] = d_i;
            for k in range {
                self.values[k] = d_i * a.values()[k];
            }
        }
        Ok(())
    }
}

impl Krylov {
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.x_initial,
            &mut self.r,
            &mut self.r_hat,
            &mut self.p,
            &mut self.p_hat,
            &mut self.v,
            &mut self.s,
            &mut self.s_hat,
            &mut self.t,
            &mut self.res,
            &mut self.w,
            &mut self.w2,
        ] {
            v.resize(n, 0.0);
        }
    }
}

impl PreconditionerFactors {
    /// Builds M from the scaled values `da` (CSR order of `a`); ILU(0) in `blocks` diagonal blocks of rows
    /// (as many stored entries each as the rows allow), MILU(ω) if `omega` > 0, factored in parallel if
    /// `parallel`.
    #[allow(clippy::too_many_arguments)]
    fn factor(
        &mut self,
        a: &CsrMatrix,
        cols32: &[u32],
        da: &[f64],
        kind: Preconditioner,
        blocks: usize,
        omega: f64,
        parallel: bool,
    ) -> Result<(), SolveError> {
        let n = a.n_rows();
        match kind {
            Preconditioner::None => Ok(()),
            Preconditioner::Jacobi => {
                self.inv_diag.resize(n, 0.0);
                for i in 0..n {
                    let a_ii = diagonal_position(a, i).map_or(0.0, |k| da[k]);
                    if a_ii == 0.0 {
                        return Err(SolveError::Singular {
                            index: i,
                            what: "zero diagonal (jacobi preconditioner)",
                        });
                    }
                    self.inv_diag[i] = 1.0 / a_ii;
                }
                Ok(())
            }
            Preconditioner::Ilu0 => {
                assert!(a.nnz() + 8 <= u32::MAX as usize, "too many stored entries for u32 positions");
                let blocks = blocks.clamp(1, n.max(1));
                if self.ilu.len() < blocks {
                    self.ilu.resize_with(blocks, IluBlock::default);
                }
                // block b starts at the first row whose entries begin at or after b/blocks of them
                let offsets = a.row_offsets();
                let nnz = a.nnz();
                let mut r0 = 0;
                for (b, block) in self.ilu[..blocks].iter_mut().enumerate() {
                    let r1 = if b + 1 == blocks {
                        n
                    } else {
                        let target = (b + 1) * nnz / blocks;
                        offsets.partition_point(|&o| o < target).clamp(r0, n)
                    };
                    (block.r0, block.r1) = (r0, r1);
                    r0 = r1;
                }
                self.ilu_blocks = blocks;
                factor_blocks(&mut self.ilu[..blocks], a, cols32, da, omega, parallel)
            }
        }
    }

    /// z = M⁻¹ y, the ILU(0) blocks in parallel if `parallel`.
    fn apply(&self, kind: Preconditioner, y: &[f64], z: &mut [f64], parallel: bool) {
        match kind {
            Preconditioner::None => z.copy_from_slice(y),
            Preconditioner::Jacobi => {
                z.iter_mut().zip(y).zip(&self.inv_diag).for_each(|((z_i, y_i), d)| *z_i = d * y_i)
            }
            Preconditioner::Ilu0 => apply_blocks(&self.ilu[..self.ilu_blocks], y, z, 0, parallel),
        }
    }
}

/// Factors `blocks` (rows set), halving the list over `rayon::join` if `parallel`; the first error in
/// row order wins.
fn factor_blocks(
    blocks: &mut [IluBlock],
    a: &CsrMatrix,
    cols32: &[u32],
    da: &[f64],
    omega: f64,
    parallel: bool,
) -> Result<(), SolveError> {
    if blocks.len() == 1 {
        return blocks[0].factor(a, cols32, da, omega);
    }
    let (left, right) = blocks.split_at_mut(blocks.len() / 2);
    if parallel {
        let (l, r) = rayon::join(
            || factor_blocks(left, a, cols32, da, omega, true),
            || factor_blocks(right, a, cols32, da, omega, true),
        );
        l.and(r)
    } else {
        factor_blocks(left, a, cols32, da, omega, false)?;
        factor_blocks(right, a, cols32, da, omega, false)
    }
}

/// z = M⁻¹ y over `blocks`, whose first row is `first` (rows of `y`, `z` start there).
fn apply_blocks(blocks: &[IluBlock], y: &[f64], z: &mut [f64], first: usize, parallel: bool) {
    if blocks.len() == 1 {
        let b = &blocks[0];
        return b.apply(&y[b.r0 - first..b.r1 - first], &mut z[b.r0 - first..b.r1 - first]);
    }
    let (left, right) = blocks.split_at(blocks.len() / 2);
    let mid = right[0].r0 - first;
    let (y_l, y_r) = y.split_at(mid);
    let (z_l, z_r) = z.split_at_mut(mid);
    if parallel {
        rayon::join(
            || apply_blocks(left, y_l, z_l, first, true),
            || apply_blocks(right, y_r, z_r, first + mid, true),
        );
    } else {
        apply_blocks(left, y_l, z_l, first, false);
        apply_blocks(right, y_r, z_r, first + mid, false);
    }
}

impl IluBlock {
    /// Room in every buffer for the whole system's `rows` and `nnz`, not only this block's share: the
    /// split between the blocks moves from step to step, and buffers sized to a block would grow again
    /// each time it gets a few more rows (the time loop would allocate). One block's buffers then grow
    /// only when the whole system does.
    fn reserve_for(&mut self, rows: usize, nnz: usize) {
        fn room<T>(v: &mut Vec<T>, cap: usize) {
            if v.capacity() < cap {
                v.reserve(cap - v.len());
            }
        }
        room(&mut self.values, nnz + 8);
        for v in [&mut self.l_vals, &mut self.u_vals] {
            room(v, nnz);
        }
        for v in [&mut self.l_cols, &mut self.u_cols] {
            room(v, nnz);
        }
        for v in [&mut self.lo, &mut self.diag, &mut self.hi, &mut self.position_of_col] {
            room(v, rows);
        }
        for v in [&mut self.l_off, &mut self.u_off] {
            room(v, rows + 1);
        }
        room(&mut self.u_inv_diag, rows);
    }

    /// ILU(0) of the block, IKJ order: for each row i and each k < i stored in it and in the block,
    /// l_ik = a_ik / u_kk, then a_ij ← a_ij − l_ik u_kj for the j > k stored in both rows i and k and in
    /// the block. Rows are in canonical form (sorted columns), so a row's entries in the block are one run.
    ///
    /// `position_of_col` points every column c outside row i at one of 8 spare slots past the last entry
    /// (nnz + c mod 8), so the update runs without a branch and consecutive misses rarely wait on each
    /// other's store. Plain ILU(0) (`omega` = 0) never reads the spare slots; MILU(ω) sums them after each
    /// row (slot 0 to 7: the fill row i dropped), adds ω times the sum to u_ii and zeroes them.
    fn factor(&mut self, a: &CsrMatrix, cols32: &[u32], da: &[f64], omega: f64) -> Result<(), SolveError> {
        let (r0, r1) = (self.r0, self.r1);
        let m = r1 - r0;
        self.reserve_for(a.n_rows(), a.nnz());
        let offsets = a.row_offsets();
        let base = offsets[r0];
        let nnz = offsets[r1] - base;
        let cols = &cols32[base..offsets[r1]];
        self.values.clear();
        self.values.extend_from_slice(&da[base..offsets[r1]]);
        self.values.extend([0.0; 8]);
        for v in [&mut self.lo, &mut self.diag, &mut self.hi] {
            v.resize(m, 0);
        }
        for li in 0..m {
            let i = r0 + li;
            let row = &cols[offsets[i] - base..offsets[i + 1] - base];
            let start = (offsets[i] - base) as u32;
            let d = diagonal_position(a, i)
                .ok_or(SolveError::Singular { index: i, what: "zero pivot (ilu(0) preconditioner)" })?;
            self.lo[li] = start + row.partition_point(|&c| (c as usize) < r0) as u32;
            self.diag[li] = (d - base) as u32;
            self.hi[li] = start + row.partition_point(|&c| (c as usize) < r1) as u32;
        }
        let spare = |lc: u32| nnz as u32 + (lc & 7);
        self.position_of_col.clear();
        self.position_of_col.extend((0..m as u32).map(spare));
        let lu = &mut self.values;
        let pos = &mut self.position_of_col;
        let (lo, diag, hi) = (&self.lo, &self.diag, &self.hi);
        let r0_32 = r0 as u32;
        for li in 0..m {
            let row = lo[li] as usize..hi[li] as usize;
            for k in row.clone() {
                pos[(cols[k] - r0_32) as usize] = k as u32;
            }
            for k in lo[li] as usize..diag[li] as usize {
                let c = (cols[k] - r0_32) as usize;
                let l_ic = lu[k] / lu[diag[c] as usize];
                lu[k] = l_ic;
                let upper = diag[c] as usize + 1..hi[c] as usize;
                for (&col, q) in cols[upper.clone()].iter().zip(upper) {
                    let w = pos[(col - r0_32) as usize] as usize;
                    lu[w] -= l_ic * lu[q];
                }
            }
            for k in row {
                let lc = cols[k] - r0_32;
                pos[lc as usize] = spare(lc);
            }
            if omega != 0.0 {
                let mut dropped = 0.0;
                for v in &mut lu[nnz..nnz + 8] {
                    dropped += *v;
                    *v = 0.0;
                }
                lu[diag[li] as usize] += omega * dropped;
            }
            let u_ii = lu[diag[li] as usize];
            if u_ii == 0.0 || !u_ii.is_finite() {
                return Err(SolveError::Singular {
                    index: r0 + li,
                    what: "zero pivot (ilu(0) preconditioner)",
                });
            }
        }
        // the sweeps' copies: L rows forward, U rows backward
        let lu = &self.values;
        for v in [&mut self.l_off, &mut self.u_off] {
            v.clear();
            v.push(0);
        }
        for v in [&mut self.l_cols, &mut self.u_cols] {
            v.clear();
        }
        for v in [&mut self.l_vals, &mut self.u_vals] {
            v.clear();
        }
        self.u_inv_diag.resize(m, 0.0);
        for li in 0..m {
            let lower = lo[li] as usize..diag[li] as usize;
            self.l_cols.extend(cols[lower.clone()].iter().map(|&c| c - r0_32));
            self.l_vals.extend_from_slice(&lu[lower]);
            self.l_off.push(self.l_cols.len() as u32);
        }
        for li in (0..m).rev() {
            let upper = diag[li] as usize + 1..hi[li] as usize;
            self.u_cols.extend(cols[upper.clone()].iter().map(|&c| c - r0_32));
            self.u_vals.extend_from_slice(&lu[upper]);
            self.u_off.push(self.u_cols.len() as u32);
            self.u_inv_diag[li] = 1.0 / lu[diag[li] as usize];
        }
        Ok(())
    }

    /// z = (LU)⁻¹ y on the block's rows: L w = y (unit diagonal), forward; then U z = w, backward, both in z.
    fn apply(&self, y: &[f64], z: &mut [f64]) {
        let n = z.len();
        for i in 0..n {
            let lower = self.l_off[i] as usize..self.l_off[i + 1] as usize;
            z[i] = y[i] - row_dot(&self.l_cols[lower.clone()], &self.l_vals[lower], z);
        }
        for q in 0..n {
            let i = n - 1 - q;
            let upper = self.u_off[q] as usize..self.u_off[q + 1] as usize;
            let sum = row_dot(&self.u_cols[upper.clone()], &self.u_vals[upper], z);
            z[i] = (z[i] - sum) * self.u_inv_diag[i];
        }
    }
}

/// How a BiCGSTAB cycle (from one choice of shadow residual r̂) ended.
enum CycleEnd {
    /// The recursively updated residual met the tolerance or was not finite, or iterations ran out.
    Stopped,
    /// An inner product vanished.
    Breakdown { what: &'static str, value: f64 },
}

/// Right-preconditioned BiCGSTAB (van der Vorst 1992) on DA x = Db. Each cycle starts from the true
/// residual r = D(b − A x) with r̂ = r; it is restarted (new r̂) when the recursive residual meets the
/// tolerance but the true one does not, or after a breakdown that follows some progress. Returns the
/// iteration count.
#[allow(clippy::too_many_arguments)]
fn bicgstab(
    ops: &Ops,
    scaling: &RowScaling,
    factors: &PreconditionerFactors,
    preconditioner: Preconditioner,
    k: &mut Krylov,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iters: u32,
) -> Result<u32, SolveError> {
    let mut iterations = 0;
    loop {
        let (_, r_norm) = ops.scaled_residual(&scaling.d, b, x, k);
        // A non-finite residual ends the solve; `solve` then reports the non-finite solution.
        if r_norm <= tol || iterations >= max_iters || !r_norm.is_finite() {
            return Ok(iterations);
        }
        let cycle_start = iterations;
        match bicgstab_cycle(
            ops,
            scaling,
            factors,
            preconditioner,
            k,
            x,
            r_norm,
            tol,
            max_iters,
            &mut iterations,
        ) {
            CycleEnd::Stopped => {}
            CycleEnd::Breakdown { what, value } if iterations == cycle_start + 1 => {
                return Err(SolveError::Breakdown { iterations, what, value });
            }
            CycleEnd::Breakdown { .. } => {}
        }
    }
}

/// One BiCGSTAB cycle from r (in `k.r`, norm `r_norm`), with r̂ = r, p = v = 0, ρ = α = ω = 1:
///
/// ρ_i = (r̂, r), β = (ρ_i/ρ_{i−1})(α/ω), p = r + β(p − ω v), p̂ = M⁻¹p, v = DA p̂, α = ρ_i/(r̂, v),
/// s = r − α v, ŝ = M⁻¹s, t = DA ŝ, ω = (t, s)/(t, t), x ← x + α p̂ + ω ŝ, r = s − ω t.
#[allow(clippy::too_many_arguments)]
fn bicgstab_cycle(
    ops: &Ops,
    scaling: &RowScaling,
    factors: &PreconditionerFactors,
    preconditioner: Preconditioner,
    k: &mut Krylov,
    x: &mut [f64],
    mut r_norm: f64,
    tol: f64,
    max_iters: u32,
    iterations: &mut u32,
) -> CycleEnd {
    let da = |u: &[f64], w: &mut [f64]| ops.scaled_mul_vec(&scaling.values, u, w);
    k.r_hat.copy_from_slice(&k.r);
    let r_hat_norm = r_norm;
    k.p.fill(0.0);
    k.v.fill(0.0);
    let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    while *iterations < max_iters {
        *iterations += 1;
        let rho = dot(&k.r_hat, &k.r);
        if rho.abs() <= BREAKDOWN_COSINE * r_hat_norm * r_norm {
            return CycleEnd::Breakdown { what: "rho = (r_hat, r)", value: rho };
        }
        let beta = (rho / rho_old) * (alpha / omega);
        for ((p, r), v) in k.p.iter_mut().zip(&k.r).zip(&k.v) {
            *p = r + beta * (*p - omega * v);
        }
        precondition(
            ops,
            scaling,
            factors,
            preconditioner,
            &k.p,
            &mut k.p_hat,
            &mut k.w,
            &mut k.w2,
            &mut k.c,
        );
        da(&k.p_hat, &mut k.v);
        let r_hat_v = dot(&k.r_hat, &k.v);
        if r_hat_v.abs() <= BREAKDOWN_COSINE * r_hat_norm * norm(&k.v) {
            return CycleEnd::Breakdown { what: "(r_hat, v)", value: r_hat_v };
        }
        alpha = rho / r_hat_v;
        for ((s, r), v) in k.s.iter_mut().zip(&k.r).zip(&k.v) {
            *s = r - alpha * v;
        }
        let s_norm = norm(&k.s);
        if s_norm <= tol {
            axpy(alpha, &k.p_hat, x);
            return CycleEnd::Stopped;
        }
        precondition(
            ops,
            scaling,
            factors,
            preconditioner,
            &k.s,
            &mut k.s_hat,
            &mut k.w,
            &mut k.w2,
            &mut k.c,
        );
        da(&k.s_hat, &mut k.t);
        let t_s = dot(&k.t, &k.s);
        let t_t = dot(&k.t, &k.t);
        omega = if t_t > 0.0 { t_s / t_t } else { 0.0 };
        axpy(alpha, &k.p_hat, x);
        axpy(omega, &k.s_hat, x);
        for ((r, s), t) in k.r.iter_mut().zip(&k.s).zip(&k.t) {
            *r = s - omega * t;
        }
        r_norm = norm(&k.r);
        if r_norm <= tol || !r_norm.is_finite() {
            return CycleEnd::Stopped;
        }
        if t_s.abs() <= BREAKDOWN_COSINE * t_t.sqrt() * s_norm {
            return CycleEnd::Breakdown { what: "omega", value: omega };
        }
        rho_old = rho;
    }
    CycleEnd::Stopped
}

/// z = M⁻¹ y with the two-level correction of `factors.coarse_mode`; `w`, `w2`, `c` scratch.
#[allow(clippy::too_many_arguments)]
fn precondition(
    ops: &Ops,
    scaling: &RowScaling,
    factors: &PreconditionerFactors,
    kind: Preconditioner,
    y: &[f64],
    z: &mut [f64],
    w: &mut [f64],
    w2: &mut [f64],
    c: &mut [f64],
) {
    let par = ops.parallel;
    match factors.coarse_mode {
        CoarseCorrection::Off => factors.apply(kind, y, z, par),
        CoarseCorrection::Additive => {
            factors.apply(kind, y, z, par);
            factors.coarse.add_correction(y, z, c);
        }
        CoarseCorrection::FineFirst => {
            factors.apply(kind, y, z, par);
            ops.scaled_mul_vec(&scaling.values, z, w);
            w.iter_mut().zip(y).for_each(|(w_i, y_i)| *w_i = y_i - *w_i);
            factors.coarse.add_correction(w, z, c);
        }
        CoarseCorrection::CoarseFirst => {
            factors.coarse.correct_first(y, z, w, c);
            factors.apply(kind, w, w2, par);
            z.iter_mut().zip(w2.iter()).for_each(|(z_i, v)| *z_i += v);
        }
    }
}

/// The matrix with its u32 columns, for the matrix–vector products.
struct Ops<'a> {
    a: &'a CsrMatrix,
    cols: &'a [u32],
    parallel: bool,
}

impl Ops<'_> {
    /// out_i = f(i, columns of row i, positions of row i) for every row, in parallel blocks if asked.
    fn rows(&self, out: &mut [f64], f: impl Fn(usize, &[u32], std::ops::Range<usize>) -> f64 + Sync) {
        let offsets = self.a.row_offsets();
        let one = |i0: usize, block: &mut [f64]| {
            for (k, o) in block.iter_mut().enumerate() {
                let i = i0 + k;
                let range = offsets[i]..offsets[i + 1];
                *o = f(i, &self.cols[range.clone()], range);
            }
        };
        if self.parallel && out.len() > PAR_ROWS {
            out.par_chunks_mut(PAR_ROWS).enumerate().for_each(|(b, block)| one(b * PAR_ROWS, block));
        } else {
            one(0, out);
        }
    }

    /// r = D(b − A x), the unscaled b − A x in `k.res`; returns (‖b − A x‖₂, ‖r‖₂). Both solvers and the
    /// final check use this one formula, so "converged" means the same everywhere. Each (A x)_i is summed
    /// in column order (not over lanes: this runs once or twice per solve), so a residual at the rounding
    /// level is the one a plain row sum gives.
    fn scaled_residual(&self, d: &[f64], b: &[f64], x: &[f64], k: &mut Krylov) -> (f64, f64) {
        let values = self.a.values();
        self.rows(&mut k.res, |i, cols, range| {
            b[i] - cols.iter().zip(&values[range]).map(|(&j, &a_ij)| a_ij * x[j as usize]).sum::<f64>()
        });
        k.r.iter_mut().zip(d).zip(&k.res).for_each(|((r, d), res)| *r = d * res);
        (norm(&k.res), norm(&k.r))
    }

    /// w = (DA) u, with `da` the scaled values in the CSR order of `a`.
    fn scaled_mul_vec(&self, da: &[f64], u: &[f64], w: &mut [f64]) {
        self.rows(w, |_, cols, range| row_dot(cols, &da[range], u));
    }
}

/// CSC pattern of `a` (row indices sorted in each column) and, for each CSC entry, its CSR position.
fn transpose_pattern(
    a: &CsrMatrix,
    col_ptr: &mut Vec<usize>,
    row_idx: &mut Vec<usize>,
    from_csr: &mut Vec<usize>,
) {
    let n = a.n_cols();
    col_ptr.clear();
    col_ptr.resize(n + 1, 0);
    for &j in a.col_indices() {
        col_ptr[j + 1] += 1;
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    row_idx.resize(a.nnz(), 0);
    from_csr.resize(a.nnz(), 0);
    // col_ptr[j] serves as the insertion cursor of column j, then is shifted back.
    for i in 0..a.n_rows() {
        for k in a.row_offsets()[i]..a.row_offsets()[i + 1] {
            let j = a.col_indices()[k];
            row_idx[col_ptr[j]] = i;
            from_csr[col_ptr[j]] = k;
            col_ptr[j] += 1;
        }
    }
    for j in (1..=n).rev() {
        col_ptr[j] = col_ptr[j - 1];
    }
    col_ptr[0] = 0;
}

/// CSR position of a_ii, if stored.
fn diagonal_position(a: &CsrMatrix, i: usize) -> Option<usize> {
    let start = a.row_offsets()[i];
    a.row(i).0.binary_search(&i).ok().map(|k| start + k)
}

fn check_finite(v: &[f64], what: &'static str) -> Result<(), SolveError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(SolveError::NotFinite { what, index }),
        None => Ok(()),
    }
}

/// Σ u_i w_i over 8 lanes (element i into lane i mod 8), combined pairwise.
fn dot(u: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let mut uc = u.chunks_exact(8);
    let mut wc = w.chunks_exact(8);
    for (a, b) in (&mut uc).zip(&mut wc) {
        for l in 0..8 {
            acc[l] += a[l] * b[l];
        }
    }
    for (l, (a, b)) in uc.remainder().iter().zip(wc.remainder()).enumerate() {
        acc[l] += a * b;
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

fn norm(u: &[f64]) -> f64 {
    dot(u, u).sqrt()
}

/// ‖D u‖₂, over the lanes of [`dot`] (so that it is `norm(u)` exactly when D = I).
fn norm_scaled(d: &[f64], u: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let mut dc = d.chunks_exact(8);
    let mut uc = u.chunks_exact(8);
    for (a, b) in (&mut dc).zip(&mut uc) {
        for l in 0..8 {
            let v = a[l] * b[l];
            acc[l] += v * v;
        }
    }
    for (l, (a, b)) in dc.remainder().iter().zip(uc.remainder()).enumerate() {
        let v = a * b;
        acc[l] += v * v;
    }
    (((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))).sqrt()
}

/// y ← y + α u.
fn axpy(alpha: f64, u: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(u).for_each(|(y_i, u_i)| *y_i += alpha * u_i);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn a_block_with_zero_row_sums_is_the_least_anchored_component() {
        // rows 0–2: a 1D Laplacian held at p = 0 beyond row 0 (row sum 1 there); rows 3–5: the same with
        // Neumann ends, every row summing to zero (singular); rows 6–7: held at both ends
        let mut a = CsrMatrix::new(8);
        a.push_row([(0, 2.0), (1, -1.0)]);
        a.push_row([(0, -1.0), (1, 2.0), (2, -1.0)]);
        a.push_row([(1, -1.0), (2, 1.0)]);
        a.push_row([(3, 1.0), (4, -1.0)]);
        a.push_row([(3, -1.0), (4, 2.0), (5, -1.0)]);
        a.push_row([(4, -1.0), (5, 1.0)]);
        a.push_row([(6, 2.0), (7, -1.0)]);
        a.push_row([(6, -1.0), (7, 2.0)]);
        let c = a.least_anchored_component().unwrap();
        assert_eq!(c.components, 3);
        assert_eq!(c.rows, vec![3, 4, 5]);
        assert_eq!(c.anchoring, 0.0);
        // without the singular block the weakest is rows 0–2: |1| / (2 + 2 + 1)
        let mut b = CsrMatrix::new(5);
        for r in [0, 1, 2, 6, 7] {
            let (cols, vals) = a.row(r);
            let shift = if r >= 6 { 3 } else { 0 };
            b.push_row(cols.iter().zip(vals).map(|(&c, &v)| (c - shift, v)));
        }
        let c = b.least_anchored_component().unwrap();
        assert_eq!((c.components, c.rows.clone()), (2, vec![0, 1, 2]));
        assert!((c.anchoring - 0.2).abs() < 1e-15, "{}", c.anchoring);
        assert_eq!(CsrMatrix::new(0).least_anchored_component(), None);
        // every row of `a` has its diagonal as its largest entry; a row with a small one is found
        assert_eq!(a.weakest_diagonal(), Some((0, 1.0)));
        let mut w = CsrMatrix::new(2);
        w.push_row([(0, -1.0), (1, 2.0)]);
        w.push_row([(0, 0.25), (1, -1.0)]);
        assert_eq!(w.weakest_diagonal(), Some((0, 0.5)));
        assert_eq!(CsrMatrix::new(0).weakest_diagonal(), None);
    }

    /// Counts heap allocations per thread, so one test can check that BiCGSTAB allocates nothing while
    /// other tests run beside it.
    mod allocation_counter {
        use std::alloc::{GlobalAlloc, Layout, System};
        use std::cell::Cell;

        pub struct Counting;

        thread_local! {
            static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
        }

        fn count() {
            // `try_with`: the allocator also runs while thread-locals are torn down.
            let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        }

        pub fn allocations() -> u64 {
            ALLOCATIONS.with(|c| c.get())
        }

        unsafe impl GlobalAlloc for Counting {
            unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
                count();
                unsafe { System.alloc(layout) }
            }
            unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
                count();
                unsafe { System.alloc_zeroed(layout) }
            }
            unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
                count();
                unsafe { System.realloc(ptr, layout, new_size) }
            }
            unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
                unsafe { System.dealloc(ptr, layout) }
            }
        }
    }

    #[global_allocator]
    static GLOBAL: allocation_counter::Counting = allocation_counter::Counting;

    /// SplitMix64 (Steele, Lea & Flood 2014): small, seeded, good enough for test matrices.
    struct SplitMix64(u64);

    impl SplitMix64 {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in [0, 1).
        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.uniform()
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n as u64) as usize
        }
    }

    const ILU0: SolverKind = SolverKind::Bicgstab { preconditioner: Preconditioner::Ilu0 };
    const JACOBI: SolverKind = SolverKind::Bicgstab { preconditioner: Preconditioner::Jacobi };
    const PLAIN: SolverKind = SolverKind::Bicgstab { preconditioner: Preconditioner::None };
    const ALL_KINDS: [SolverKind; 4] = [SolverKind::SparseLu, ILU0, JACOBI, PLAIN];

    fn params(kind: SolverKind) -> SolverParams {
        SolverParams { kind, ..SolverParams::default() }
    }

    fn random_vector(n: usize, rng: &mut SplitMix64) -> Vec<f64> {
        (0..n).map(|_| rng.range(-1.0, 1.0)).collect()
    }

    fn mul(a: &CsrMatrix, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; a.n_rows()];
        a.mul_vec(x, &mut y);
        y
    }

    fn max_abs_diff(u: &[f64], w: &[f64]) -> f64 {
        u.iter().zip(w).fold(0.0, |m, (a, b)| f64::max(m, (a - b).abs()))
    }

    fn max_abs(u: &[f64]) -> f64 {
        u.iter().fold(0.0, |m, a| f64::max(m, a.abs()))
    }

    /// Random non-symmetric rows with `per_row` off-diagonal entries in [−1, 1] (repeated columns
    /// allowed, so duplicates get summed), |a_ii| ≥ 2 Σ_j≠i |a_ij| with random sign, each row then
    /// multiplied by 10^U(−3, 3) so that row scaling matters. Entries are pushed in random order.
    fn diagonally_dominant(n: usize, per_row: usize, rng: &mut SplitMix64) -> CsrMatrix {
        let mut a = CsrMatrix::new(n);
        let mut row = Vec::new();
        for i in 0..n {
            row.clear();
            for _ in 0..per_row {
                let j = rng.below(n - 1);
                row.push((if j >= i { j + 1 } else { j }, rng.range(-1.0, 1.0)));
            }
            let off_sum: f64 = row.iter().map(|(_, v)| v.abs()).sum();
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            let at = rng.below(row.len() + 1);
            row.insert(at, (i, sign * 2.0 * off_sum * rng.range(1.0, 2.0)));
            let scale = 10f64.powf(rng.range(-3.0, 3.0));
            a.push_row(row.iter().map(|&(j, v)| (j, scale * v)));
        }
        a
    }

    /// −Δu + β·∇u on an m × m grid, h = 1/(m − 1), central differences: interior rows ~ 4/h². Left and
    /// bottom edges are Dirichlet rows u_i = g (scale 1); right and top edges Neumann-like rows
    /// (u_i − u_inward)/h = g (scale 1/h). The mix mimics interior, free-surface and wall rows.
    fn convection_diffusion(m: usize, beta: (f64, f64)) -> CsrMatrix {
        let h = 1.0 / (m - 1) as f64;
        let id = |i: usize, j: usize| j * m + i;
        let mut a = CsrMatrix::new(m * m);
        for j in 0..m {
            for i in 0..m {
                let k = id(i, j);
                if i == 0 || j == 0 {
                    a.push_row([(k, 1.0)]);
                } else if i == m - 1 {
                    a.push_row([(k, 1.0 / h), (id(i - 1, j), -1.0 / h)]);
                } else if j == m - 1 {
                    a.push_row([(k, 1.0 / h), (id(i, j - 1), -1.0 / h)]);
                } else {
                    let (cx, cy) = (beta.0 / (2.0 * h), beta.1 / (2.0 * h));
                    let d = 1.0 / (h * h);
                    a.push_row([
                        (k, 4.0 * d),
                        (id(i + 1, j), -d + cx),
                        (id(i - 1, j), -d - cx),
                        (id(i, j + 1), -d + cy),
                        (id(i, j - 1), -d - cy),
                    ]);
                }
            }
        }
        a
    }

    /// Particles on an nx × ny lattice of spacing s, jittered by ±0.1 s, support 3.5 s (≈ 38 neighbours):
    /// top row Dirichlet (free surface, scale 1), other edges wall rows Σ_j w_ij (p_i − p_j)/s (scale
    /// 1/s), interior rows the ISPH-like Laplacian Σ_j V_j w_ij (p_j − p_i)/(r_ij s)² (scale 1/s²), with
    /// random volumes V_j making it non-symmetric. Positions depend on `layout_seed`, volumes on `rng`.
    fn sph_like(nx: usize, ny: usize, layout_seed: u64, rng: &mut SplitMix64) -> CsrMatrix {
        let s = 1.0 / nx as f64;
        let support = 3.5 * s;
        let mut layout = SplitMix64(layout_seed);
        let pos: Vec<(f64, f64)> = (0..nx * ny)
            .map(|k| {
                let (i, j) = ((k % nx) as f64, (k / nx) as f64);
                ((i + layout.range(-0.1, 0.1)) * s, (j + layout.range(-0.1, 0.1)) * s)
            })
            .collect();
        let volume: Vec<f64> = (0..nx * ny).map(|_| s * s * rng.range(0.8, 1.2)).collect();
        let mut a = CsrMatrix::with_capacity(nx * ny, nx * ny, 45 * nx * ny);
        let mut row = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                if j == ny - 1 {
                    a.push_row([(k, 1.0)]);
                    continue;
                }
                let wall = i == 0 || i == nx - 1 || j == 0;
                row.clear();
                let mut diag = 0.0;
                for nj in j.saturating_sub(4)..(j + 5).min(ny) {
                    for ni in i.saturating_sub(4)..(i + 5).min(nx) {
                        let l = nj * nx + ni;
                        let r = ((pos[l].0 - pos[k].0).powi(2) + (pos[l].1 - pos[k].1).powi(2)).sqrt();
                        if l == k || r >= support {
                            continue;
                        }
                        let q = r / support;
                        let w = (1.0 - q).powi(4) * (1.0 + 4.0 * q);
                        let a_kl = if wall { -w / s } else { volume[l] * w / (r * s).powi(2) };
                        row.push((l, a_kl));
                        diag -= a_kl;
                    }
                }
                row.push((k, diag));
                a.push_row(row.iter().copied());
            }
        }
        a
    }

    #[test]
    fn push_row_sorts_columns_and_sums_duplicates() {
        let mut a = CsrMatrix::new(5);
        a.push_row([(3, 1.0), (0, 2.0), (3, 0.5), (1, 0.0), (0, -1.0)]);
        a.push_row([]);
        a.push_row([(4, 7.0)]);
        assert_eq!(a.n_rows(), 3);
        assert_eq!(a.row_offsets(), &[0, 3, 3, 4]);
        assert_eq!(a.col_indices(), &[0, 1, 3, 4]);
        // 2 − 1 and 1 + 0.5 are exact in binary, so equality is exact; the explicit zero is kept.
        assert_eq!(a.values(), &[1.0, 0.0, 1.5, 7.0]);
        // 0.1 + 0.2 + 0.3 ≠ 0.3 + 0.2 + 0.1 in binary; the row must not depend on the push order.
        let mut forward = CsrMatrix::new(3);
        forward.push_row([(2, 0.1), (2, 0.2), (2, 0.3)]);
        let mut backward = CsrMatrix::new(3);
        backward.push_row([(2, 0.3), (2, 0.2), (2, 0.1)]);
        assert_ne!(0.1 + 0.2 + 0.3, 0.3 + 0.2 + 0.1);
        assert_eq!(forward.values(), backward.values());
    }

    #[test]
    fn refilling_with_a_smaller_matrix_keeps_capacity() {
        let mut rng = SplitMix64(1);
        let mut a = CsrMatrix::new(0);
        let big = diagonally_dominant(500, 30, &mut rng);
        a.clear(500);
        for i in 0..big.n_rows() {
            let (cols, vals) = big.row(i);
            a.push_row(cols.iter().copied().zip(vals.iter().copied()));
        }
        let capacity = a.capacity();
        let values_ptr = a.values().as_ptr();
        let small = diagonally_dominant(300, 10, &mut rng);
        a.clear(300);
        for i in 0..small.n_rows() {
            let (cols, vals) = small.row(i);
            a.push_row(cols.iter().copied().zip(vals.iter().copied()));
        }
        assert_eq!(a.capacity(), capacity);
        assert_eq!(a.values().as_ptr(), values_ptr);
        assert_eq!(a, small);
    }

    #[test]
    fn manufactured_solution_diagonally_dominant_every_kind() {
        let n = 2000;
        let mut rng = SplitMix64(2);
        let a = diagonally_dominant(n, 20, &mut rng);
        let x_true = random_vector(n, &mut rng);
        let b = mul(&a, &x_true);
        // ‖D b‖₂ with D = 1/|a_ii|: the diagonal is each row's largest entry by construction.
        let db_norm = (0..n)
            .map(|i| {
                let (cols, vals) = a.row(i);
                let a_ii = vals[cols.binary_search(&i).unwrap()];
                (b[i] / a_ii).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        let mut solver = LinearSolver::new();
        let mut solutions = Vec::new();
        for kind in ALL_KINDS {
            let mut x = vec![0.0; n];
            let info = solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            assert!(info.scaled_rel_residual <= 1e-8, "{kind:?}: {info:?}");
            // DA = Σ + F with Σ = diag(±1) and ‖F‖∞ ≤ 1/2, so ‖(DA)⁻¹‖∞ ≤ 2 and
            // ‖x − x*‖∞ ≤ 2 ‖D r‖∞ ≤ 2 ‖D r‖₂. The 1e-12 ‖x*‖∞ term covers rounding in forming r
            // (≈ 20 terms × ε × |x| ≈ 5e-15), which dominates for LU.
            let bound = 2.0 * info.scaled_rel_residual * db_norm + 1e-12 * max_abs(&x_true);
            let err = max_abs_diff(&x, &x_true);
            assert!(err <= bound, "{kind:?}: error {err:e} > bound {bound:e} ({info:?})");
            solutions.push(x);
        }
        // LU and BiCGSTAB agree within the sum of their bounds, each ≤ 2 rtol ‖Db‖₂ + rounding.
        let agree = 4.0 * 1e-8 * db_norm + 2e-12 * max_abs(&x_true);
        for x in &solutions[1..] {
            assert!(max_abs_diff(x, &solutions[0]) <= agree);
        }
    }

    /// Bound on ‖(DA)⁻¹‖∞ (D = 1/max_j |a_ij|) for every `convection_diffusion` matrix the tests use,
    /// checked by `inverse_norm_of_the_convection_diffusion_matrices` (largest measured: 464, for β = (−15, 7)).
    const CD_INVERSE_NORM: f64 = 1000.0;

    /// ‖D b‖₂ with D = 1/max_j |a_ij|.
    fn scaled_norm(a: &CsrMatrix, b: &[f64]) -> f64 {
        let d: Vec<f64> = (0..a.n_rows()).map(|i| 1.0 / max_abs(a.row(i).1)).collect();
        norm_scaled(&d, b)
    }

    /// Forward-error bound ‖x − x*‖∞ ≤ ‖(DA)⁻¹‖∞ ‖D r‖∞ ≤ ‖(DA)⁻¹‖∞ (ρ ‖D b‖₂ + ρ₀), ρ the scaled
    /// relative residual. ρ₀ = 1e-13 max|x*| covers rounding in forming b = A x* and r (each ≤ 5 terms
    /// of size ≤ max|x*| after scaling: 2 × 25 ε ≈ 1.1e-14, with a factor 9 to spare).
    fn cd_error_bound(a: &CsrMatrix, b: &[f64], x_true: &[f64], scaled_rel_residual: f64) -> f64 {
        CD_INVERSE_NORM * (scaled_rel_residual * scaled_norm(a, b) + 1e-13 * max_abs(x_true))
    }

    #[test]
    fn manufactured_solution_convection_diffusion_mixed_rows_every_kind() {
        let m = 45; // 2025 unknowns
        let a = convection_diffusion(m, (20.0, -10.0));
        let mut rng = SplitMix64(3);
        let x_true = random_vector(m * m, &mut rng);
        let b = mul(&a, &x_true);
        let mut solver = LinearSolver::new();
        let mut solutions = Vec::new();
        for kind in ALL_KINDS {
            let mut x = vec![0.0; m * m];
            let info = solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            assert!(info.scaled_rel_residual <= 1e-8, "{kind:?}: {info:?}");
            let err = max_abs_diff(&x, &x_true);
            let bound = cd_error_bound(&a, &b, &x_true, info.scaled_rel_residual);
            assert!(err <= bound, "{kind:?}: error {err:e} > {bound:e} ({info:?})");
            // The true residual recomputed here equals the reported one up to rounding in the sums
            // (relative 1e-6 is loose: the sums carry ~1e-14 relative error of terms ~1e8 larger).
            let r: Vec<f64> = mul(&a, &x).iter().zip(&b).map(|(ax, b)| b - ax).collect();
            let rel = norm(&r) / norm(&b);
            assert!((rel - info.rel_residual).abs() <= 1e-6 * rel + 1e-15, "{kind:?}");
            println!("{kind:?}: error {err:.2e} (bound {bound:.2e}), {info:?}");
            solutions.push(x);
        }
        // LU and BiCGSTAB agree within the sum of their two bounds, each at most the rtol bound.
        let agree = 2.0 * cd_error_bound(&a, &b, &x_true, 1e-8);
        for x in &solutions[1..] {
            assert!(max_abs_diff(x, &solutions[0]) <= agree);
        }
    }

    #[test]
    fn row_scaling_off_still_solves() {
        let a = convection_diffusion(30, (5.0, 5.0));
        let mut rng = SplitMix64(4);
        let x_true = random_vector(900, &mut rng);
        let b = mul(&a, &x_true);
        let mut solver = LinearSolver::new();
        for kind in [SolverKind::SparseLu, ILU0, JACOBI] {
            let mut x = vec![0.0; 900];
            let p = SolverParams { kind, row_scaling: false, ..SolverParams::default() };
            let info = solver.solve(&a, &b, &mut x, &p).unwrap();
            assert_eq!(info.rel_residual, info.scaled_rel_residual);
            // Unscaled, ‖r‖₂ ≤ rtol ‖b‖₂; with D the row-max scaling (every d_i ≤ 1 here),
            // ‖x − x*‖∞ ≤ ‖(DA)⁻¹‖∞ ‖D r‖∞ ≤ ‖(DA)⁻¹‖∞ ‖r‖₂, plus rounding as in `cd_error_bound`. The
            // bound is weak (‖b‖₂ is dominated by rows ~ 1/h²), which is why scaling is on by default.
            let bound = CD_INVERSE_NORM * (info.rel_residual * norm(&b) + 1e-13 * max_abs(&x_true));
            let err = max_abs_diff(&x, &x_true);
            assert!(err <= bound, "{kind:?}: {err:e} > {bound:e} {info:?}");
            println!("{kind:?} without row scaling: error {err:.2e} (bound {bound:.2e}), {info:?}");
        }
    }

    /// Measures ‖(DA)⁻¹‖∞ by solving for every column of the inverse: the constant behind the
    /// convection-diffusion tolerances. About 20 s, so ignored by default.
    #[test]
    #[ignore]
    fn inverse_norm_of_the_convection_diffusion_matrices() {
        let cases =
            [(45, (20.0, -10.0)), (30, (5.0, 5.0)), (30, (10.0, 3.0)), (30, (10.0, 0.0)), (30, (-15.0, 7.0))];
        for (m, beta) in cases.into_iter().chain([(30, (0.0, 20.0)), (31, (10.0, 0.0))]) {
            let a = convection_diffusion(m, beta);
            let n = a.n_rows();
            let mut row_sums = vec![0.0; n];
            let mut solver = LinearSolver::new();
            let (mut b, mut x) = (vec![0.0; n], vec![0.0; n]);
            for k in 0..n {
                // (DA)⁻¹ e_k = A⁻¹ D⁻¹ e_k: solve A x = e_k max_j |a_kj|.
                b.fill(0.0);
                b[k] = max_abs(a.row(k).1);
                x.fill(0.0);
                solver.solve(&a, &b, &mut x, &SolverParams::default()).unwrap();
                row_sums.iter_mut().zip(&x).for_each(|(s, x_i)| *s += x_i.abs());
            }
            let inverse_norm = max_abs(&row_sums);
            println!("m = {m}, beta = {beta:?}: ‖(DA)⁻¹‖∞ = {inverse_norm:.1}");
            assert!(inverse_norm <= CD_INVERSE_NORM);
        }
    }

    #[test]
    fn ilu0_is_exact_for_triangular_and_tridiagonal_matrices() {
        let n = 300;
        let mut rng = SplitMix64(5);
        let mut lower = CsrMatrix::new(n);
        let mut upper = CsrMatrix::new(n);
        let mut tridiagonal = CsrMatrix::new(n);
        for i in 0..n {
            let mut entries: Vec<(usize, f64)> = Vec::new();
            for _ in 0..5 {
                if i > 0 {
                    entries.push((rng.below(i), rng.range(-1.0, 1.0)));
                }
            }
            let sum: f64 = entries.iter().map(|e| e.1.abs()).sum();
            entries.push((i, 1.0 + sum));
            lower.push_row(entries.iter().copied());
            let mut entries: Vec<(usize, f64)> = Vec::new();
            for _ in 0..5 {
                if i + 1 < n {
                    entries.push((i + 1 + rng.below(n - i - 1), rng.range(-1.0, 1.0)));
                }
            }
            let sum: f64 = entries.iter().map(|e| e.1.abs()).sum();
            entries.push((i, -(1.0 + sum)));
            upper.push_row(entries.iter().copied());
            let mut entries = vec![(i, rng.range(3.0, 4.0))];
            if i > 0 {
                entries.push((i - 1, rng.range(-1.0, 1.0)));
            }
            if i + 1 < n {
                entries.push((i + 1, rng.range(-1.0, 1.0)));
            }
            tridiagonal.push_row(entries);
        }
        let mut solver = LinearSolver::new();
        for (name, a) in [("lower", &lower), ("upper", &upper), ("tridiagonal", &tridiagonal)] {
            let x_true = random_vector(n, &mut rng);
            let b = mul(a, &x_true);
            let mut x = vec![0.0; n];
            let info = solver.solve(a, &b, &mut x, &params(ILU0)).unwrap();
            assert_eq!(info.iterations, 1, "{name}: {info:?}");
            // M = A, so one step is a direct triangular solve. Each row has |a_ii| ≥ 1 + Σ_j≠i |a_ij| with
            // Σ ≤ 5, so ‖(DA)⁻¹‖∞ ≤ 1 + 5 = 6 and the error is ≲ 6 × (≤ 6 terms) × ε ≈ 1e-14.
            assert!(max_abs_diff(&x, &x_true) <= 1e-12, "{name}");
        }
    }

    /// `ilu_blocks`: on a block-diagonal matrix whose blocks are where the split puts them (equal
    /// tridiagonal blocks, so equal stored entries), block ILU(0) is the exact inverse, serial or parallel;
    /// with coupling between the blocks it is a weaker preconditioner that still meets the tolerance, and
    /// the parallel and serial applications give the same bits.
    #[test]
    fn block_ilu0_is_exact_on_matching_blocks_and_converges_with_coupling() {
        let (m, blocks) = (100usize, 3u32);
        let n = m * blocks as usize;
        let mut rng = SplitMix64(17);
        let mut separate = CsrMatrix::new(n);
        let mut coupled = CsrMatrix::new(n);
        for i in 0..n {
            let mut entries = vec![(i, rng.range(3.0, 4.0))];
            if i % m > 0 {
                entries.push((i - 1, rng.range(-1.0, 1.0)));
            }
            if i % m + 1 < m {
                entries.push((i + 1, rng.range(-1.0, 1.0)));
            }
            separate.push_row(entries.iter().copied());
            // a 2D-like coupling reaching across the block boundaries
            if i >= 7 {
                entries.push((i - 7, rng.range(-0.5, 0.5)));
            }
            if i + 7 < n {
                entries.push((i + 7, rng.range(-0.5, 0.5)));
            }
            coupled.push_row(entries);
        }
        let x_true = random_vector(n, &mut rng);
        let block_params = SolverParams { ilu_blocks: blocks, ..params(ILU0) };
        let mut solutions = Vec::new();
        for parallel in [false, true] {
            let mut solver = LinearSolver::new();
            solver.set_parallel(parallel);
            let b = mul(&separate, &x_true);
            let mut x = vec![0.0; n];
            let info = solver.solve(&separate, &b, &mut x, &block_params).unwrap();
            assert_eq!(info.iterations, 1, "parallel {parallel}: {info:?}");
            // as in the tridiagonal case of the test above: ‖(DA)⁻¹‖∞ ≤ 6, rounding ≲ 1e-14
            assert!(max_abs_diff(&x, &x_true) <= 1e-12, "parallel {parallel}");
            let b = mul(&coupled, &x_true);
            let mut x = vec![0.0; n];
            let info = solver.solve(&coupled, &b, &mut x, &block_params).unwrap();
            assert!(info.iterations > 1, "coupled, parallel {parallel}: {info:?}");
            assert!(info.scaled_rel_residual <= block_params.rtol, "{info:?}");
            solutions.push((info.iterations, x));
        }
        assert!(solutions[0] == solutions[1], "the parallel blocks changed the iterates");
        // one block is plain ILU(0), which the coupling does not weaken as much
        let b = mul(&coupled, &x_true);
        let mut x = vec![0.0; n];
        let info = LinearSolver::new().solve(&coupled, &b, &mut x, &params(ILU0)).unwrap();
        assert!(info.iterations <= solutions[0].0, "{info:?} against {} iterations", solutions[0].0);
    }

    /// The 5-point Laplacian on a g × g grid with the Dirichlet rows folded in (4 on the diagonal, −1 to
    /// each grid neighbour), each row multiplied by 10^U(−2, 2) so that the row scaling acts.
    fn grid_laplacian(g: usize, rng: &mut SplitMix64) -> CsrMatrix {
        let mut a = CsrMatrix::new(g * g);
        for i in 0..g * g {
            let (x, y) = (i % g, i / g);
            let f = 10f64.powf(rng.range(-2.0, 2.0));
            let mut row = vec![(i, 4.0 * f)];
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if (0..g as i64).contains(&nx) && (0..g as i64).contains(&ny) {
                    row.push((ny as usize * g + nx as usize, -f));
                }
            }
            a.push_row(row);
        }
        a
    }

    /// `coarse_correction`: each two-level mode, over ILU(0) and over Jacobi, meets the tolerance, agrees
    /// with LU and takes fewer iterations than its preconditioner alone on a 2D Laplacian (rows scaled by
    /// factors over four decades, so DA is not symmetric); the serial and parallel solves give the same
    /// bits.
    #[test]
    fn coarse_correction_meets_the_tolerance_in_fewer_iterations() {
        let mut rng = SplitMix64(31);
        let a = grid_laplacian(60, &mut rng);
        let n = a.n_rows();
        let b = random_vector(n, &mut rng);
        let mut solver = LinearSolver::new();
        let mut x_lu = vec![0.0; n];
        solver
            .solve(&a, &b, &mut x_lu, &SolverParams { rtol: 1e-10, ..params(SolverKind::SparseLu) })
            .unwrap();
        for kind in [ILU0, JACOBI] {
            let with = |coarse_correction| SolverParams { rtol: 1e-10, coarse_correction, ..params(kind) };
            let mut x = vec![0.0; n];
            let alone = solver.solve(&a, &b, &mut x, &with(CoarseCorrection::Off)).unwrap();
            for mode in
                [CoarseCorrection::Additive, CoarseCorrection::FineFirst, CoarseCorrection::CoarseFirst]
            {
                let mut bits = Vec::new();
                for parallel in [false, true] {
                    solver.set_parallel(parallel);
                    let mut x = vec![0.0; n];
                    let info = solver.solve(&a, &b, &mut x, &with(mode)).unwrap();
                    eprintln!(
                        "{kind:?} {mode:?}: {} iterations, alone {}",
                        info.iterations, alone.iterations
                    );
                    assert!(info.scaled_rel_residual <= 1e-10, "{kind:?} {mode:?}: {info:?}");
                    assert!(max_abs_diff(&x, &x_lu) <= 1e-6 * max_abs(&x_lu), "{kind:?} {mode:?}");
                    assert!(
                        info.iterations < alone.iterations,
                        "{kind:?} {mode:?}: {info:?} against {alone:?}"
                    );
                    bits.push(x.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
                }
                assert!(bits[0] == bits[1], "{kind:?} {mode:?}: serial and parallel differ");
                solver.set_parallel(false);
            }
        }
    }

    /// `ilu_modified`: at ω = 1 MILU(0) keeps every row sum, (LU)·1 = DA·1 (Saad 2003, §10.3.5), so on
    /// b = A·1 from x = 0 the first preconditioned direction is 1 itself and BiCGSTAB stops after one
    /// iteration with x = 1, which plain ILU(0) does not; relaxed (ω = 0.8) it meets the tolerance, agrees
    /// with LU and, on this M-matrix, needs fewer iterations than ILU(0), in one block or two.
    #[test]
    fn modified_ilu0_keeps_row_sums_and_converges() {
        let mut rng = SplitMix64(23);
        let a = grid_laplacian(40, &mut rng);
        let n = a.n_rows();
        let ones = vec![1.0; n];
        let b = mul(&a, &ones);
        let mut solver = LinearSolver::new();
        let with = |omega: f64, blocks: u32| SolverParams {
            rtol: 1e-10,
            ilu_modified: omega,
            ilu_blocks: blocks,
            ..params(ILU0)
        };
        let mut x = vec![0.0; n];
        let info = solver.solve(&a, &b, &mut x, &with(1.0, 1)).unwrap();
        assert_eq!(info.iterations, 1, "{info:?}");
        assert!(max_abs_diff(&x, &ones) <= 1e-10, "{}", max_abs_diff(&x, &ones));
        let mut x = vec![0.0; n];
        let plain = solver.solve(&a, &b, &mut x, &with(0.0, 1)).unwrap();
        assert!(plain.iterations > 1, "{plain:?}");

        let b = random_vector(n, &mut rng);
        let mut x_lu = vec![0.0; n];
        solver
            .solve(&a, &b, &mut x_lu, &SolverParams { rtol: 1e-10, ..params(SolverKind::SparseLu) })
            .unwrap();
        for blocks in [1, 2] {
            let mut its = [0; 2];
            for (slot, omega) in [0.0, 0.8].into_iter().enumerate() {
                let mut x = vec![0.0; n];
                let info = solver.solve(&a, &b, &mut x, &with(omega, blocks)).unwrap();
                assert!(info.scaled_rel_residual <= 1e-10, "{info:?}");
                // both meet rtol = 1e-10 on DA x = D b; the solutions are O(1), so they agree far below 1e-6
                assert!(max_abs_diff(&x, &x_lu) <= 1e-6 * max_abs(&x_lu), "ω {omega}, {blocks} blocks");
                its[slot] = info.iterations;
            }
            assert!(its[1] < its[0], "{blocks} blocks: ILU(0) {} against MILU(0.8) {}", its[0], its[1]);
        }
    }

    #[test]
    fn a_kept_preconditioner_meets_the_tolerance_and_is_rebuilt_when_the_size_changes() {
        let mut rng = SplitMix64(17);
        let a1 = sph_like(30, 30, 5, &mut rng);
        let n = a1.n_rows();
        // the next step's matrix: the same unknowns, the values moved by up to 2 %
        let mut a2 = a1.clone();
        a2.values_mut().iter_mut().for_each(|v| *v *= 1.0 + rng.range(-0.02, 0.02));
        let x_true = random_vector(n, &mut rng);
        let (b1, b2) = (mul(&a1, &x_true), mul(&a2, &x_true));
        let keep = SolverParams { reuse_preconditioner: true, ..params(ILU0) };
        let mut solver = LinearSolver::new();
        let mut x = vec![0.0; n];
        // nothing to keep yet: the first call builds one even when asked to keep it
        solver.solve(&a1, &b1, &mut x, &keep).unwrap();
        assert_eq!(solver.preconditioner_builds(), 1);
        // the same system again: the kept ILU(0) is the one a rebuild gives, so the result is bit-identical
        let (mut x_kept, mut x_fresh) = (vec![0.0; n], vec![0.0; n]);
        solver.solve(&a1, &b1, &mut x_kept, &keep).unwrap();
        assert_eq!(solver.preconditioner_builds(), 1);
        solver.solve(&a1, &b1, &mut x_fresh, &params(ILU0)).unwrap();
        assert_eq!(solver.preconditioner_builds(), 2);
        assert_eq!(x_kept, x_fresh);
        // the next step's system with the previous step's ILU(0): converged to the same tolerance
        let mut x = vec![0.0; n];
        let info = solver.solve(&a2, &b2, &mut x, &keep).unwrap();
        assert_eq!(solver.preconditioner_builds(), 2);
        // (the residual recomputed here, not the solver's report)
        let r: Vec<f64> = b2.iter().zip(mul(&a2, &x)).map(|(b, ax)| b - ax).collect();
        let rel = scaled_norm(&a2, &r) / scaled_norm(&a2, &b2);
        assert!(rel <= keep.rtol, "{rel:e}, {info:?}");
        // another kind, or another size, is never kept
        let jacobi = SolverParams { reuse_preconditioner: true, ..params(JACOBI) };
        solver.solve(&a2, &b2, &mut vec![0.0; n], &jacobi).unwrap();
        assert_eq!(solver.preconditioner_builds(), 3);
        let a3 = sph_like(30, 29, 5, &mut rng);
        let b3 = mul(&a3, &x_true[..a3.n_rows()]);
        let jacobi_n = solver.preconditioner_builds();
        solver.solve(&a3, &b3, &mut vec![0.0; a3.n_rows()], &jacobi).unwrap();
        assert_eq!(solver.preconditioner_builds(), jacobi_n + 1);
    }

    #[test]
    fn warm_start_from_the_solution_takes_at_most_one_iteration() {
        let a = convection_diffusion(30, (10.0, 3.0));
        let mut rng = SplitMix64(6);
        let x_true = random_vector(900, &mut rng);
        let b = mul(&a, &x_true);
        let mut solver = LinearSolver::new();
        for kind in ALL_KINDS {
            let mut x = x_true.clone();
            let info = solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            // The residual of x* is rounding (~1e-16 relative), far below rtol: 0 expected.
            assert!(info.iterations <= 1, "{kind:?}: {info:?}");
            let mut x = vec![0.0; 900];
            solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            // Restarting from a converged x recomputes the same residual with the same formula.
            let again = solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            assert_eq!(again.iterations, 0, "{kind:?}: {again:?}");
        }
    }

    #[test]
    fn zero_right_hand_side_gives_zero_at_once() {
        let a = convection_diffusion(10, (1.0, 1.0));
        let mut solver = LinearSolver::new();
        for kind in ALL_KINDS {
            let mut x = vec![3.0; 100];
            let info = solver.solve(&a, &[0.0; 100], &mut x, &params(kind)).unwrap();
            assert_eq!(info.iterations, 0);
            assert!(x.iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn zero_row_is_reported_singular_not_nan() {
        let mut rng = SplitMix64(7);
        let good = diagonally_dominant(200, 8, &mut rng);
        for explicit_zeros in [false, true] {
            let mut a = CsrMatrix::new(200);
            for i in 0..200 {
                let (cols, vals) = good.row(i);
                if i == 17 {
                    let zeros = if explicit_zeros { vec![(3, 0.0), (17, 0.0)] } else { vec![] };
                    a.push_row(zeros);
                } else {
                    a.push_row(cols.iter().copied().zip(vals.iter().copied()));
                }
            }
            let b = random_vector(200, &mut rng);
            for kind in ALL_KINDS {
                let mut solver = LinearSolver::new();
                let mut x = vec![0.0; 200];
                let err = solver.solve(&a, &b, &mut x, &params(kind)).unwrap_err();
                assert_eq!(err, SolveError::Singular { index: 17, what: "zero row" });
                assert!(x.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn singular_matrices_without_a_zero_row_give_errors_not_nan() {
        let mut rng = SplitMix64(8);
        let good = diagonally_dominant(200, 8, &mut rng);
        // Zero column 5 (structurally singular), and rows 9 and 10 equal (numerically singular) with an
        // inconsistent right-hand side.
        let mut zero_col = CsrMatrix::new(200);
        let mut repeated = CsrMatrix::new(200);
        for i in 0..200 {
            let (cols, vals) = good.row(i);
            let entries = cols.iter().copied().zip(vals.iter().copied());
            zero_col.push_row(entries.clone().filter(|&(j, _)| j != 5));
            if i == 9 || i == 10 {
                // Rows 9 and 10 both [.. a_99 at 9 and at 10 ..], so both diagonals are non-zero.
                let (cols, vals) = good.row(9);
                let a_99 = vals[cols.binary_search(&9).unwrap()];
                let entries = cols.iter().copied().zip(vals.iter().copied()).filter(|&(j, _)| j != 10);
                repeated.push_row(entries.chain([(10, a_99)]));
            } else {
                repeated.push_row(cols.iter().copied().zip(vals.iter().copied()));
            }
        }
        let mut b = random_vector(200, &mut rng);
        b[10] = b[9] + 1.0;
        for (name, a) in [("zero column", &zero_col), ("repeated row", &repeated)] {
            for kind in ALL_KINDS {
                let mut solver = LinearSolver::new();
                let mut x = vec![0.0; 200];
                let p = SolverParams { kind, max_iters: 300, ..SolverParams::default() };
                let result = solver.solve(a, &b, &mut x, &p);
                println!("{name}, {kind:?}: {result:?}");
                assert!(result.is_err(), "{name}, {kind:?}: {result:?}");
                assert!(x.iter().all(|v| v.is_finite()), "{name}, {kind:?}");
                if kind == SolverKind::SparseLu && name == "zero column" {
                    assert!(matches!(result, Err(SolveError::Singular { .. })));
                }
            }
        }
    }

    #[test]
    fn unreachable_tolerance_reports_no_convergence_with_the_residual() {
        let mut rng = SplitMix64(9);
        let a = diagonally_dominant(500, 10, &mut rng);
        let b = random_vector(500, &mut rng);
        let mut solver = LinearSolver::new();
        // LU stops at its cap of 3 solves (one plus two refinement steps) whatever max_iters is.
        let cases = [(SolverKind::SparseLu, 1000, 3), (ILU0, 2, 2), (JACOBI, 2, 2), (PLAIN, 2, 2)];
        for (kind, max_iters, expected_iterations) in cases {
            let mut x = vec![0.0; 500];
            // 1e-300 is below rounding for any x, so the solver must run out of iterations.
            let p = SolverParams { kind, rtol: 1e-300, max_iters, ..SolverParams::default() };
            match solver.solve(&a, &b, &mut x, &p) {
                Err(SolveError::NoConvergence { iterations, rel_residual, scaled_rel_residual }) => {
                    assert_eq!(iterations, expected_iterations, "{kind:?}");
                    assert!(rel_residual > 0.0 && scaled_rel_residual > 0.0);
                    // The reported residual is that of the returned x, up to rounding in the sums.
                    let r: Vec<f64> = mul(&a, &x).iter().zip(&b).map(|(ax, b)| b - ax).collect();
                    let rel = norm(&r) / norm(&b);
                    assert!(
                        (rel - rel_residual).abs() <= 1e-6 * rel,
                        "{kind:?}: {rel:e} vs {rel_residual:e}"
                    );
                }
                other => panic!("{kind:?}: expected no convergence, got {other:?}"),
            }
        }
    }

    #[test]
    fn non_finite_input_is_reported() {
        let a = convection_diffusion(10, (1.0, 1.0));
        let mut b = vec![1.0; 100];
        b[42] = f64::NAN;
        let mut x = vec![0.0; 100];
        let err = LinearSolver::new().solve(&a, &b, &mut x, &SolverParams::default()).unwrap_err();
        assert_eq!(err, SolveError::NotFinite { what: "right-hand side", index: 42 });
    }

    #[test]
    fn symbolic_factorisation_is_reused_while_the_pattern_repeats() {
        let m = 30;
        let mut rng = SplitMix64(10);
        let x_true = random_vector(m * m, &mut rng);
        let mut solver = LinearSolver::new();
        let lu = params(SolverKind::SparseLu);
        let mut a = convection_diffusion(m, (10.0, 0.0));
        for (step, beta) in [(10.0, 0.0), (-15.0, 7.0), (0.0, 20.0)].into_iter().enumerate() {
            // Re-fill the same matrix object, as a time loop does; only the values change.
            let fresh = convection_diffusion(m, beta);
            a.clear(m * m);
            for i in 0..fresh.n_rows() {
                let (cols, vals) = fresh.row(i);
                a.push_row(cols.iter().copied().zip(vals.iter().copied()));
            }
            let b = mul(&a, &x_true);
            let mut x = vec![0.0; m * m];
            let info = solver.solve(&a, &b, &mut x, &lu).unwrap();
            let bound = cd_error_bound(&a, &b, &x_true, info.scaled_rel_residual);
            assert!(max_abs_diff(&x, &x_true) <= bound, "step {step}");
            assert_eq!(solver.symbolic_factorisations(), 1, "step {step}");
        }
        // A new pattern (one more grid line) needs a new symbolic factorisation.
        let a = convection_diffusion(m + 1, (10.0, 0.0));
        let x_true = random_vector(a.n_rows(), &mut rng);
        let b = mul(&a, &x_true);
        let mut x = vec![0.0; a.n_rows()];
        let info = solver.solve(&a, &b, &mut x, &lu).unwrap();
        assert!(max_abs_diff(&x, &x_true) <= cd_error_bound(&a, &b, &x_true, info.scaled_rel_residual));
        assert_eq!(solver.symbolic_factorisations(), 2);
    }

    #[test]
    fn bicgstab_allocates_nothing_after_the_first_call() {
        let mut rng = SplitMix64(11);
        let a = diagonally_dominant(1000, 20, &mut rng);
        let smaller = diagonally_dominant(800, 10, &mut rng);
        let b = random_vector(1000, &mut rng);
        let mut solver = LinearSolver::new();
        for kind in [ILU0, JACOBI, PLAIN] {
            let mut x = vec![0.0; 1000];
            solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            x.fill(0.0);
            let mut x_small = vec![0.0; 800];
            let before = allocation_counter::allocations();
            let info = solver.solve(&a, &b, &mut x, &params(kind)).unwrap();
            let before_small = allocation_counter::allocations();
            solver.solve(&smaller, &b[..800], &mut x_small, &params(kind)).unwrap();
            let after = allocation_counter::allocations();
            assert!(info.iterations > 0);
            assert_eq!(before_small - before, 0, "{kind:?}");
            assert_eq!(after - before_small, 0, "{kind:?} on a smaller matrix");
        }
    }

    #[test]
    fn linear_solver_is_send() {
        fn assert_send<T: Send>(_: &T) {}
        let solver = LinearSolver::new();
        assert_send(&solver);
        assert_eq!(solver.symbolic_factorisations(), 0);
    }

    /// `cargo test --release -- --ignored --nocapture timing`: each kind at n = 10,000, ~38 nonzeros per
    /// row, SPH-like rows of three scales. Printed, not asserted.
    #[test]
    #[ignore]
    fn timing_at_ten_thousand_unknowns() {
        let (nx, ny) = (100, 100);
        let mut rng = SplitMix64(12);
        // Three "time steps": same positions with new volumes (same pattern), then new positions.
        let steps = [
            ("step 1, from zero", sph_like(nx, ny, 100, &mut rng)),
            ("step 2, same pattern, warm", sph_like(nx, ny, 100, &mut rng)),
            ("step 3, new pattern, warm", sph_like(nx, ny, 101, &mut rng)),
        ];
        let n = steps[0].1.n_rows();
        let nnz = steps[0].1.nnz();
        println!("n = {n}, nnz = {nnz} ({:.1} per row)", nnz as f64 / n as f64);
        // The exact solution drifts by 1% per step, so a warm start is close but not exact.
        let mut x_true = vec![random_vector(n, &mut rng)];
        for _ in 1..steps.len() {
            let last = x_true.last().unwrap();
            let next = last.iter().map(|v| v + 0.01 * rng.range(-1.0, 1.0)).collect();
            x_true.push(next);
        }
        let ms = |start: Instant| start.elapsed().as_secs_f64() * 1e3;
        for kind in ALL_KINDS {
            let mut solver = LinearSolver::new();
            let p = SolverParams { kind, max_iters: 5000, ..SolverParams::default() };
            let mut x = vec![0.0; n];
            for ((label, a), x_true) in steps.iter().zip(&x_true) {
                let b = mul(a, x_true);
                let start = Instant::now();
                let result = solver.solve(a, &b, &mut x, &p);
                let t = ms(start);
                let err = max_abs_diff(&x, x_true);
                match result {
                    Ok(info) => println!(
                        "{kind:?} {label}: {t:.1} ms, {} iterations, rel residual {:.1e}, max error {err:.1e}",
                        info.iterations, info.rel_residual
                    ),
                    Err(e) => println!("{kind:?} {label}: {t:.1} ms, {e}"),
                }
            }
        }
        // Phases, on the last matrix.
        let a = &steps[2].1;
        let mut shuffled = Vec::new();
        let mut refill = CsrMatrix::with_capacity(n, n, a.nnz());
        let start = Instant::now();
        for i in 0..n {
            let (cols, vals) = a.row(i);
            shuffled.clear();
            shuffled.extend(cols.iter().copied().zip(vals.iter().copied()));
            for k in (1..shuffled.len()).rev() {
                shuffled.swap(k, rng.below(k + 1));
            }
            refill.push_row(shuffled.iter().copied());
        }
        println!("assembly of {n} rows pushed in random order (shuffle included): {:.1} ms", ms(start));
        assert_eq!(&refill, a);
        let mut solver = LinearSolver::new();
        solver.scaling.fill(a, true).unwrap();
        let start = Instant::now();
        solver.factor_lu(a).unwrap();
        let first = ms(start);
        let start = Instant::now();
        solver.factor_lu(a).unwrap();
        let numeric = ms(start);
        println!("sparse lu: symbolic + numeric {first:.1} ms, numeric alone {numeric:.1} ms");
        let start = Instant::now();
        let cols: Vec<u32> = a.col_indices().iter().map(|&c| c as u32).collect();
        solver.factors.factor(a, &cols, &solver.scaling.values, Preconditioner::Ilu0, 1, 0.0, false).unwrap();
        println!("ilu(0) factorisation: {:.1} ms", ms(start));
        solver.krylov.resize(n);
        let start = Instant::now();
        let ops = Ops { a, cols: &cols, parallel: false };
        for _ in 0..10 {
            solver.factors.apply(Preconditioner::Ilu0, &solver.krylov.r, &mut solver.krylov.p_hat, false);
            ops.scaled_mul_vec(&solver.scaling.values, &solver.krylov.p_hat, &mut solver.krylov.v);
        }
        println!("ilu(0) apply + matrix-vector product: {:.2} ms", ms(start) / 10.0);
    }

    /// isphr: the pressure system changes size every step; LU must survive a shrinking system.
    #[test]
    fn sparse_lu_survives_a_system_that_shrinks() {
        let mut solver = LinearSolver::new();
        let params = SolverParams::default();
        for n in [40usize, 37, 41, 12] {
            let mut a = CsrMatrix::new(n);
            for i in 0..n {
                let mut row = vec![(i, 4.0)];
                if i > 0 {
                    row.push((i - 1, -1.0));
                }
                if i + 1 < n {
                    row.push((i + 1, -1.5));
                }
                a.push_row(row);
            }
            let b = vec![1.0; n];
            let mut x = vec![0.0; n];
            let info = solver.solve(&a, &b, &mut x, &params).unwrap();
            assert!(info.rel_residual < 1e-12, "n = {n}: {info:?}");
        }
    }
}
