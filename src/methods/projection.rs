//! The projection (incompressible SPH) step shared by ISPH, CISPH1, CISPH2 and, later, ISPH_R
//! (docs/method.md §4, §5, §8, §9, §10, §15).
//!
//! One step of Δt: (1) prediction u* = u^n + Δt(g_eff + ν∇²u^n) for every particle (wall and dummy
//! particles start from the wall velocity U and keep their position), r* = r^n + Δt u* for fluid;
//! (2) neighbour lists and ρ* = Σ m W at r*; (3) free-surface identification at r* (§9); (4) the pressure
//! equation (19) with inner rows from an [`InnerRows`] builder (ISPH 20a, CISPH1/2 20b), wall Neumann rows
//! (26) with Ma's gradient, free-surface particles eliminated (p = 0), solved by sparse LU or BiCGSTAB;
//! dummy pressures by extrapolation (§8.3); (5) correction u^{n+1} = u* − Δt ∇p/ρ0 with the chosen
//! gradient form, r^{n+1} = r^n + Δt(u^n + u^{n+1})/2; (6) the velocity wall condition (§8.4).
//!
//! The viscous term of the prediction uses the neighbour lists of the previous step (built at r*^{n−1})
//! with the distances at r^n: a pair that entered the support since is missed, an O(Δt) error in a term
//! that is ν = 1e-6 m²/s small in every water case; it saves one neighbour search per step.
//! Every particle loop gathers per particle (rayon when the system has threads), so results do not depend
//! on the thread count; buffers are sized in `prepare` and reused. Imports core only.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Method, StepInfo};
use crate::core::boundary::{
    clamp_at_wall, extrapolate_dummy_pressure, nearest_wall_of_dummies, wall_is_wet, wall_neumann_row,
};
use crate::core::collision::{collision_impulse, CollisionParams};
use crate::core::free_surface::{
    detect_free_surface, too_few_read_neighbours, FsCounts, FsHistory, FsInput, FsMode, FsParams,
};
use crate::core::laplacian::{Cisph1Gradient, CorrectedOptions, Laplacian, Normaliser, SphOperator};
use crate::core::linear_solver::{
    canonical_row, CoarseCorrection, CsrMatrix, LinearSolver, Preconditioner, SolveInfo, SolverKind,
    SolverParams,
};
use crate::core::operators::MaGradient;
use crate::core::pair_loops::{for_each_pair, summation_density, ViscousSum};
use crate::core::particles::{Kind, Particles};
use crate::core::shifting::{lind_shift, ShiftParams};
use crate::core::simd::Simd;
use crate::core::system::{StepError, System};

/// Form of the pressure equation (19) (§15 Q1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixedForm {
    /// ∇²p = ρ0∇·u*/Δt + α(ρ0 − ρ*)/Δt² [default].
    Additive,
    /// The divergence term weighted by (1 − α).
    Blended,
}

/// Reference density of the α term (§15 Q13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaRef {
    /// α(ρ0 − ρ*) literally (diverges in every case here: the kernel sum of the rows below the
    /// surface and next to `on_wall` walls is not ρ0 at rest).
    Rho0,
    /// α(ρ_i(0) − ρ*_i) with ρ_i(0) each particle's summation density at t = 0 [default].
    InitialSum,
    /// α(ρ0 − ρ*), but α = 0 for a particle that is, or has a neighbour that is, a free-surface particle.
    OffNearFs,
}

/// Where the α part of the pressure acts (`density_correction`, §15 Q13) [C, not in the paper].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DensityCorrection {
    /// (19) as one equation: ∇p of the whole solution corrects u^{n+1}, so the velocity that undoes a
    /// density error is kept into the next steps (the paper's reading; with `initial_sum` the dam break
    /// front error of CISPH2 is 0.19 against 0.11 with `position`).
    Velocity,
    /// The same total pressure and the same r^{n+1}, but the part of ∇p that the α source alone drives (a
    /// second solve with the same matrix, B = α rows only) is taken out of the stored u^{n+1}: the density
    /// term moves particles without leaving them a velocity [default].
    Position,
}

/// Pressure gradient of the correction step (§4 step 5, §15 Q4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PressureGradient {
    /// (4a): Σ_j m_j (p_i + p_j)/ρ0² ∇_iW_ij over all kinds. It equals the difference form plus
    /// 2 p_i Σ_j V_j ∇_iW_ij/ρ0, which the `on_wall` rows (s/2 from the first fluid row) make O(p_i/(ρ0 s))
    /// at every wall: at M = 7200 the dam break's near-wall particles get 5–7 g at step 1 and ISPH leaves
    /// the tank at the bottom-left corner at step 16.
    SphSymmetric,
    /// (1/ρ0) Σ_j V_j (p_j − p_i) ∇_iW_ij over all kinds [default].
    SphDifference,
    /// Ma's gradient (§7) over fluid and wall particles.
    Ma2007,
    /// The difference form renormalised, M_i⁻¹ (1/ρ0) Σ_j V_j (p_j − p_i) ∇_iW_ij with
    /// M_i = −Σ_j V_j F_ij r_ij ⊗ r_ij (∇_iW_ij = F_ij r_ij): exact for linear p on any non-degenerate support,
    /// as the CISPH2 Laplacian is; the plain difference form where det M_i < 0.01 (not in the paper).
    Corrected,
}

/// What the wall particles that `wall_surface` sets to p = 0 are to the other rows (`surface_walls`)
/// [C, not in the paper].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceWalls {
    /// Known p = 0 values in every fluid row, wall stencil and gradient sum that reaches them [default].
    Zero,
    /// Left out, as the air is: no fluid row, wall stencil or correction gradient reads them or the dummies
    /// behind them, so the operators near the contact line see the wall only where it is wet.
    Absent,
}

/// Whether the rows of the pressure equation read the dummy particles (`dummy_rows`) [C, not in the paper].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DummyRows {
    /// No row reads them: dummies enter only the kernel sums (ρ*, viscosity, ∇·u*) and the correction
    /// gradient (§8.1) [default].
    None,
    /// The fluid rows read them with the pressure §8.3 gives them after the solve, p_d = p_w + ρ0 g_eff ·
    /// (r_d − r_w) from the nearest wall particle w: the coefficient of d goes to w's column (dropped where
    /// w carries no unknown, p_w = 0) and ρ0 g_eff · (r_d − r_w) times it to the right-hand side. The
    /// operators near a wall then see a full support, so the hydrostatic state solves the ISPH and CISPH1
    /// rows next to the walls too. A dummy whose wall no row reads (`surface_walls: absent`) is left out.
    Extrapolated,
}

/// Particle shifting after the correction step [C, not in the paper].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shifting {
    /// Particles move with the fluid only [default].
    None,
    /// Lind et al. (2012), Fickian, with their anti-clustering term ([`lind_shift`]): δr_i = −A h |u_i| Δt ∇C_i
    /// over every kind (walls and dummies fill a wall particle's support, so there is no push off a wall).
    /// A particle that is or neighbours a free-surface particle shifts only along the surface. |δr| is
    /// capped at `shifting_max_over_s`·s and u is carried to the new position with its gradient.
    Lind2012,
}

/// Free-surface mode (§9, `fs.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FsModeParam {
    /// Zheng, Duan & Ma (2012) tests (a)–(e) on the candidates [default].
    Zheng2012,
    /// ρ*/ρ0 ≤ threshold only (the Fig. 5 baseline).
    DensityOnly,
    /// The initial surface, never re-detected.
    Static,
}

/// Normaliser of (20b) (§5.2, `cisph.normaliser`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormaliserParam {
    /// τ_i [default].
    Tau,
    /// tr Γ_i.
    Trace,
}

/// Kernel gradient inside CISPH1 (§5.2, `cisph1.gradient`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cisph1GradientParam {
    /// Σ V_j (p_j − p_i)∇W [default].
    Difference,
    /// Σ V_j p_j ∇W.
    Plain,
}

/// Which wall and dummy particles fill their direction in the free-surface census (`fs_wall_directions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FsWallDirections {
    /// Every wall and dummy particle in the support.
    All,
    /// Only the wet wall particles that are not `wall_surface` walls (those that take a Neumann row unless
    /// their Ma stencil is degenerate) and the dummies of those walls: the wall above the water is air to
    /// the census, so the top fluid particle next to a wall has an empty upward sector like any other
    /// surface particle (with `wall_surface: above_fluid`, which puts the wall at the water level at p = 0).
    Neumann,
}

/// Wall particles that take p = 0 as part of the free surface (`wall_surface`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallSurface {
    /// Every wet wall particle carries a Neumann row.
    None,
    /// A wet wall particle with ρ*/ρ0 ≤ `fs_rho_threshold` [default].
    Density,
    /// A wet wall particle with no fluid neighbour higher than itself (along −g_eff). A roof is always such
    /// a wall (no fluid lies above it), so under this rule a roof never carries a Neumann row.
    AboveFluid,
    /// As `above_fluid`, but walls that face down (inward normal n with n·up < −1/2: the roof and its
    /// corners) are left to the wet test: a roof that fluid touches carries its Neumann row, as any wet
    /// wall does [C, not in the paper].
    AboveFluidBelowRoof,
}

/// Linear solver (§10, §15 Q16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverChoice {
    /// Sparse LU up to `lu_max_unknowns` unknowns, BiCGSTAB + ILU(0) above (§10).
    Auto,
    /// faer sparse LU.
    SparseLu,
    /// BiCGSTAB with ILU(0) [default].
    BicgstabIlu0,
    /// BiCGSTAB with Jacobi.
    BicgstabJacobi,
    /// BiCGSTAB without preconditioner.
    Bicgstab,
}

/// Two-level correction of the BiCGSTAB preconditioner ([`CoarseCorrection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoarseCorrectionParam {
    /// The preconditioner alone [default].
    Off,
    /// Preconditioner plus coarse solve.
    Additive,
    /// Preconditioner, then the coarse solve on its residual.
    FineFirst,
    /// Coarse solve, then the preconditioner on its residual.
    CoarseFirst,
}

impl From<CoarseCorrectionParam> for CoarseCorrection {
    fn from(c: CoarseCorrectionParam) -> Self {
        match c {
            CoarseCorrectionParam::Off => CoarseCorrection::Off,
            CoarseCorrectionParam::Additive => CoarseCorrection::Additive,
            CoarseCorrectionParam::FineFirst => CoarseCorrection::FineFirst,
            CoarseCorrectionParam::CoarseFirst => CoarseCorrection::CoarseFirst,
        }
    }
}

/// Projection-method parameters; defaults are docs/method.md §11.1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProjectionParams {
    /// Mixing coefficient α of (19), 0.1 [P].
    pub alpha: f64,
    /// Additive (default) or blended form of (19) [?, §15 Q1].
    pub mixed_form: MixedForm,
    /// Reference density of the α term: initial_sum (default: each particle's kernel sum at t = 0),
    /// rho0 (the paper's literal reading, which diverges here), off_near_fs [C, §15 Q13].
    pub alpha_ref: AlphaRef,
    /// Only compressed particles (ρ* > ρ_ref) get an α source [C, not in the paper].
    pub alpha_compressed_only: bool,
    /// Where the α part of the pressure acts: position (default: it moves the particles but is not kept
    /// in their velocity; one more solve per step) or velocity (the paper's single equation) [C].
    pub density_correction: DensityCorrection,
    /// Correction gradient: sph_difference (default), sph_symmetric, ma2007 [C, §15 Q4].
    pub pressure_gradient: PressureGradient,
    /// β of a particle-scale term added to the correction gradient, 2β (p_i − p̄_i) Σ_j V_j ∇_iW_ij / ρ0
    /// with p̄_i the linear least-squares fit of the neighbours' pressures at x_i (i left out): zero for
    /// linear p, so hydrostatics stays exact with `corrected` or `ma2007`; on a particle-scale pressure it
    /// is β times what the symmetric form (4a) adds to the difference form, the part that makes the
    /// gradient the adjoint of the divergence (4b). 0 (default) leaves it out [C, not in the paper].
    pub gradient_stabilisation: f64,
    /// CISPH normaliser: tau (default) or trace [C, §15 Q6]; unused by ISPH.
    pub normaliser: NormaliserParam,
    /// CISPH1 kernel gradient: difference (default) or plain [C, §15 Q6]; used by CISPH1 only.
    pub cisph1_gradient: Cisph1GradientParam,
    /// Free-surface mode: zheng2012 (default), density_only, static [P/C, §9, §15 Q15].
    pub fs_mode: FsModeParam,
    /// Density-ratio threshold of the free-surface tests, 0.90 [P].
    pub fs_rho_threshold: f64,
    /// A fluid particle with fewer fluid and wall neighbours than this that its row reads (walls that
    /// `surface_walls: absent` leaves out do not count) is a free-surface particle whatever the tests say
    /// (a splash or filament, whose row would be empty or degenerate); 0 turns the rule off [C, not in the
    /// paper].
    pub fs_min_neighbours: usize,
    /// Under `fs_mode: zheng2012`, a fluid particle with ρ*/ρ0 at or below this is a free-surface particle
    /// whatever the tests of §9 say: a void opening inside the fluid (fluid parting from a wall, a cavity
    /// under a breaking wave), where no particle was on the surface in the last steps, so that none is a
    /// candidate. 0 (default) is off [C, not in the paper].
    #[serde(deserialize_with = "de_non_negative")]
    pub fs_rho_floor: f64,
    /// Steps of flag history that make candidates, 2 [P].
    pub fs_candidate_history_steps: usize,
    /// Linear solver [C]: bicgstab_ilu0 (default), sparse_lu, bicgstab_jacobi, bicgstab, or auto (LU for
    /// ≤ `lu_max_unknowns` unknowns). BiCGSTAB + ILU(0) is the default because the LU re-factors its
    /// pattern every step: measured 18 ms per solve against 1.5 ms (≈ 8 iterations) at M = 800.
    pub solver: SolverChoice,
    /// Largest system solved by LU under `auto` (§10: N ≲ 1e4) [C].
    pub lu_max_unknowns: usize,
    /// BiCGSTAB keeps its preconditioner (ILU(0) or Jacobi) for up to this many steps while the unknowns
    /// stay the same, and rebuilds it sooner when a solve needs more than twice the iterations of the
    /// last solve that built one; 1 rebuilds it every step [C]. The α solve of `density_correction:
    /// position` always reuses the step's own (same matrix). The result meets the same tolerance either
    /// way; only the iterations and the time change.
    pub preconditioner_reuse_steps: u32,
    /// A wet wall particle whose Ma stencil has S_nn / S_tt below this (its neighbours nearly all along
    /// the wall, [`MaGradient::normal_moment_ratio`]) gets no Neumann row and takes p = 0, as a dry wall;
    /// 0 (default) keeps every wet wall's row [C, not in the paper].
    pub wall_min_normal_moment: f64,
    /// BiCGSTAB + ILU(0): factor the pressure system in this many diagonal blocks (block Jacobi), factored
    /// and applied in parallel on a multi-threaded run; 1 is plain ILU(0) [C]. The blocks are runs of
    /// unknowns, which are then numbered by x (left to right) so that each block is a strip of the fluid;
    /// the result does not depend on the thread count. A weaker preconditioner, so more iterations for less
    /// time per iteration (docs/experiments.md, "Speed of the projection step"). 0 acts as 1.
    pub ilu_blocks: u32,
    /// BiCGSTAB + ILU(0): the relaxed modified ILU(0), MILU(ω), in [0, 1]: the fill that ILU(0) drops from
    /// a row is added, times ω, to its diagonal (at ω = 1 the row sums of LU are those of the matrix);
    /// 0 is plain ILU(0) [C]. The tolerance met is the same; only iterations and time change
    /// (docs/experiments.md, "Speed of the projection step").
    #[serde(deserialize_with = "de_unit_interval")]
    pub ilu_modified: f64,
    /// BiCGSTAB (any preconditioner): a two-level correction of the preconditioner by a coarse space of
    /// aggregates of unknowns, off (default), additive, fine_first or coarse_first [C, not in the paper].
    /// The tolerance met is the same; only iterations and time change. With `solver: bicgstab_jacobi` and
    /// `coarse_first` the Table-1 runs take 26–29 % fewer iterations than with MILU(0.8) in two blocks, and
    /// 12–29 % less CPU time (docs/experiments.md, "Speed of the projection step").
    pub coarse_correction: CoarseCorrectionParam,
    /// Strength threshold of the coarse space's aggregation, in [0, 1], 0.25 [C]: j may join i's
    /// aggregate when |a_ij| (row-scaled) is at least this times row i's largest off-diagonal |a_ik|.
    #[serde(deserialize_with = "de_unit_interval")]
    pub coarse_strength: f64,
    /// Relative (row-scaled) residual tolerance, 1e-10 [C]. The tolerance is relative to ‖B‖, which the
    /// hydrostatic part dominates, and BiCGSTAB starts from the last pressure: at 1e-8 it returns after 0–1
    /// iterations while perturbations below that level grow unchecked (still tank, CISPH2 with Ma's
    /// gradient: |u| 1e-9 → 1e-5 m/s in 2000 steps, diverging at t~ = 7.9; at 1e-10 it stays below 4e-4 m/s
    /// to t~ = 8.86, as with sparse LU).
    pub rtol: f64,
    /// Most BiCGSTAB iterations per solve [C].
    pub max_iters: u32,
    /// When an iterative solve fails, retry that step once with sparse LU [C]; the job fails only if LU
    /// fails too. The number of fallbacks is kept (`Projection::lu_fallbacks`).
    pub fallback_lu: bool,
    /// Row scaling of the system (every row's largest |a_ij| = 1) [C, §10].
    pub row_scaling: bool,
    /// η²/h² = 0.01 [P].
    pub eta2_over_h2: f64,
    /// Support of Ma's gradient weight over h (wall rows, ma2007 gradient), 2.0 [C].
    pub wall_grad_re_over_h: f64,
    /// Apply the velocity wall condition (§8.4) [C].
    pub velocity_wall_condition: bool,
    /// Which wet wall particles count as lying at or above the free surface and get p = 0 like a surface
    /// particle instead of a Neumann row [C, not in the paper]: without it the Neumann rows extrapolate
    /// pressures up the dry part of a wall, which pull the fluid up the walls.
    pub wall_surface: WallSurface,
    /// What the `wall_surface` walls are to the other rows: zero (default: known p = 0) or absent [C].
    pub surface_walls: SurfaceWalls,
    /// Which wall and dummy particles fill a direction in the free-surface census (NumB, NumC of §9):
    /// all of them, or only the walls that carry a Neumann row (wet, not `wall_surface`) and their
    /// dummies [C, not in the paper].
    pub fs_wall_directions: FsWallDirections,
    /// A wet wall particle whose fluid neighbours were all free-surface particles at the last step (spray
    /// or a thin film running up a wall) takes p = 0 like a `wall_surface` wall instead of a Neumann row.
    /// Such walls form small blocks anchored only through p = 0 neighbours, along which a linear ramp
    /// of p is nearly free (Ma's gradient is exact for it and n·∇p of a ramp along the wall is zero):
    /// a lone particle beside the wall then reads 10⁶ ρgL (violent sloshing, ISPH) [C, not in the paper].
    pub spray_walls_zero: bool,
    /// Whether the rows read the dummy particles: none (default, §8.1) or extrapolated (§8.3's dummy
    /// pressure in terms of the wall unknown) [C, not in the paper].
    pub dummy_rows: DummyRows,
    /// Particle shifting: none (default) or lind2012 [C, not in the paper].
    pub shifting: Shifting,
    /// A of Lind's diffusion coefficient D = A h |u| Δt, 2 (their value; range 1–6).
    pub shifting_a: f64,
    /// Largest shift per step over s, 0.2.
    pub shifting_max_over_s: f64,
    /// R of the anti-clustering term of the shift, 0 (plain ∇C, default). Lind et al. used 0.2; with 0.2
    /// CISPH2 leaves the tank in dam break A at M = 800 (step 770), where it runs with 0.
    pub shifting_tensile_r: f64,
    /// Particles at or next to the free surface shift along it (Lind et al.), or not at all (false,
    /// default).
    pub shifting_surface_along: bool,
    /// Collision distance over s of the MPS particle collision model (Koshizuka et al. 1998, Lee et al.
    /// 2011), applied last in the step: two fluid particles closer than this that approach each other
    /// exchange momentum along their line so that their normal relative velocity becomes
    /// −`collision_restitution` times itself, and move by Δt times the change. 0 (default) is off
    /// [C, not in the paper].
    #[serde(deserialize_with = "de_non_negative")]
    pub collision_distance: f64,
    /// Coefficient of restitution e of the collision model, 0.2; 0 ≤ e ≤ 1.
    #[serde(deserialize_with = "de_unit_interval")]
    pub collision_restitution: f64,
}

/// The range rule of a non-negative parameter (also ISPH_R's `stabilisation`, `weak_row_ratio`).
pub(crate) fn non_negative_finite(v: &f64) -> Result<(), String> {
    if *v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("must be ≥ 0, got {v}"))
    }
}

fn unit_interval(v: &f64) -> Result<(), String> {
    if (0.0..=1.0).contains(v) {
        Ok(())
    } else {
        Err(format!("must be in [0, 1], got {v}"))
    }
}

/// Reads an f64 and applies `check` to it, so that a range error carries the key's path.
fn checked_f64<'de, D: serde::Deserializer<'de>>(
    d: D,
    check: fn(&f64) -> Result<(), String>,
) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(&v).map_err(serde::de::Error::custom)?;
    Ok(v)
}

fn de_non_negative<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    checked_f64(d, non_negative_finite)
}

fn de_unit_interval<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    checked_f64(d, unit_interval)
}

impl Default for ProjectionParams {
    fn default() -> Self {
        Self {
            alpha: 0.1,
            mixed_form: MixedForm::Additive,
            alpha_ref: AlphaRef::InitialSum,
            alpha_compressed_only: false,
            density_correction: DensityCorrection::Position,
            pressure_gradient: PressureGradient::SphDifference,
            gradient_stabilisation: 0.0,
            normaliser: NormaliserParam::Tau,
            cisph1_gradient: Cisph1GradientParam::Difference,
            fs_mode: FsModeParam::Zheng2012,
            fs_rho_threshold: 0.90,
            fs_candidate_history_steps: 2,
            fs_min_neighbours: 6,
            fs_rho_floor: 0.0,
            solver: SolverChoice::BicgstabIlu0,
            lu_max_unknowns: 10_000,
            preconditioner_reuse_steps: 1,
            ilu_blocks: 1,
            ilu_modified: 0.0,
            coarse_correction: CoarseCorrectionParam::Off,
            coarse_strength: 0.25,
            wall_min_normal_moment: 0.0,
            rtol: 1e-10,
            max_iters: 1000,
            fallback_lu: true,
            row_scaling: true,
            eta2_over_h2: 0.01,
            wall_grad_re_over_h: 2.0,
            velocity_wall_condition: true,
            wall_surface: WallSurface::Density,
            surface_walls: SurfaceWalls::Zero,
            fs_wall_directions: FsWallDirections::All,
            spray_walls_zero: false,
            dummy_rows: DummyRows::None,
            shifting: Shifting::None,
            shifting_a: 2.0,
            shifting_max_over_s: 0.2,
            shifting_tensile_r: 0.0,
            shifting_surface_along: false,
            collision_distance: 0.0,
            collision_restitution: 0.2,
        }
    }
}

impl ProjectionParams {
    fn fs_params(&self) -> FsParams {
        FsParams {
            mode: match self.fs_mode {
                FsModeParam::Zheng2012 => FsMode::Zheng2012,
                FsModeParam::DensityOnly => FsMode::DensityOnly,
                FsModeParam::Static => FsMode::Static,
            },
            rho_threshold: self.fs_rho_threshold,
            candidate_history_steps: self.fs_candidate_history_steps,
            rho_floor: self.fs_rho_floor,
            ..FsParams::default()
        }
    }

    /// The SPH Laplacian options these parameters give (normaliser, CISPH1 gradient).
    pub fn corrected_options(&self) -> CorrectedOptions {
        CorrectedOptions {
            normaliser: match self.normaliser {
                NormaliserParam::Tau => Normaliser::Tau,
                NormaliserParam::Trace => Normaliser::Trace,
            },
            cisph1_gradient: match self.cisph1_gradient {
                Cisph1GradientParam::Difference => Cisph1Gradient::Difference,
                Cisph1GradientParam::Plain => Cisph1Gradient::Plain,
            },
        }
    }

    fn solver_kind(&self, unknowns: usize) -> SolverKind {
        let ilu = SolverKind::Bicgstab { preconditioner: Preconditioner::Ilu0 };
        match self.solver {
            SolverChoice::Auto if unknowns <= self.lu_max_unknowns => SolverKind::SparseLu,
            SolverChoice::Auto => ilu,
            SolverChoice::SparseLu => SolverKind::SparseLu,
            SolverChoice::BicgstabIlu0 => ilu,
            SolverChoice::BicgstabJacobi => SolverKind::Bicgstab { preconditioner: Preconditioner::Jacobi },
            SolverChoice::Bicgstab => SolverKind::Bicgstab { preconditioner: Preconditioner::None },
        }
    }
}

/// What the rows of inner (non-free-surface fluid) particles read, at r*.
pub struct PpeContext<'a> {
    /// SPH operator over fluid and wall particles (dummies excluded, §5), V = m/ρ0.
    pub op: SphOperator<'a>,
    /// Predicted velocities u* (m/s).
    pub u_star: &'a [[f64; 2]],
    /// Intermediate densities ρ* (kg/m³).
    pub rho_star: &'a [f64],
    /// (∇·u*)_i by (4b) with ρ → ρ0 over all kinds (1/s).
    pub div: &'a [f64],
    /// α per particle (α, or 0 near the surface under `off_near_fs`).
    pub alpha: &'a [f64],
    /// Reference density of the α term per particle (kg/m³).
    pub rho_ref: &'a [f64],
    /// Weight β_u of the divergence term: 1 (additive) or 1 − α (blended).
    pub beta_u: f64,
    /// ρ0 (kg/m³).
    pub rho0: f64,
    /// Δt (s).
    pub dt: f64,
}

/// The seam where a method supplies its inner rows of the pressure system (§10): ISPH and CISPH use
/// [`SphRows`]; ISPH_R plugs in its Rankine-source rows (§6.4) here.
pub trait InnerRows: Send + Sync {
    /// Push the row of inner particle `i` into `out` as (particle, coefficient), diagonal first, any
    /// particle that carries a pressure (fluid, free surface, wall; a dummy under `dummy_rows:
    /// extrapolated`) as a column; return the right-hand side. Columns of free-surface particles are
    /// dropped by the caller (p = 0); a dummy's goes to its wall particle's column, its extrapolation to
    /// the right-hand side.
    fn row(&self, ctx: &PpeContext, i: usize, out: &mut Vec<(u32, f64)>) -> f64;

    /// The α part of the right-hand side that `row` returns for inner particle `i` (the density term of
    /// (19) in this row's scaling), for `density_correction: position`.
    fn density_rhs(&self, ctx: &PpeContext, i: usize) -> f64 {
        ctx.alpha[i] * (ctx.rho_ref[i] - ctx.rho_star[i]) / (ctx.dt * ctx.dt)
    }

    /// Whether `row` or `fallback_row` reads `ctx.div`, the SPH divergence of u*. The step computes the
    /// divergence only then: ISPH_R's own rows take the velocity term from u* at the circle points instead.
    fn reads_divergence(&self) -> bool {
        true
    }

    /// Whether the method has fallback rows: a second set of inner rows that the step's pressure system is
    /// rebuilt with when the system of `row`s does not solve (ISPH_R's `fallback_isph_rows`).
    fn has_fallback(&self) -> bool {
        false
    }

    /// The fallback row of inner particle `i`, pushed and returned as `row` does. Called only where
    /// `has_fallback` is true.
    fn fallback_row(&self, _ctx: &PpeContext, _i: usize, _out: &mut Vec<(u32, f64)>) -> f64 {
        unreachable!("fallback rows asked of a method without them")
    }
}

/// Rows of the SPH Laplacians (§5.1, §5.2) with B_i = β_u ρ0 (∇·u*)_i/Δt + α_i(ρ_ref,i − ρ*_i)/Δt².
#[derive(Debug, Clone, Copy)]
pub struct SphRows {
    /// Which Laplacian.
    pub laplacian: Laplacian,
    /// Its options.
    pub options: CorrectedOptions,
}

impl InnerRows for SphRows {
    fn row(&self, ctx: &PpeContext, i: usize, out: &mut Vec<(u32, f64)>) -> f64 {
        ctx.op.laplacian_row(self.laplacian, self.options, i, out);
        ctx.beta_u * ctx.rho0 * ctx.div[i] / ctx.dt + self.density_rhs(ctx, i)
    }
}

/// Rows of one block of unknowns, assembled in parallel and copied into the CSR matrix in order.
#[derive(Debug, Default)]
struct RowChunk {
    /// (unknown column, coefficient) of every row of the chunk, rows one after the other.
    entries: Vec<(usize, f64)>,
    /// Entries per row.
    lengths: Vec<u32>,
    /// Right-hand sides.
    rhs: Vec<f64>,
    /// Particle-indexed scratch row.
    scratch: Vec<(u32, f64)>,
}

/// Unknowns per assembly chunk.
const CHUNK_ROWS: usize = 256;

/// What the last pressure solve looked like, for tests and diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PressureSolveStats {
    /// Unknowns of the system (inner fluid + wet wall particles).
    pub unknowns: usize,
    /// Stored entries.
    pub nnz: usize,
    /// Free-surface detection counts.
    pub fs: FsCounts,
    /// The solver's report.
    pub solve: Option<SolveInfo>,
}

/// A projection method (ISPH, CISPH1, CISPH2) with its workspace.
pub struct Projection {
    name: &'static str,
    params: ProjectionParams,
    rows: Box<dyn InnerRows>,
    pos_n: Vec<[f64; 2]>,
    vel_n: Vec<[f64; 2]>,
    u_star: Vec<[f64; 2]>,
    visc: Vec<[f64; 2]>,
    /// 2 m_j ν/ρ0 per particle (set in `prepare`), the pair-independent factor of the viscous term
    visc_coef: Vec<f64>,
    div: Vec<f64>,
    alpha_i: Vec<f64>,
    rho_ref: Vec<f64>,
    rho_ref_step: Vec<f64>,
    rho_ratio: Vec<f64>,
    vol: Vec<f64>,
    include: Vec<bool>,
    ma_include: Vec<bool>,
    grad_include: Vec<bool>,
    surface_wall: Vec<bool>,
    /// Which particles fill a direction in the free-surface census (`fs_wall_directions: neumann`).
    fs_walls_fill: Vec<bool>,
    fs_cur: Vec<bool>,
    fs_hist: FsHistory,
    col_of: Vec<u32>,
    is_unknown: Vec<bool>,
    unknowns: Vec<u32>,
    chunks: Vec<RowChunk>,
    matrix: CsrMatrix,
    rhs: Vec<f64>,
    x: Vec<f64>,
    rhs_alpha: Vec<f64>,
    x_alpha: Vec<f64>,
    p_alpha: Vec<f64>,
    grad_alpha: Vec<[f64; 2]>,
    solver: LinearSolver,
    /// The unknowns when the solver's preconditioner was built, the steps since, and the iterations of
    /// that solve (`preconditioner_reuse_steps`).
    prec_unknowns: Vec<u32>,
    prec_age: u32,
    prec_iterations: u32,
    nearest_wall: Vec<u32>,
    grad: Vec<[f64; 2]>,
    /// shift δr and velocity change of each particle (`shifting`)
    shift: Vec<([f64; 2], [f64; 2])>,
    /// velocity change of each particle from its collisions (`collision_distance`)
    collide: Vec<[f64; 2]>,
    stats: PressureSolveStats,
    fallbacks: u64,
    /// steps whose system was rebuilt with the fallback rows
    row_fallbacks: u64,
}

impl Projection {
    /// A projection method named `name` with the inner-row builder `rows`.
    pub fn with_rows(name: &'static str, params: ProjectionParams, rows: Box<dyn InnerRows>) -> Self {
        Self {
            name,
            params,
            rows,
            pos_n: Vec::new(),
            vel_n: Vec::new(),
            u_star: Vec::new(),
            visc: Vec::new(),
            visc_coef: Vec::new(),
            div: Vec::new(),
            alpha_i: Vec::new(),
            rho_ref: Vec::new(),
            rho_ref_step: Vec::new(),
            rho_ratio: Vec::new(),
            vol: Vec::new(),
            include: Vec::new(),
            ma_include: Vec::new(),
            grad_include: Vec::new(),
            surface_wall: Vec::new(),
            fs_walls_fill: Vec::new(),
            fs_cur: Vec::new(),
            fs_hist: FsHistory::default(),
            col_of: Vec::new(),
            is_unknown: Vec::new(),
            unknowns: Vec::new(),
            chunks: Vec::new(),
            matrix: CsrMatrix::new(0),
            rhs: Vec::new(),
            x: Vec::new(),
            rhs_alpha: Vec::new(),
            x_alpha: Vec::new(),
            p_alpha: Vec::new(),
            grad_alpha: Vec::new(),
            solver: LinearSolver::new(),
            prec_unknowns: Vec::new(),
            prec_age: u32::MAX,
            prec_iterations: 0,
            nearest_wall: Vec::new(),
            grad: Vec::new(),
            shift: Vec::new(),
            collide: Vec::new(),
            stats: PressureSolveStats::default(),
            fallbacks: 0,
            row_fallbacks: 0,
        }
    }

    /// How many BiCGSTAB preconditioners the pressure solves built so far (`preconditioner_reuse_steps`).
    pub fn preconditioner_builds(&self) -> u64 {
        self.solver.preconditioner_builds()
    }

    /// ISPH: Laplacian (20a).
    pub fn isph(params: ProjectionParams) -> Self {
        let options = params.corrected_options();
        Self::with_rows("isph", params, Box::new(SphRows { laplacian: Laplacian::Isph, options }))
    }

    /// CISPH1: (20b) with the kernel gradient (20c).
    pub fn cisph1(params: ProjectionParams) -> Self {
        let options = params.corrected_options();
        Self::with_rows("cisph1", params, Box::new(SphRows { laplacian: Laplacian::Cisph1, options }))
    }

    /// CISPH2: (20b) with the corrected gradient (20d).
    pub fn cisph2(params: ProjectionParams) -> Self {
        let options = params.corrected_options();
        Self::with_rows("cisph2", params, Box::new(SphRows { laplacian: Laplacian::Cisph2, options }))
    }

    /// Its parameters.
    pub fn params(&self) -> &ProjectionParams {
        &self.params
    }

    /// Iterative solves that failed and were redone by sparse LU.
    pub fn lu_fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Steps whose pressure system was rebuilt with the fallback rows (ISPH_R's `fallback_isph_rows`).
    pub fn row_fallbacks(&self) -> u64 {
        self.row_fallbacks
    }

    /// Statistics of the last pressure solve.
    pub fn last_solve(&self) -> PressureSolveStats {
        self.stats
    }

    /// The last pressure system: matrix, right-hand side, solution, and the particle of each unknown.
    pub fn last_system(&self) -> (&CsrMatrix, &[f64], &[f64], &[u32]) {
        (&self.matrix, &self.rhs, &self.x, &self.unknowns)
    }

    /// Kernel sum ρ_i = Σ_j m_j W_ij + m_i W(0) over all kinds at the current positions, into `out`.
    fn summation_density(sys: &System, out: &mut [f64]) {
        let p = &sys.particles;
        let k = sys.kernel;
        let simd = Simd::best();
        let one = |i: usize| summation_density(i, &p.pos, &p.mass, k, sys.nbrs.of(i), simd);
        if sys.threads > 1 {
            out.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, o)| *o = one(i));
        } else {
            out.iter_mut().enumerate().for_each(|(i, o)| *o = one(i));
        }
    }

    /// Initial free surface (§9, [C]): a fluid particle is on the surface when one of the four lattice
    /// neighbour places r ± s e_x, r ± s e_y holds no fluid particle and no submerged wall or dummy particle
    /// within 0.75 s (the on_wall wall rows sit s/2 along and s/2 across, 0.71 s, from a wall-side place). A
    /// wall or dummy particle is submerged when a fluid particle in its list lies higher than it: the dry wall
    /// above the water does not close the surface, so the top particles next to the side walls are surface
    /// particles too. On the initial lattices this is the whole top row and, for the dam break, the face
    /// column.
    fn initial_surface(sys: &System, out: &mut [bool]) {
        let p = &sys.particles;
        let s = sys.s;
        let tol2 = (0.75 * s) * (0.75 * s);
        for i in 0..p.len() {
            out[i] = false;
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let xi = p.pos[i];
            for d in [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] {
                let place = [xi[0] + s * d[0], xi[1] + s * d[1]];
                let filled =
                    sys.nbrs.of(i).iter().any(|&j| {
                        let j = j as usize;
                        let q = p.pos[j];
                        let (dx, dy) = (q[0] - place[0], q[1] - place[1]);
                        dx * dx + dy * dy < tol2
                            && (p.kind[j] == Kind::Fluid
                                || sys.nbrs.of(j).iter().any(|&f| {
                                    p.kind[f as usize] == Kind::Fluid && p.pos[f as usize][1] > q[1]
                                }))
                    });
                if !filled {
                    out[i] = true;
                    break;
                }
            }
        }
    }

    /// Steps (1)–(4): prediction, neighbours and ρ* at r*, free-surface identification, pressure solve and
    /// dummy pressures. Leaves the particles at r* with p^{n+1}; `pos_n`, `vel_n` hold r^n, u^n.
    pub fn predict_and_solve(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        let mut info = StepInfo::default();
        let n = sys.particles.len();
        let rho0 = sys.physics.rho0;
        let nu = sys.physics.nu;
        let g = sys.body_force.at(sys.t);
        let eta2 = self.params.eta2_over_h2 * sys.kernel.h * sys.kernel.h;
        self.pos_n.copy_from_slice(&sys.particles.pos);
        self.vel_n.copy_from_slice(&sys.particles.vel);

        // (1) prediction; viscosity with last step's lists at r^n (see the file header)
        {
            let p = &sys.particles;
            let k = sys.kernel;
            let nbrs = &sys.nbrs;
            let coef = &self.visc_coef;
            // Σ_j 2 m_j ν/ρ0 (r·∇W)/(r² + η²) u_ij, with r·∇W = F r²
            let sum = ViscousSum { pos: &p.pos, vel: &p.vel, coef, kernel: k, eta2 };
            let simd = Simd::best();
            let visc_of = |i: usize| -> [f64; 2] {
                if nu == 0.0 {
                    return [0.0; 2];
                }
                sum.at(i, nbrs.of(i), simd)
            };
            if sys.threads > 1 {
                self.visc.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, v)| *v = visc_of(i));
            } else {
                self.visc.iter_mut().enumerate().for_each(|(i, v)| *v = visc_of(i));
            }
        }
        {
            let p = &mut sys.particles;
            for i in 0..n {
                let u = [
                    p.vel[i][0] + dt * (g[0] + self.visc[i][0]),
                    p.vel[i][1] + dt * (g[1] + self.visc[i][1]),
                ];
                self.u_star[i] = u;
                if p.kind[i] == Kind::Fluid {
                    p.pos[i] = [p.pos[i][0] + dt * u[0], p.pos[i][1] + dt * u[1]];
                }
            }
        }

        // (2) neighbours and ρ* at r*
        let t0 = Instant::now();
        sys.update_neighbours();
        info.t_neighbours = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let mut rho_star = std::mem::take(&mut sys.particles.rho);
        Self::summation_density(sys, &mut rho_star);
        sys.particles.rho = rho_star;
        for i in 0..n {
            self.rho_ratio[i] = sys.particles.rho[i] / rho0;
        }
        let mut t_assembly = t1.elapsed().as_secs_f64();

        // unknowns: inner fluid and wet wall particles; Ma's stencils see fluid and wet walls only, so a dry
        // wall particle (p = 0) never enters a wet wall's row. The wet walls that `wall_surface` puts at the
        // surface take p = 0 too; under `surface_walls: absent` no stencil or row sees them either.
        let up = {
            let norm = g[0].hypot(g[1]);
            if norm > 0.0 {
                [-g[0] / norm, -g[1] / norm]
            } else {
                [0.0, 1.0]
            }
        };
        let absent = self.params.surface_walls == SurfaceWalls::Absent;
        {
            let p = &sys.particles;
            let (wall_surface, threshold) = (self.params.wall_surface, self.params.fs_rho_threshold);
            let spray = self.params.spray_walls_zero;
            let (nbrs, rho_ratio) = (&sys.nbrs, &self.rho_ratio);
            // (in Ma's stencils, at the surface)
            let one = |i: usize| -> (bool, bool) {
                match p.kind[i] {
                    Kind::Fluid => (true, false),
                    Kind::Wall => {
                        if !nbrs.of(i).iter().any(|&j| p.kind[j as usize] == Kind::Fluid) {
                            return (false, false);
                        }
                        // `spray_walls_zero`: every fluid neighbour was at the surface at the last step
                        let spray_only = spray
                            && !nbrs
                                .of(i)
                                .iter()
                                .any(|&j| p.kind[j as usize] == Kind::Fluid && !p.free_surface[j as usize]);
                        let surface = spray_only
                            || match wall_surface {
                                WallSurface::None => false,
                                WallSurface::Density => rho_ratio[i] <= threshold,
                                WallSurface::AboveFluidBelowRoof
                                    if p.normal[i][0] * up[0] + p.normal[i][1] * up[1] < -0.5 =>
                                {
                                    false
                                }
                                WallSurface::AboveFluid | WallSurface::AboveFluidBelowRoof => {
                                    !nbrs.of(i).iter().any(|&j| {
                                        let q = p.pos[j as usize];
                                        let xi = p.pos[i];
                                        p.kind[j as usize] == Kind::Fluid
                                            && (q[0] - xi[0]) * up[0] + (q[1] - xi[1]) * up[1] > 0.0
                                    })
                                }
                            };
                        (!(absent && surface), surface)
                    }
                    Kind::Dummy => (false, false),
                }
            };
            let set = |(i, (m, w)): (usize, (&mut bool, &mut bool))| (*m, *w) = one(i);
            if sys.threads > 1 {
                self.ma_include
                    .par_iter_mut()
                    .zip(self.surface_wall.par_iter_mut())
                    .enumerate()
                    .with_min_len(256)
                    .for_each(set);
            } else {
                self.ma_include.iter_mut().zip(self.surface_wall.iter_mut()).enumerate().for_each(set);
            }
            // what the rows read: no surface wall under `absent`; a dummy only under `dummy_rows:
            // extrapolated`, and only when its wall is read
            let dummies = self.params.dummy_rows == DummyRows::Extrapolated;
            if absent || dummies {
                let read_wall = |w: usize| !(absent && self.surface_wall[w]);
                for i in 0..n {
                    self.include[i] = match p.kind[i] {
                        Kind::Dummy => {
                            let w = self.nearest_wall[i];
                            dummies && w != u32::MAX && read_wall(w as usize)
                        }
                        _ => read_wall(i),
                    };
                }
            }
        }
        // (3) free surface at r*
        let neumann_walls = self.params.fs_wall_directions == FsWallDirections::Neumann;
        if neumann_walls {
            let kind = &sys.particles.kind;
            for i in 0..n {
                if kind[i] == Kind::Wall {
                    // wet and not a surface wall: the Neumann rows
                    self.fs_walls_fill[i] = self.ma_include[i] && !self.surface_wall[i];
                }
            }
            for i in 0..n {
                if kind[i] == Kind::Dummy {
                    let w = self.nearest_wall[i];
                    self.fs_walls_fill[i] = w != u32::MAX && self.fs_walls_fill[w as usize];
                }
            }
        }
        let fs_counts = {
            let input = FsInput {
                pos: &sys.particles.pos,
                kind: &sys.particles.kind,
                rho_ratio: &self.rho_ratio,
                neighbours: &sys.nbrs,
                previous: &self.fs_hist.previous,
                before_previous: &self.fs_hist.before_previous,
                walls_fill: neumann_walls.then_some(&self.fs_walls_fill[..]),
            };
            detect_free_surface(&self.params.fs_params(), &input, &mut self.fs_cur, sys.threads > 1)
        };
        // a fluid particle with fewer than `fs_min_neighbours` fluid or wall neighbours that its row reads
        // (a splash, a thin filament, a particle under a roof that `surface_walls: absent` leaves out) is a
        // surface particle whatever the tests say: its row would be empty or degenerate
        let min_nb = self.params.fs_min_neighbours;
        if min_nb > 0 {
            let (kind, nbrs, read) = (&sys.particles.kind, &sys.nbrs, &self.include);
            let one = |i: usize, fs: &mut bool| {
                if kind[i] == Kind::Fluid && !*fs && too_few_read_neighbours(i, kind, read, nbrs, min_nb) {
                    *fs = true;
                }
            };
            if sys.threads > 1 {
                self.fs_cur.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, fs)| one(i, fs));
            } else {
                self.fs_cur.iter_mut().enumerate().for_each(|(i, fs)| one(i, fs));
            }
        }
        sys.particles.free_surface.copy_from_slice(&self.fs_cur);
        self.fs_hist.advance(&mut self.fs_cur);

        // (4) pressure equation
        let t2 = Instant::now();
        let p = &sys.particles;
        let fs = &p.free_surface;
        // divergence (4b) with ρ → ρ0 over all kinds, where the rows read it (they stay 0 otherwise), and
        // α per particle
        if self.rows.reads_divergence() {
            let k = sys.kernel;
            let nbrs = &sys.nbrs;
            let u_star = &self.u_star;
            let div_of = |i: usize| -> f64 {
                if p.kind[i] != Kind::Fluid || fs[i] {
                    return 0.0;
                }
                let mut d = 0.0;
                // the kernel factors a batch of neighbours at a time (pair_loops.rs), the sum in list order
                let kern = |r: f64| (0.0, k.grad_factor_select(r));
                for_each_pair(Simd::best(), p.pos[i], &p.pos, nbrs.of(i), kern, |j, r, _, f| {
                    let uij = [u_star[i][0] - u_star[j][0], u_star[i][1] - u_star[j][1]];
                    d += p.mass[j] * f * (uij[0] * r[0] + uij[1] * r[1]);
                    true
                });
                -d / rho0
            };
            if sys.threads > 1 {
                self.div.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, o)| *o = div_of(i));
            } else {
                self.div.iter_mut().enumerate().for_each(|(i, o)| *o = div_of(i));
            }
        }
        let alpha = self.params.alpha;
        for i in 0..n {
            self.alpha_i[i] = match self.params.alpha_ref {
                AlphaRef::OffNearFs if fs[i] || sys.nbrs.of(i).iter().any(|&j| fs[j as usize]) => 0.0,
                _ => alpha,
            };
            let rho_star = p.rho[i];
            self.rho_ref_step[i] = if self.params.alpha_compressed_only {
                self.rho_ref[i].min(rho_star)
            } else {
                self.rho_ref[i]
            };
        }
        let beta_u = match self.params.mixed_form {
            MixedForm::Additive => 1.0,
            MixedForm::Blended => 1.0 - alpha,
        };
        let ma = MaGradient {
            pos: &p.pos,
            nbrs: &sys.nbrs,
            include: &self.ma_include,
            re: self.params.wall_grad_re_over_h * sys.kernel.h,
        };
        self.unknowns.clear();
        {
            // which particles carry an unknown, in parallel (a wall's test builds Ma's stencil); then their
            // columns in particle order
            let (nbrs, ma_include, surface_wall) = (&sys.nbrs, &self.ma_include, &self.surface_wall);
            let min_normal = self.params.wall_min_normal_moment;
            let unknown = |i: usize| match p.kind[i] {
                Kind::Fluid => !fs[i],
                Kind::Wall => {
                    ma_include[i]
                        && !surface_wall[i]
                        && wall_is_wet(&ma, &p.kind, nbrs, i, p.normal[i], min_normal)
                }
                Kind::Dummy => false,
            };
            if sys.threads > 1 {
                self.is_unknown
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(256)
                    .for_each(|(i, f)| *f = unknown(i));
            } else {
                self.is_unknown.iter_mut().enumerate().for_each(|(i, f)| *f = unknown(i));
            }
            for i in 0..n {
                if self.is_unknown[i] {
                    self.col_of[i] = self.unknowns.len() as u32;
                    self.unknowns.push(i as u32);
                } else {
                    self.col_of[i] = u32::MAX;
                }
            }
            if self.params.ilu_blocks > 1 {
                // `ilu_blocks`: number the unknowns left to right (ties by particle), so that the blocks of
                // consecutive unknowns are strips of the fluid with short interfaces
                let pos = &p.pos;
                // (a total order, ties by particle: the parallel sort gives the same numbering)
                let by_x =
                    |a: &u32, b: &u32| pos[*a as usize][0].total_cmp(&pos[*b as usize][0]).then(a.cmp(b));
                if sys.threads > 1 {
                    self.unknowns.par_sort_unstable_by(by_x);
                } else {
                    self.unknowns.sort_unstable_by(by_x);
                }
                for (c, &i) in self.unknowns.iter().enumerate() {
                    self.col_of[i as usize] = c as u32;
                }
            }
        }
        let nu_k = self.unknowns.len();
        let n_chunks = nu_k.div_ceil(CHUNK_ROWS);
        if self.chunks.len() < n_chunks {
            self.chunks.resize_with(n_chunks, RowChunk::default);
        }
        let ctx = PpeContext {
            op: SphOperator::new(
                &p.pos,
                &self.vol,
                sys.kernel,
                self.params.eta2_over_h2,
                &sys.nbrs,
                &self.include,
            ),
            u_star: &self.u_star,
            rho_star: &p.rho,
            div: &self.div,
            alpha: &self.alpha_i,
            rho_ref: &self.rho_ref_step,
            beta_u,
            rho0,
            dt,
        };
        let rows = &*self.rows;
        let unknowns = &self.unknowns;
        let col_of = &self.col_of;
        let (u_star, vel_n) = (&self.u_star, &self.vel_n);
        let dummies_read = self.params.dummy_rows == DummyRows::Extrapolated;
        let nearest_wall = &self.nearest_wall;
        let fill = |c: usize, chunk: &mut RowChunk, fallback: bool| -> Result<(), usize> {
            chunk.entries.clear();
            chunk.lengths.clear();
            chunk.rhs.clear();
            let a = c * CHUNK_ROWS;
            let b = ((c + 1) * CHUNK_ROWS).min(nu_k);
            for &i in &unknowns[a..b] {
                let i = i as usize;
                chunk.scratch.clear();
                let rhs = match p.kind[i] {
                    Kind::Fluid if fallback => rows.fallback_row(&ctx, i, &mut chunk.scratch),
                    Kind::Fluid => rows.row(&ctx, i, &mut chunk.scratch),
                    _ => wall_neumann_row(
                        &ma,
                        i,
                        p.normal[i],
                        u_star[i],
                        vel_n[i],
                        [0.0; 2], // walls at rest in the computational frame
                        rho0,
                        dt,
                        &mut chunk.scratch,
                    )
                    .ok_or(i)?,
                };
                let before = chunk.entries.len();
                let mut rhs = rhs;
                for &(j, v) in &chunk.scratch {
                    let mut j = j as usize;
                    if dummies_read && p.kind[j] == Kind::Dummy {
                        // p_d = p_w + ρ0 g_eff·(r_d − r_w) (§8.3): the known part to the right-hand side
                        let w = nearest_wall[j] as usize;
                        let dr = [p.pos[j][0] - p.pos[w][0], p.pos[j][1] - p.pos[w][1]];
                        rhs -= v * rho0 * (g[0] * dr[0] + g[1] * dr[1]);
                        j = w;
                    }
                    let cj = col_of[j];
                    if cj != u32::MAX {
                        chunk.entries.push((cj as usize, v));
                    }
                }
                // sorted and merged here, in parallel, as `push_row` would
                let len = canonical_row(&mut chunk.entries[before..]);
                chunk.entries.truncate(before + len);
                chunk.lengths.push(len as u32);
                chunk.rhs.push(rhs);
            }
            Ok(())
        };
        // the rows in chunks, in parallel, then copied into the matrix in order
        let threads = sys.threads;
        let assemble =
            |fallback: bool, chunks: &mut [RowChunk], matrix: &mut CsrMatrix, rhs: &mut Vec<f64>| {
                let filled: Result<(), usize> = if threads > 1 {
                    chunks.par_iter_mut().enumerate().try_for_each(|(c, ch)| fill(c, ch, fallback))
                } else {
                    chunks.iter_mut().enumerate().try_for_each(|(c, ch)| fill(c, ch, fallback))
                };
                filled?;
                matrix.clear(nu_k);
                rhs.clear();
                for ch in chunks.iter() {
                    matrix.extend_canonical_rows(&ch.entries, &ch.lengths);
                    rhs.extend_from_slice(&ch.rhs);
                }
                Ok(())
            };
        let degenerate = |i: usize| StepError::Solver {
            reason: format!("degenerate wall stencil at particle {i}"),
            step: sys.step,
            t_tilde: sys.t_tilde(),
        };
        assemble(false, &mut self.chunks[..n_chunks], &mut self.matrix, &mut self.rhs).map_err(degenerate)?;
        let split = self.params.density_correction == DensityCorrection::Position && alpha != 0.0;
        if split {
            self.rhs_alpha.clear();
            self.rhs_alpha.extend(self.unknowns.iter().map(|&i| {
                let i = i as usize;
                if p.kind[i] == Kind::Fluid {
                    rows.density_rhs(&ctx, i)
                } else {
                    0.0
                }
            }));
            self.x_alpha.clear();
            self.x_alpha.extend(self.unknowns.iter().map(|&i| self.p_alpha[i as usize]));
        }
        self.x.clear();
        self.x.extend(self.unknowns.iter().map(|&i| p.p[i as usize]));
        t_assembly += t2.elapsed().as_secs_f64();
        info.t_assembly = t_assembly;

        let t3 = Instant::now();
        let kind = self.params.solver_kind(nu_k);
        // keep the preconditioner while the unknowns are the same ones, for a limited age (no bookkeeping
        // at all unless a preconditioner may be kept)
        let track = matches!(kind, SolverKind::Bicgstab { .. }) && self.params.preconditioner_reuse_steps > 1;
        let reuse = track
            && self.prec_age < self.params.preconditioner_reuse_steps - 1
            && self.prec_unknowns == self.unknowns;
        let mut sp = SolverParams {
            kind,
            rtol: self.params.rtol,
            max_iters: self.params.max_iters,
            row_scaling: self.params.row_scaling,
            reuse_preconditioner: reuse,
            ilu_blocks: self.params.ilu_blocks,
            ilu_modified: self.params.ilu_modified,
            coarse_correction: self.params.coarse_correction.into(),
            coarse_strength: self.params.coarse_strength,
        };
        self.solver.set_parallel(sys.threads > 1);
        let lu_before = self.fallbacks;
        // `fallback_isph_rows`: a system that does not solve is rebuilt once with the fallback rows
        let (mut row_fallback, mut own_rows_failure, mut t_rebuild) = (false, None::<String>, 0.0);
        let solved = if nu_k > 0 {
            loop {
                let first = self.solver.solve(&self.matrix, &self.rhs, &mut self.x, &sp);
                match (&first, sp.reuse_preconditioner) {
                    _ if !track => {}
                    (Ok(info), false) => {
                        self.prec_unknowns.clear();
                        self.prec_unknowns.extend_from_slice(&self.unknowns);
                        self.prec_age = 0;
                        self.prec_iterations = info.iterations;
                    }
                    (Ok(info), true) => {
                        self.prec_age += 1;
                        if info.iterations > 2 * self.prec_iterations.max(1) {
                            self.prec_age = u32::MAX; // rebuild next step
                        }
                    }
                    (Err(_), _) => self.prec_age = u32::MAX,
                }
                let result = match first {
                    Err(e) if self.params.fallback_lu && sp.kind != SolverKind::SparseLu => {
                        // an iterative failure (stagnation, ILU(0) zero pivot) gets one sparse LU solve
                        self.x.iter_mut().zip(&self.unknowns).for_each(|(x, &i)| *x = p.p[i as usize]);
                        let lu = SolverParams { kind: SolverKind::SparseLu, ..sp };
                        self.fallbacks += 1;
                        self.solver
                            .solve(&self.matrix, &self.rhs, &mut self.x, &lu)
                            .map_err(|e2| format!("{e}; LU fallback: {e2}"))
                    }
                    other => other.map_err(|e| e.to_string()),
                };
                match result {
                    Err(reason) if !row_fallback && rows.has_fallback() => {
                        debug_assert!(!split, "fallback rows with the α split are refused when parsed");
                        row_fallback = true;
                        own_rows_failure = Some(reason);
                        let t = Instant::now();
                        assemble(true, &mut self.chunks[..n_chunks], &mut self.matrix, &mut self.rhs)
                            .map_err(degenerate)?;
                        t_rebuild = t.elapsed().as_secs_f64();
                        self.x.clear();
                        self.x.extend(self.unknowns.iter().map(|&i| p.p[i as usize]));
                        // a new matrix: no preconditioner carries over
                        sp.reuse_preconditioner = false;
                    }
                    result => {
                        break Some(result.map_err(|mut reason| {
                            if let Some(own) = &own_rows_failure {
                                reason = format!("{own}; with the fallback rows: {reason}");
                            }
                            let least = describe_least_anchored(&self.matrix, &self.unknowns, &p.pos);
                            StepError::Solver {
                                reason: format!("{reason}; {least}"),
                                step: sys.step,
                                t_tilde: sys.t_tilde(),
                            }
                        })?)
                    }
                }
            }
        } else {
            None
        };
        let mut alpha_solve = None;
        if split && nu_k > 0 {
            // the α part alone, same matrix; warm start from the last step's α pressure
            // the same matrix: keep the preconditioner the first solve used (the solver builds one if that
            // solve left none)
            let same = SolverParams { reuse_preconditioner: true, ..sp };
            let mut r = self.solver.solve(&self.matrix, &self.rhs_alpha, &mut self.x_alpha, &same);
            if r.is_err() && self.params.fallback_lu && sp.kind != SolverKind::SparseLu {
                self.fallbacks += 1;
                self.x_alpha.iter_mut().for_each(|x| *x = 0.0);
                let lu = SolverParams { kind: SolverKind::SparseLu, ..sp };
                r = self.solver.solve(&self.matrix, &self.rhs_alpha, &mut self.x_alpha, &lu);
            }
            alpha_solve = Some(r.map_err(|e| StepError::Solver {
                reason: format!(
                    "α part: {e}; {}",
                    describe_least_anchored(&self.matrix, &self.unknowns, &sys.particles.pos)
                ),
                step: sys.step,
                t_tilde: sys.t_tilde(),
            })?);
        }
        // a rebuild with the fallback rows is assembly
        info.t_solve = t3.elapsed().as_secs_f64() - t_rebuild;
        info.t_assembly += t_rebuild;
        info.lu_fallbacks = (self.fallbacks - lu_before) as u32;
        info.row_fallback = row_fallback;
        if row_fallback {
            // the kept preconditioner, if any, is the fallback system's: the next step builds its own
            self.prec_age = u32::MAX;
        }
        self.row_fallbacks += row_fallback as u64;
        if let Some(s) = solved {
            info.solver_iterations = s.iterations;
            info.residual = s.rel_residual;
        }
        if let Some(s) = alpha_solve {
            // both solves count: the split's cost shows in the iterations and t_solve
            info.solver_iterations += s.iterations;
            info.residual = info.residual.max(s.rel_residual);
        }
        self.stats =
            PressureSolveStats { unknowns: nu_k, nnz: self.matrix.nnz(), fs: fs_counts, solve: solved };
        let p = &mut sys.particles;
        for i in 0..n {
            let c = self.col_of[i];
            p.p[i] = if c == u32::MAX { 0.0 } else { self.x[c as usize] };
        }
        extrapolate_dummy_pressure(&p.pos, &self.nearest_wall, g, rho0, &mut p.p);
        if split {
            for i in 0..n {
                let c = self.col_of[i];
                self.p_alpha[i] = if c == u32::MAX { 0.0 } else { self.x_alpha[c as usize] };
            }
            // the α part has no body-force term: dummies copy their wall particle
            extrapolate_dummy_pressure(&p.pos, &self.nearest_wall, [0.0; 2], rho0, &mut self.p_alpha);
        } else {
            self.p_alpha.iter_mut().for_each(|x| *x = 0.0);
        }
        Ok(info)
    }

    /// Steps (5)–(6): correction at r*, position update from r^n, velocity wall condition.
    fn correct(&mut self, sys: &mut System, dt: f64) {
        let n = sys.particles.len();
        let rho0 = sys.physics.rho0;
        {
            let p = &sys.particles;
            let k = sys.kernel;
            let nbrs = &sys.nbrs;
            let form = self.params.pressure_gradient;
            // the particles the gradient reads: Ma's stencil its own (no dummies); under `surface_walls:
            // absent` neither form reads the surface walls or the dummies behind them
            let absent = self.params.surface_walls == SurfaceWalls::Absent;
            for i in 0..n {
                self.grad_include[i] = match p.kind[i] {
                    Kind::Fluid => true,
                    _ if form == PressureGradient::Ma2007 => self.ma_include[i],
                    Kind::Wall => !(absent && self.surface_wall[i]),
                    Kind::Dummy => !(absent && self.surface_wall[self.nearest_wall[i] as usize]),
                };
            }
            let incl = &self.grad_include;
            // V_j = m_j/ρ0, as the sums below wrote it
            let vol = &self.vol;
            let ma =
                MaGradient { pos: &p.pos, nbrs, include: incl, re: self.params.wall_grad_re_over_h * k.h };
            let beta = self.params.gradient_stabilisation;
            // 2β (p_i − p̄_i) K_i / ρ0, K_i = Σ_j V_j ∇_iW_ij and p̄_i the linear least-squares fit of the
            // neighbours' p (kernel weights, i itself left out) at x_i: zero for linear p
            let stabilisation_of = |i: usize, pr: &[f64]| -> [f64; 2] {
                let xi = p.pos[i];
                let (mut kk, mut aa, mut bb) = ([0.0; 2], [0.0; 6], [0.0; 3]);
                for &j in nbrs.of(i) {
                    let j = j as usize;
                    if j == i || !incl[j] {
                        continue;
                    }
                    let d = [p.pos[j][0] - xi[0], p.pos[j][1] - xi[1]];
                    let rr = (d[0] * d[0] + d[1] * d[1]).sqrt();
                    let f = k.grad_factor(rr);
                    let v = vol[j];
                    kk[0] -= v * f * d[0];
                    kk[1] -= v * f * d[1];
                    let w = k.w(rr);
                    aa[0] += w;
                    aa[1] += w * d[0];
                    aa[2] += w * d[1];
                    aa[3] += w * d[0] * d[0];
                    aa[4] += w * d[0] * d[1];
                    aa[5] += w * d[1] * d[1];
                    bb[0] += w * pr[j];
                    bb[1] += w * pr[j] * d[0];
                    bb[2] += w * pr[j] * d[1];
                }
                // c0 of [[a0 a1 a2] [a1 a3 a4] [a2 a4 a5]] c = b, by Cramer's rule
                let det = aa[0] * (aa[3] * aa[5] - aa[4] * aa[4]) - aa[1] * (aa[1] * aa[5] - aa[4] * aa[2])
                    + aa[2] * (aa[1] * aa[4] - aa[3] * aa[2]);
                let scale = aa[0] * aa[3] * aa[5];
                if !(scale > 0.0) || det <= 1e-6 * scale {
                    return [0.0; 2];
                }
                let det0 = bb[0] * (aa[3] * aa[5] - aa[4] * aa[4]) - aa[1] * (bb[1] * aa[5] - aa[4] * bb[2])
                    + aa[2] * (bb[1] * aa[4] - aa[3] * bb[2]);
                let c = 2.0 * beta * (pr[i] - det0 / det) / rho0;
                [c * kk[0], c * kk[1]]
            };
            let simd = Simd::best();
            let grad_form = |i: usize, pr: &[f64]| -> [f64; 2] {
                if form == PressureGradient::Ma2007 {
                    let g = ma.gradient(i, pr);
                    return [g[0] / rho0, g[1] / rho0];
                }
                let xi = p.pos[i];
                let pi = pr[i];
                let mut a = [0.0; 2];
                let mut mm = [0.0; 3];
                // the kernel factors a batch of neighbours at a time (pair_loops.rs), the sums in list order
                let kern = |r: f64| (0.0, k.grad_factor_select(r));
                for_each_pair(simd, xi, &p.pos, nbrs.of(i), kern, |j, r, _, f| {
                    if !incl[j] {
                        return true;
                    }
                    let w = match form {
                        PressureGradient::SphDifference | PressureGradient::Corrected => {
                            vol[j] * (pr[j] - pi) / rho0
                        }
                        _ => p.mass[j] * (pi + pr[j]) / (rho0 * rho0),
                    };
                    a[0] += w * f * r[0];
                    a[1] += w * f * r[1];
                    if form == PressureGradient::Corrected {
                        let v = -vol[j] * f;
                        mm[0] += v * r[0] * r[0];
                        mm[1] += v * r[0] * r[1];
                        mm[2] += v * r[1] * r[1];
                    }
                    true
                });
                if form == PressureGradient::Corrected {
                    let det = mm[0] * mm[2] - mm[1] * mm[1];
                    if det > 0.01 {
                        return [(mm[2] * a[0] - mm[1] * a[1]) / det, (mm[0] * a[1] - mm[1] * a[0]) / det];
                    }
                }
                a
            };
            let grad_of = |i: usize, pr: &[f64]| -> [f64; 2] {
                if p.kind[i] != Kind::Fluid {
                    return [0.0; 2];
                }
                // (not at the free surface, where p_i = 0 is given and the symmetric form adds nothing)
                let extra = if beta > 0.0 && !p.free_surface[i] { stabilisation_of(i, pr) } else { [0.0; 2] };
                let g = grad_form(i, pr);
                [g[0] + extra[0], g[1] + extra[1]]
            };
            let pr = &p.p;
            if sys.threads > 1 {
                self.grad.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, o)| *o = grad_of(i, pr));
            } else {
                self.grad.iter_mut().enumerate().for_each(|(i, o)| *o = grad_of(i, pr));
            }
            if self.split_active() {
                let pa = &self.p_alpha;
                if sys.threads > 1 {
                    self.grad_alpha
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(256)
                        .for_each(|(i, o)| *o = grad_of(i, pa));
                } else {
                    self.grad_alpha.iter_mut().enumerate().for_each(|(i, o)| *o = grad_of(i, pa));
                }
            }
        }
        let min_gap = 0.5 * sys.s;
        let threads = sys.threads;
        let nbrs = &sys.nbrs;
        let Particles { pos, vel, kind, normal, .. } = &mut sys.particles;
        let (kind, normal) = (&*kind, &*normal);
        let (pos_n, vel_n, u_star, grad) = (&self.pos_n, &self.vel_n, &self.u_star, &self.grad);
        let wall_condition = self.params.velocity_wall_condition;
        let (split, grad_alpha) = (self.split_active(), &self.grad_alpha);
        let one = |i: usize, x_i: &mut [f64; 2], u_i: &mut [f64; 2]| {
            if kind[i] != Kind::Fluid {
                // wall and dummy particles keep U and their position
                *x_i = pos_n[i];
                return;
            }
            let mut u = [u_star[i][0] - dt * grad[i][0], u_star[i][1] - dt * grad[i][1]];
            let mut x = [
                pos_n[i][0] + 0.5 * dt * (vel_n[i][0] + u[0]),
                pos_n[i][1] + 0.5 * dt * (vel_n[i][1] + u[1]),
            ];
            if wall_condition {
                clamp_at_wall(i, nbrs, kind, normal, vel_n, pos_n, min_gap, pos_n[i], &mut x, &mut u);
            }
            if split {
                // r^{n+1} took the whole correction; the stored velocity keeps only the divergence part
                u[0] += dt * grad_alpha[i][0];
                u[1] += dt * grad_alpha[i][1];
            }
            *x_i = x;
            *u_i = u;
        };
        debug_assert_eq!(pos.len(), n);
        each_position_and_velocity(threads, pos, vel, one);
        if self.params.shifting == Shifting::Lind2012 {
            self.shift_particles(sys, dt);
        }
        if self.params.collision_distance > 0.0 {
            self.collide_particles(sys, dt);
        }
    }

    /// The MPS collision model on the corrected (and shifted) particles ([`collision_impulse`]), with the
    /// neighbour lists of r*: every change is computed from the same state, then u += Δu and x += Δt·Δu,
    /// and the velocity wall condition is applied again to the particles that moved.
    fn collide_particles(&mut self, sys: &mut System, dt: f64) {
        let nbrs = &sys.nbrs;
        {
            let p = &sys.particles;
            let cp = CollisionParams {
                distance: self.params.collision_distance * sys.s,
                restitution: self.params.collision_restitution,
            };
            let one = |i: usize| collision_impulse(i, &p.pos, &p.vel, &p.kind, nbrs, cp);
            if sys.threads > 1 {
                self.collide.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, o)| *o = one(i));
            } else {
                self.collide.iter_mut().enumerate().for_each(|(i, o)| *o = one(i));
            }
        }
        let collide = &self.collide;
        let wall_condition = self.params.velocity_wall_condition;
        apply_moves(sys, &self.pos_n, &self.vel_n, wall_condition, |i| {
            let du = collide[i];
            ([dt * du[0], dt * du[1]], du)
        });
    }

    /// Lind et al. (2012) shifting of the corrected particles ([`lind_shift`]), with the
    /// neighbour lists of r* (the particles have moved by Δt·u since, well inside the 2h support).
    fn shift_particles(&mut self, sys: &mut System, dt: f64) {
        let k = sys.kernel;
        let (a, cap) = (self.params.shifting_a * k.h * dt, self.params.shifting_max_over_s * sys.s);
        let nbrs = &sys.nbrs;
        let vol = &self.vol;
        {
            let p = &sys.particles;
            let sp = ShiftParams {
                a_h_dt: a,
                cap,
                w_s: k.w(sys.s),
                tensile_r: self.params.shifting_tensile_r,
                surface_along: self.params.shifting_surface_along,
            };
            let one = |i: usize| lind_shift(i, &p.pos, &p.vel, &p.kind, &p.free_surface, vol, nbrs, k, sp);
            if sys.threads > 1 {
                self.shift.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, o)| *o = one(i));
            } else {
                self.shift.iter_mut().enumerate().for_each(|(i, o)| *o = one(i));
            }
        }
        let shift = &self.shift;
        let wall_condition = self.params.velocity_wall_condition;
        apply_moves(sys, &self.pos_n, &self.vel_n, wall_condition, |i| shift[i]);
    }

    /// Whether the α part of the pressure is solved for on its own (`density_correction: position`).
    fn split_active(&self) -> bool {
        self.params.density_correction == DensityCorrection::Position && self.params.alpha != 0.0
    }
}

/// Moves each fluid particle i by `mv(i)` = (δr, δu), x += δr and u += δu (shifting, collisions), then
/// applies the velocity wall condition to it (`wall_condition`), from its position at the start of the
/// step. A particle with no move is left alone: the correction step's clamp already holds for it.
fn apply_moves(
    sys: &mut System,
    pos_n: &[[f64; 2]],
    vel_n: &[[f64; 2]],
    wall_condition: bool,
    mv: impl Fn(usize) -> ([f64; 2], [f64; 2]) + Sync,
) {
    let min_gap = 0.5 * sys.s;
    let (nbrs, threads) = (&sys.nbrs, sys.threads);
    let Particles { pos, vel, kind, normal, .. } = &mut sys.particles;
    let (kind, normal) = (&*kind, &*normal);
    // each particle reads only its own move and the start-of-step walls: in parallel, the same result
    let one = |i: usize, x: &mut [f64; 2], u: &mut [f64; 2]| {
        if kind[i] != Kind::Fluid {
            return;
        }
        let (dr, du) = mv(i);
        if dr == [0.0; 2] && du == [0.0; 2] {
            return;
        }
        x[0] += dr[0];
        x[1] += dr[1];
        u[0] += du[0];
        u[1] += du[1];
        if wall_condition {
            clamp_at_wall(i, nbrs, kind, normal, vel_n, pos_n, min_gap, pos_n[i], x, u);
        }
    };
    each_position_and_velocity(threads, pos, vel, one);
}

/// `one(i, x_i, u_i)` for every particle, over the rayon pool if `threads` > 1.
fn each_position_and_velocity(
    threads: usize,
    pos: &mut [[f64; 2]],
    vel: &mut [[f64; 2]],
    one: impl Fn(usize, &mut [f64; 2], &mut [f64; 2]) + Sync,
) {
    if threads > 1 {
        pos.par_iter_mut()
            .zip(vel.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (x, u))| one(i, x, u));
    } else {
        pos.iter_mut().zip(vel.iter_mut()).enumerate().for_each(|(i, (x, u))| one(i, x, u));
    }
}

/// For the message of a failed pressure solve: the least anchored connected component of the system
/// ([`CsrMatrix::least_anchored_component`]) with its size and where its particles are, and the row whose
/// diagonal is smallest against its largest entry, with its particle.
fn describe_least_anchored(a: &CsrMatrix, unknowns: &[u32], pos: &[[f64; 2]]) -> String {
    let Some(c) = a.least_anchored_component() else {
        return "no unknowns".into();
    };
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &r in &c.rows {
        let x = pos[unknowns[r] as usize];
        for d in 0..2 {
            lo[d] = lo[d].min(x[d]);
            hi[d] = hi[d].max(x[d]);
        }
    }
    let (weak, weak_ratio) = a.weakest_diagonal().expect("rows exist where a component does");
    let w = unknowns[weak] as usize;
    format!(
        "least anchored of the system's {} connected components: {} unknowns at x {:.4}…{:.4}, y {:.4}…{:.4} m, \
         anchoring Σ|row sum|/Σ|diagonal| = {:.3e} (0: no free-surface neighbour, singular); weakest diagonal \
         |a_ii|/max_j |a_ij| = {:.3e} at particle {w} ({:.4}, {:.4})",
        c.components,
        c.rows.len(),
        lo[0],
        hi[0],
        lo[1],
        hi[1],
        c.anchoring,
        weak_ratio,
        pos[w][0],
        pos[w][1]
    )
}

impl Method for Projection {
    fn name(&self) -> &'static str {
        self.name
    }

    fn prepare(&mut self, sys: &mut System) -> Result<(), StepError> {
        let n = sys.particles.len();
        let rho0 = sys.physics.rho0;
        for v in [
            &mut self.pos_n,
            &mut self.vel_n,
            &mut self.u_star,
            &mut self.visc,
            &mut self.grad,
            &mut self.grad_alpha,
        ] {
            v.clear();
            v.resize(n, [0.0; 2]);
        }
        for v in [
            &mut self.div,
            &mut self.alpha_i,
            &mut self.rho_ref,
            &mut self.rho_ref_step,
            &mut self.rho_ratio,
            &mut self.p_alpha,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.shift.clear();
        self.shift.resize(n, ([0.0; 2], [0.0; 2]));
        self.collide.clear();
        self.collide.resize(n, [0.0; 2]);
        let p = &sys.particles;
        self.vol = p.mass.iter().map(|m| m / rho0).collect();
        // the same products, in the same order, as 2 m_j ν/ρ0 · F r²/(r² + η²) per pair was
        let nu = sys.physics.nu;
        self.visc_coef = p.mass.iter().map(|m| 2.0 * m * nu / rho0).collect();
        self.include = p.kind.iter().map(|&k| k != Kind::Dummy).collect();
        self.ma_include = vec![false; n];
        self.grad_include = vec![true; n];
        self.surface_wall = vec![false; n];
        self.fs_walls_fill = vec![true; n];
        self.col_of = vec![u32::MAX; n];
        self.is_unknown = vec![false; n];
        self.unknowns = Vec::with_capacity(n);
        self.prec_unknowns = Vec::with_capacity(n);
        self.prec_age = u32::MAX;
        self.chunks.clear();
        self.chunks.resize_with(n.div_ceil(CHUNK_ROWS).max(1), RowChunk::default);
        self.nearest_wall = nearest_wall_of_dummies(&p.pos, &p.kind);
        // reference densities for `initial_sum`; ρ0 otherwise
        sys.update_neighbours();
        let mut sum = vec![0.0; n];
        Self::summation_density(sys, &mut sum);
        for i in 0..n {
            self.rho_ref[i] = match self.params.alpha_ref {
                AlphaRef::InitialSum => sum[i],
                _ => rho0,
            };
        }
        // initial free surface (§9)
        let mut init = vec![false; n];
        Self::initial_surface(sys, &mut init);
        self.fs_hist = FsHistory::new(&init);
        self.fs_cur = vec![false; n];
        let p = &mut sys.particles;
        p.free_surface.copy_from_slice(&init);
        // projection methods take ρ = ρ0; ρ is overwritten with ρ* every step
        p.rho.iter_mut().for_each(|r| *r = rho0);
        for i in 0..n {
            if init[i] {
                p.p[i] = 0.0;
            }
        }
        Ok(())
    }

    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        let info = self.predict_and_solve(sys, dt)?;
        self.correct(sys, dt);
        Ok(info)
    }

    fn checks_density(&self) -> bool {
        // ρ* of splashing droplets falls far below ρ0/2 legitimately
        false
    }
}
