//! ISPH_R: the projection step of `projection.rs` with the pressure equation integrated against the 2D
//! Rankine source over a disk of radius R_I around each inner particle (docs/method.md §6, §10).
//!
//! The row of inner particle I is Eq. (33), §6.4:
//!   Σ_J A_IJ p_J = B_I,   A_IJ = (1/N_θ) Σ_k Φ_J(x_k) − Φ_J(x_I),
//!   B_I = β_u (ρ0/Δt)(R_I/2)⟨u*^h·e_k⟩ + α_I (ρ_ref,I − ρ*_I) R_I²/(4Δt²),
//! with x_k = x_I + R_I e_k, the MLS shape functions Φ_J of §6.3 over fluid, free-surface and wall
//! particles (no dummies), u*^h the MLS interpolant of u* at the circle points (the semi-analytical
//! velocity integral of §6.2) and R_I = c_R·min(d_min,I, s). Both sides are the boxed equation of §6.1,
//! i.e. (R_I²/4)·(∇²p − RHS of (19)) to leading order, in pascals: no rescaling between the pressure part
//! and the right-hand side. Wall Neumann rows, free-surface elimination (the caller drops the columns of
//! free-surface particles; wall columns stay), the solve and the correction are the shared projection step;
//! the solver's row scaling (§10) evens out the R_I² scale of these rows against the wall rows.
//!
//! Parameters: every key of the projection step plus the ISPH_R keys of §11.1, in one flat mapping so that
//! each is an axis of a sweep. Imports core and the projection step only.

use std::fmt;
use std::marker::PhantomData;
use std::sync::OnceLock;

use serde::de::{self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::projection::{
    non_negative_finite, DensityCorrection, InnerRows, PpeContext, Projection, ProjectionParams, SphRows,
};
use super::{Method, StepInfo};
use crate::core::laplacian::rankine::MAX_N_THETA;
use crate::core::laplacian::{CentreTerm, CorrectedOptions, Laplacian, RankineOperator, RankineOptions};
use crate::core::mls::{Mls, MlsBasis, MlsWeight};
use crate::core::system::{StepError, System};

/// MLS basis (§6.3, `mls_basis`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MlsBasisParam {
    /// [1, ξ, ζ]: the paper's [default].
    Linear,
    /// [1, ξ, ζ, ξ², ξζ, ζ²]: beyond the paper (§6.5).
    Quadratic,
}

/// MLS weight (§6.3, `mls_weight`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MlsWeightParam {
    /// Quartic spline [default].
    Quartic,
    /// Ma's Gaussian with c = r_w.
    Gaussian,
}

/// Centre term of the row (§6.4, `centre_term`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CentreTermParam {
    /// MLS value Σ_J Φ_J(x_I) p_J, as the MLPG_R code [default].
    Mls,
    /// Nodal p_I (debug only, §6.4).
    Nodal,
}

/// The ISPH_R settings of docs/method.md §11.1 (the keys beside the projection step's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RankineParams {
    /// c_R in R_I = c_R·min(d_min, s), 0.5 [P]; the paper's admissible range is 0.3–0.9.
    pub ri_factor: f64,
    /// Circle points N_θ, 8 [C]; 3 ≤ N_θ ≤ 64 (at least 3 so that the circle mean is exact for linear u*).
    pub n_theta: usize,
    /// MLS basis: linear (default) or quadratic (beyond the paper) [P/C].
    pub mls_basis: MlsBasisParam,
    /// MLS weight: quartic (default) or gaussian [C].
    pub mls_weight: MlsWeightParam,
    /// MLS support r_w over the initial spacing s, 2.5 [C].
    pub rw_over_s: f64,
    /// Centre term: mls (default) or nodal (debug) [R].
    pub centre_term: CentreTermParam,
    /// Weight θ of the particle-scale stabilisation θ (R_I/r_w)² (p^h_q(x_I) − p_I) of the row, 0 (the
    /// paper's row) [C, not in the paper; rankine.rs].
    pub stabilisation: f64,
    /// An inner row whose diagonal is not negative or whose off-diagonal entries sum (in magnitude) to
    /// more than this many times the diagonal's is replaced by the SPH Laplacian row (20a) of ISPH with its
    /// right-hand side; 0 (default) keeps every Rankine row [C, not in the paper; docs/experiments.md, "A
    /// Rankine row that does not hold its own pressure"].
    pub weak_row_ratio: f64,
    /// When the step's pressure system does not solve (the iterative solver and the LU fallback both
    /// fail), rebuild it once with ISPH's SPH Laplacian rows (20a) and their right-hand sides for every inner
    /// fluid particle, the wall rows and unknowns unchanged, and solve that; false (default): the job fails
    /// [C, not in the paper; the steps it happens in are counted as `row_fallback_steps`].
    pub fallback_isph_rows: bool,
}

impl Default for RankineParams {
    fn default() -> Self {
        Self {
            ri_factor: 0.5,
            n_theta: 8,
            mls_basis: MlsBasisParam::Linear,
            mls_weight: MlsWeightParam::Quartic,
            rw_over_s: 2.5,
            centre_term: CentreTermParam::Mls,
            stabilisation: 0.0,
            weak_row_ratio: 0.0,
            fallback_isph_rows: false,
        }
    }
}

/// The keys of [`RankineParams`], in serialisation order.
const RANKINE_KEYS: [&str; 9] = [
    "ri_factor",
    "n_theta",
    "mls_basis",
    "mls_weight",
    "rw_over_s",
    "centre_term",
    "stabilisation",
    "weak_row_ratio",
    "fallback_isph_rows",
];

impl RankineParams {
    /// The operator settings for initial spacing `s` (m).
    pub fn options(&self, s: f64) -> RankineOptions {
        let basis = match self.mls_basis {
            MlsBasisParam::Linear => MlsBasis::Linear,
            MlsBasisParam::Quadratic => MlsBasis::Quadratic,
        };
        let weight = match self.mls_weight {
            MlsWeightParam::Quartic => MlsWeight::Quartic,
            MlsWeightParam::Gaussian => MlsWeight::Gaussian,
        };
        RankineOptions {
            mls: Mls::new(basis, weight, self.rw_over_s * s),
            n_theta: self.n_theta,
            c_r: self.ri_factor,
            spacing: s,
            centre: match self.centre_term {
                CentreTermParam::Mls => CentreTerm::Mls,
                CentreTermParam::Nodal => CentreTerm::Nodal,
            },
            stabilisation: self.stabilisation,
        }
    }

    /// Why the stencil does not fit a neighbour list of radius `support_over_s`·s (the kernel support 2h):
    /// a circle point lies up to c_R s from the particle and its MLS fit reaches r_w further, so the list
    /// must hold every particle within r_w + c_R s.
    pub fn check_support(&self, support_over_s: f64) -> Result<(), String> {
        let need = self.rw_over_s + self.ri_factor;
        if need <= support_over_s * (1.0 + 1e-12) {
            Ok(())
        } else {
            Err(format!(
                "ISPH_R needs the neighbour radius 2h to cover r_w + R_I: rw_over_s + ri_factor = {} + {} = \
                 {need} exceeds 2h/s = {support_over_s} (raise h_over_s to ≥ {} or lower rw_over_s/ri_factor)",
                self.rw_over_s,
                self.ri_factor,
                need / 2.0
            ))
        }
    }
}

/// ISPH_R parameters: the projection step's ([`ProjectionParams`], defaults of §11.1) and the ISPH_R keys
/// ([`RankineParams`]) side by side in one flat mapping. Deserialisation hands every key that is not an
/// ISPH_R key to `ProjectionParams`, so unknown keys and wrong values are reported with their key, as for
/// the other methods.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct IsphRParams {
    /// Parameters of the shared projection step.
    #[serde(flatten)]
    pub projection: ProjectionParams,
    /// ISPH_R settings.
    #[serde(flatten)]
    pub rankine: RankineParams,
}

/// Every key an ISPH_R parameter mapping accepts (for the unknown-key message): the fields of
/// `ProjectionParams`, as its derived `Deserialize` names them, then the ISPH_R keys.
fn all_keys() -> &'static [&'static str] {
    static KEYS: OnceLock<Vec<&'static str>> = OnceLock::new();
    KEYS.get_or_init(|| {
        let mut fields: &'static [&'static str] = &[];
        let _ = ProjectionParams::deserialize(FieldNames(&mut fields));
        assert!(!fields.is_empty(), "ProjectionParams deserialises as a struct");
        let mut keys = fields.to_vec();
        keys.extend(RANKINE_KEYS);
        keys
    })
}

/// A deserializer that only records the field names a derived struct `Deserialize` asks for.
struct FieldNames<'a>(&'a mut &'static [&'static str]);

impl<'de> Deserializer<'de> for FieldNames<'_> {
    type Error = de::value::Error;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(de::Error::custom("field names only"))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Self::Error> {
        *self.0 = fields;
        Err(de::Error::custom("field names only"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
    }
}

/// A value of type T checked by `check` while it is read, so that a range error carries the key's path.
struct Checked<T>(fn(&T) -> Result<(), String>, PhantomData<T>);

impl<'de, T: Deserialize<'de>> DeserializeSeed<'de> for Checked<T> {
    type Value = T;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        let v = T::deserialize(d)?;
        (self.0)(&v).map_err(de::Error::custom)?;
        Ok(v)
    }
}

fn positive_finite(v: &f64) -> Result<(), String> {
    if *v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("must be positive, got {v}"))
    }
}

fn n_theta_range(v: &usize) -> Result<(), String> {
    if (3..=MAX_N_THETA).contains(v) {
        Ok(())
    } else {
        Err(format!("N_θ must be in 3..={MAX_N_THETA}, got {v}"))
    }
}

/// The map of an ISPH_R mapping as `ProjectionParams` sees it: ISPH_R keys are read into `rankine` on
/// the way and skipped, keys of neither kind are refused with the full list of keys.
struct ProjectionKeys<'a, A> {
    map: A,
    rankine: &'a mut RankineParams,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for ProjectionKeys<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        loop {
            let Some(key) = self.map.next_key::<String>()? else {
                return Ok(None);
            };
            let r = &mut *self.rankine;
            match key.as_str() {
                "ri_factor" => {
                    r.ri_factor = self.map.next_value_seed(Checked(positive_finite, PhantomData))?
                }
                "n_theta" => r.n_theta = self.map.next_value_seed(Checked(n_theta_range, PhantomData))?,
                "mls_basis" => r.mls_basis = self.map.next_value()?,
                "mls_weight" => r.mls_weight = self.map.next_value()?,
                "rw_over_s" => {
                    r.rw_over_s = self.map.next_value_seed(Checked(positive_finite, PhantomData))?
                }
                "centre_term" => r.centre_term = self.map.next_value()?,
                "stabilisation" => {
                    r.stabilisation = self.map.next_value_seed(Checked(non_negative_finite, PhantomData))?
                }
                "weak_row_ratio" => {
                    r.weak_row_ratio = self.map.next_value_seed(Checked(non_negative_finite, PhantomData))?
                }
                "fallback_isph_rows" => r.fallback_isph_rows = self.map.next_value()?,
                _ if all_keys().contains(&key.as_str()) => {
                    return seed.deserialize(key.into_deserializer()).map(Some);
                }
                _ => return Err(de::Error::unknown_field(&key, all_keys())),
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
    }
}

impl<'de> Deserialize<'de> for IsphRParams {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = IsphRParams;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping of ISPH_R parameters")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<IsphRParams, A::Error> {
                let mut rankine = RankineParams::default();
                let keys = ProjectionKeys { map, rankine: &mut rankine };
                let projection = ProjectionParams::deserialize(de::value::MapAccessDeserializer::new(keys))?;
                if projection.gradient_stabilisation != 0.0 {
                    // the term makes the gradient the adjoint of the SPH divergence (4b), which ISPH_R does
                    // not use: on ISPH_R it raises the step's growth factor (docs/experiments.md)
                    return Err(de::Error::custom(
                        "gradient_stabilisation: applies to ISPH, CISPH1 and CISPH2 (the SPH divergence \
                         (4b)), not to ISPH_R, whose velocity term is the circle integral: with it ISPH_R's step \
                         grows small velocities by 1.2 % per step instead of 0.04 % (dam break start, M = 800)",
                    ));
                }
                let split =
                    projection.alpha > 0.0 && projection.density_correction == DensityCorrection::Position;
                // the second solve takes the α part of each row's right-hand side from `density_rhs`, which
                // does not know which rows were swapped for ISPH's (a different scaling)
                let swaps = [
                    ("weak_row_ratio", rankine.weak_row_ratio > 0.0),
                    ("fallback_isph_rows", rankine.fallback_isph_rows),
                ];
                if let Some((key, _)) = swaps.iter().find(|(_, on)| split && *on) {
                    return Err(de::Error::custom(format!(
                        "{key}: not with alpha > 0 and density_correction: position (the α part of a swapped \
                         row's right-hand side would be taken in the Rankine row's scaling); use \
                         density_correction: velocity or alpha: 0"
                    )));
                }
                Ok(IsphRParams { projection, rankine })
            }
        }
        d.deserialize_map(V)
    }
}

/// The ISPH_R inner rows (§6.4) for a system of initial spacing s.
#[derive(Debug, Clone, Copy)]
pub struct IsphRRows {
    /// Operator settings (r_w and the cap of R_I in metres).
    pub opts: RankineOptions,
    /// `weak_row_ratio`: a weak row gives way to ISPH's row; None: off.
    pub weak_row_ratio: Option<f64>,
    /// `fallback_isph_rows`: a system that does not solve is rebuilt with ISPH's rows.
    pub fallback: bool,
    /// The SPH Laplacian options of ISPH's row, which both of the above put in a Rankine row's place.
    pub isph_options: CorrectedOptions,
}

impl IsphRRows {
    /// ISPH's row (20a) and right-hand side at inner particle `i`, which a weak row
    /// (`weak_row_ratio`) or a system that does not solve (`fallback_isph_rows`) is given instead.
    fn isph_row(&self, ctx: &PpeContext, i: usize, out: &mut Vec<(u32, f64)>) -> f64 {
        SphRows { laplacian: Laplacian::Isph, options: self.isph_options }.row(ctx, i, out)
    }

    /// The circle-mean operator over the particles the context includes (fluid and wall; dummies too under
    /// `dummy_rows: extrapolated`) and lists.
    pub fn operator<'a>(&self, ctx: &PpeContext<'a>) -> RankineOperator<'a> {
        RankineOperator::new(ctx.op.pos, ctx.op.nbrs, ctx.op.include, ctx.op.kernel.support(), self.opts)
    }
}

impl InnerRows for IsphRRows {
    fn row(&self, ctx: &PpeContext, i: usize, out: &mut Vec<(u32, f64)>) -> f64 {
        let op = self.operator(ctx);
        let start = out.len();
        let (r, un) = op.rankine_row_and_normal_mean(i, ctx.u_star, out);
        if let Some(ratio) = self.weak_row_ratio {
            // the candidates, and so the row, start with i itself
            let diag = out[start].1;
            let off: f64 = out[start + 1..].iter().map(|e| e.1.abs()).sum();
            if !(diag < 0.0 && off <= ratio * -diag) {
                out.truncate(start);
                return self.isph_row(ctx, i, out);
            }
        }
        // (ρ0/Δt)·∫u*·∇φ dΩ with the semi-analytical integral (R_I/2)⟨u*·n⟩, and α(ρ_ref − ρ*)·(−∫φ dΩ)/Δt²
        // with −∫φ dΩ = R_I²/4: the two source terms of (19) integrated against the same test function as
        // the Laplacian, whose integral is the circle mean minus the centre value.
        ctx.beta_u * ctx.rho0 / ctx.dt * (0.5 * r * un)
            + ctx.alpha[i] * (ctx.rho_ref[i] - ctx.rho_star[i]) * (0.25 * r * r) / (ctx.dt * ctx.dt)
    }

    fn reads_divergence(&self) -> bool {
        // only ISPH's rows do: the fallback's and the weak rows'
        self.fallback || self.weak_row_ratio.is_some()
    }

    fn has_fallback(&self) -> bool {
        self.fallback
    }

    fn fallback_row(&self, ctx: &PpeContext, i: usize, out: &mut Vec<(u32, f64)>) -> f64 {
        self.isph_row(ctx, i, out)
    }

    fn density_rhs(&self, ctx: &PpeContext, i: usize) -> f64 {
        let r = self.operator(ctx).radius(i);
        ctx.alpha[i] * (ctx.rho_ref[i] - ctx.rho_star[i]) * (0.25 * r * r) / (ctx.dt * ctx.dt)
    }
}

/// The ISPH_R method: the shared projection step with [`IsphRRows`]. The step is built in `prepare`, when
/// the spacing s (for r_w and the cap of R_I) and the neighbour radius 2h are known.
pub struct IsphR {
    params: IsphRParams,
    inner: Option<Projection>,
}

impl IsphR {
    /// ISPH_R with the given parameters.
    pub fn new(params: IsphRParams) -> Self {
        Self { params, inner: None }
    }

    /// Its parameters.
    pub fn params(&self) -> &IsphRParams {
        &self.params
    }

    /// The projection step, once `prepare` has built it.
    pub fn projection(&self) -> Option<&Projection> {
        self.inner.as_ref()
    }

    /// The projection step, mutably (e.g. for `predict_and_solve` in tests), once `prepare` has built it.
    pub fn projection_mut(&mut self) -> Option<&mut Projection> {
        self.inner.as_mut()
    }
}

impl Method for IsphR {
    fn name(&self) -> &'static str {
        "isph_r"
    }

    fn prepare(&mut self, sys: &mut System) -> Result<(), StepError> {
        let support_over_s = sys.kernel.support() / sys.s;
        self.params.rankine.check_support(support_over_s).map_err(|reason| StepError::Setup { reason })?;
        let weak = self.params.rankine.weak_row_ratio;
        let rows = IsphRRows {
            opts: self.params.rankine.options(sys.s),
            weak_row_ratio: (weak > 0.0).then_some(weak),
            fallback: self.params.rankine.fallback_isph_rows,
            isph_options: self.params.projection.corrected_options(),
        };
        let mut p = Projection::with_rows("isph_r", self.params.projection, Box::new(rows));
        p.prepare(sys)?;
        self.inner = Some(p);
        Ok(())
    }

    fn step(&mut self, sys: &mut System, dt: f64) -> Result<StepInfo, StepError> {
        match self.inner.as_mut() {
            Some(p) => p.step(sys, dt),
            None => Err(StepError::Setup { reason: "ISPH_R stepped before prepare".into() }),
        }
    }

    fn checks_density(&self) -> bool {
        // as the other projection methods: ρ* of splashing droplets falls far below ρ0/2 legitimately
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::laplacian::test_support::{assert_diagonal_once, Cloud};
    use crate::core::mls::MlsFit;

    /// Every combination of basis, weight and N_θ (MLS centre term, c_R = 0.5, r_w = 2.5 s).
    fn settings() -> Vec<RankineParams> {
        let mut v = Vec::new();
        for mls_basis in [MlsBasisParam::Linear, MlsBasisParam::Quadratic] {
            for mls_weight in [MlsWeightParam::Quartic, MlsWeightParam::Gaussian] {
                for n_theta in [4, 8, 16] {
                    v.push(RankineParams { mls_basis, mls_weight, n_theta, ..Default::default() });
                }
            }
        }
        v
    }

    /// The inputs of a `PpeContext` over a cloud, with u* and ρ* to be filled in by each test.
    struct Inputs {
        u_star: Vec<[f64; 2]>,
        rho_star: Vec<f64>,
        div: Vec<f64>,
        alpha: Vec<f64>,
        rho_ref: Vec<f64>,
    }

    const RHO0: f64 = 1000.0;
    const DT: f64 = 2.5e-3;

    impl Inputs {
        fn new(n: usize, alpha: f64) -> Self {
            Self {
                u_star: vec![[0.0; 2]; n],
                rho_star: vec![RHO0; n],
                div: vec![0.0; n],
                alpha: vec![alpha; n],
                rho_ref: vec![RHO0; n],
            }
        }

        fn ctx<'a>(&'a self, cloud: &'a Cloud) -> PpeContext<'a> {
            PpeContext {
                op: cloud.op(),
                u_star: &self.u_star,
                rho_star: &self.rho_star,
                div: &self.div,
                alpha: &self.alpha,
                rho_ref: &self.rho_ref,
                beta_u: 1.0,
                rho0: RHO0,
                dt: DT,
            }
        }
    }

    #[test]
    fn mls_at_the_isph_r_points_partition_of_unity_and_reproduction() {
        // mls.rs tests random interior points; here every point the ISPH_R rows use (each particle's centre
        // and its circle points) on a disordered cloud (k = 1.2), edge particles included, to 1e-10 for
        // both bases (the bound), and the fit must be the full one wherever the centre is ≥ 2h
        // from the edge
        let cloud = Cloud::new(30, 1.2, 7);
        let s = cloud.s;
        let lin = |x: [f64; 2]| 0.3 - 1.7 * x[0] + 2.9 * x[1];
        let quad = |x: [f64; 2]| lin(x) + 4.0 * x[0] * x[0] - 3.0 * x[0] * x[1] + 5.0 * x[1] * x[1];
        let fl: Vec<f64> = cloud.pos.iter().map(|&p| lin(p)).collect();
        let fq: Vec<f64> = cloud.pos.iter().map(|&p| quad(p)).collect();
        let mut interior = vec![false; cloud.pos.len()];
        cloud.interior().for_each(|i| interior[i] = true);
        let mut out = Vec::new();
        for rp in settings().into_iter().filter(|r| r.n_theta == 8) {
            let opts = rp.options(s);
            let op =
                RankineOperator::new(&cloud.pos, &cloud.nbrs, &cloud.include, cloud.kernel.support(), opts);
            let (mut worst, mut shepard, mut points) = ([0.0f64; 3], 0, 0);
            for i in 0..cloud.pos.len() {
                let r = op.radius(i);
                let xi = cloud.pos[i];
                let cands: Vec<u32> =
                    std::iter::once(i as u32).chain(cloud.nbrs.of(i).iter().copied()).collect();
                for k in 0..=8 {
                    let x = if k == 8 {
                        xi
                    } else {
                        let th = 2.0 * std::f64::consts::PI * k as f64 / 8.0;
                        [xi[0] + r * th.cos(), xi[1] + r * th.sin()]
                    };
                    out.clear();
                    let fit = opts.mls.shape_functions(x, &cloud.pos, cands.iter().copied(), &mut out);
                    points += 1;
                    assert_ne!(fit, MlsFit::Empty);
                    let sum: f64 = out.iter().map(|e| e.1).sum();
                    worst[0] = worst[0].max((sum - 1.0).abs());
                    if fit == MlsFit::Shepard {
                        assert!(!interior[i], "{rp:?}: Shepard fit at interior particle {i}");
                        shepard += 1;
                        continue;
                    }
                    let vl: f64 = out.iter().map(|&(j, p)| p * fl[j as usize]).sum();
                    worst[1] = worst[1].max((vl - lin(x)).abs());
                    if rp.mls_basis == MlsBasisParam::Quadratic {
                        let vq: f64 = out.iter().map(|&(j, p)| p * fq[j as usize]).sum();
                        worst[2] = worst[2].max((vq - quad(x)).abs());
                    }
                }
            }
            println!(
                "{:?}/{:?}: max |ΣΦ − 1| {:.1e}, linear {:.1e}, quadratic {:.1e}; Shepard at {shepard} of \
                 {points} points (edge particles)",
                rp.mls_basis, rp.mls_weight, worst[0], worst[1], worst[2]
            );
            // field values are O(5) on [0, 1]²: 1e-10 absolute is the bound for both bases. The 3×3
            // fit is held to 1e-13 for ΣΦ (round-off ε·cond(A), cond ≲ 1e2); the 6×6 one reaches ~1e-11 on
            // the one-sided stencils at the cloud's edges (cond ~1e5, measured value printed above).
            let pou = if rp.mls_basis == MlsBasisParam::Linear { 1e-13 } else { 1e-10 };
            assert!(worst[0] < pou && worst[1] < 1e-10 && worst[2] < 1e-10, "{rp:?}: {worst:?}");
        }
    }

    #[test]
    fn rows_sum_to_zero_and_uniform_velocity_gives_no_source() {
        let cloud = Cloud::new(30, 1.2, 31);
        let n = cloud.pos.len();
        let mut inputs = Inputs::new(n, 0.0);
        let u0 = [0.37, -1.9];
        inputs.u_star.iter_mut().for_each(|u| *u = u0);
        let ctx = inputs.ctx(&cloud);
        let mut row = Vec::new();
        for rp in settings() {
            let rows = IsphRRows {
                opts: rp.options(cloud.s),
                weak_row_ratio: None,
                fallback: false,
                isph_options: CorrectedOptions::default(),
            };
            let op = rows.operator(&ctx);
            let (mut worst_sum, mut worst_b) = (0.0f64, 0.0f64);
            for i in 0..n {
                row.clear();
                let b = rows.row(&ctx, i, &mut row);
                assert_diagonal_once(i, &row);
                let sum: f64 = row.iter().map(|e| e.1).sum();
                worst_sum = worst_sum.max(sum.abs());
                // B = (ρ0/Δt)(R/2)⟨u0·e_k⟩: Σ_k e_k = 0 and ΣΦ = 1, so zero up to the round-off of
                // |u0|·ΣΦ, on the scale (ρ0/Δt)(R/2)|u0|
                let scale = RHO0 / DT * 0.5 * op.radius(i) * (u0[0].hypot(u0[1]));
                worst_b = worst_b.max(b.abs() / scale);
            }
            println!(
                "{:?}/{:?}/N_θ {}: max |row sum| {worst_sum:.1e}, max |B|/scale {worst_b:.1e}",
                rp.mls_basis, rp.mls_weight, rp.n_theta
            );
            // the row sum is the MLS round-off, ε·cond(A): ≲1e-13 for the 3×3 basis, up to ~1e-10 for the
            // 6×6 one on one-sided stencils at the cloud's edges (as in rankine.rs)
            let bound = if rp.mls_basis == MlsBasisParam::Linear { 1e-13 } else { 1e-10 };
            assert!(worst_sum < bound, "{rp:?}: row sum {worst_sum}");
            // B is the same shape functions applied to u0: the same round-off as the row sum
            assert!(worst_b < bound, "{rp:?}: uniform u* gives B/scale {worst_b}");
        }
    }

    #[test]
    fn linear_velocity_gives_c_r_squared_over_four() {
        // u* = c(x − x_I)/2 gives ∫u*·∇φ = (R_I/2)⟨u*·n⟩ = cR_I²/4 (§6.1); MLS of either basis reproduces
        // linear u* (interior particles: full fits), so B = (ρ0/Δt)·cR_I²/4 up to rounding. A constant u0
        // is added, which must not change B.
        let cloud = Cloud::new(30, 1.2, 5);
        let n = cloud.pos.len();
        let c = 3.7;
        let u0 = [0.2, -0.6];
        let mut row = Vec::new();
        for rp in settings() {
            let rows = IsphRRows {
                opts: rp.options(cloud.s),
                weak_row_ratio: None,
                fallback: false,
                isph_options: CorrectedOptions::default(),
            };
            let mut worst = 0.0f64;
            for i in cloud.interior() {
                let mut inputs = Inputs::new(n, 0.0);
                let xi = cloud.pos[i];
                for (u, x) in inputs.u_star.iter_mut().zip(&cloud.pos) {
                    *u = [u0[0] + 0.5 * c * (x[0] - xi[0]), u0[1] + 0.5 * c * (x[1] - xi[1])];
                }
                let ctx = inputs.ctx(&cloud);
                row.clear();
                let b = rows.row(&ctx, i, &mut row);
                let r = rows.operator(&ctx).radius(i);
                let want = RHO0 / DT * c * r * r / 4.0;
                worst = worst.max((b - want).abs() / want);
            }
            println!(
                "{:?}/{:?}/N_θ {}: max relative error of B {worst:.1e}",
                rp.mls_basis, rp.mls_weight, rp.n_theta
            );
            // B is a difference of O(|u0|) values (the constant part cancels) relative to cR/2 ~ 0.03·|u0|:
            // ~ε·cond/0.03 ≲ 1e-11 for the quadratic basis; 1e-10 asked
            assert!(worst < 1e-10, "{rp:?}: {worst}");
        }
    }

    #[test]
    fn pressure_part_and_sources_are_on_one_scale() {
        // Manufactured solution of (19): p = (c/4)|x − x0|² + linear has ∇²p = c. With quadratic MLS the
        // circle row reproduces it exactly (⟨p⟩ − p_I = cR²/4), so row·p = B must hold to rounding when the
        // source is c through either term: (a) ρ0∇·u*/Δt = c with u* = (cΔt/ρ0)(x − x0)/2; (b) α(ρ0 − ρ*)/Δt²
        // = c with u* = 0 and ρ* = ρ0 − cΔt²/α. Any factor between the pressure part and B would show here.
        let cloud = Cloud::new(30, 1.2, 9);
        let n = cloud.pos.len();
        let (c, x0, alpha) = (2.0e4, [0.4, 0.55], 0.1);
        let p: Vec<f64> = cloud
            .pos
            .iter()
            .map(|x| {
                c / 4.0 * ((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2)) + 300.0 * x[0] - 50.0 * x[1] + 7.0
            })
            .collect();
        let mut div_form = Inputs::new(n, 0.0);
        for (u, x) in div_form.u_star.iter_mut().zip(&cloud.pos) {
            *u = [c * DT / RHO0 * 0.5 * (x[0] - x0[0]), c * DT / RHO0 * 0.5 * (x[1] - x0[1])];
        }
        let mut density_form = Inputs::new(n, alpha);
        density_form.rho_star.iter_mut().for_each(|r| *r = RHO0 - c * DT * DT / alpha);
        let mut row = Vec::new();
        for rp in settings().into_iter().filter(|r| r.mls_basis == MlsBasisParam::Quadratic) {
            let rows = IsphRRows {
                opts: rp.options(cloud.s),
                weak_row_ratio: None,
                fallback: false,
                isph_options: CorrectedOptions::default(),
            };
            for (name, inputs) in [("divergence", &div_form), ("density", &density_form)] {
                let ctx = inputs.ctx(&cloud);
                let mut worst = 0.0f64;
                for i in cloud.interior() {
                    row.clear();
                    let b = rows.row(&ctx, i, &mut row);
                    let lhs: f64 = row.iter().map(|&(j, a)| a * p[j as usize]).sum();
                    let r = rows.operator(&ctx).radius(i);
                    worst = worst.max((lhs - b).abs() / (c * r * r / 4.0));
                }
                println!(
                    "{:?}/N_θ {} {name}: max |row·p − B|/(cR²/4) {worst:.1e}",
                    rp.mls_weight, rp.n_theta
                );
                // row·p cancels values |p| ≲ 3e3 down to cR²/4 ≲ 1.4: the 6×6 MLS round-off ε·cond(A)·|p|
                // (cond ≲ 1e3 at interior particles) over cR²/4 is ~1e-10 at the smallest R; 1e-9 asked
                assert!(worst < 1e-9, "{rp:?} {name}: {worst}");
            }
        }
    }

    #[test]
    fn support_check() {
        let r = RankineParams::default();
        assert!(r.check_support(3.6).is_ok());
        assert!(r.check_support(3.0).is_ok());
        let e = r.check_support(2.6).unwrap_err();
        assert!(e.contains("rw_over_s + ri_factor = 2.5 + 0.5 = 3 exceeds 2h/s = 2.6"), "{e}");
    }

    #[test]
    fn parameters_flat_with_the_projection_keys() {
        let p: IsphRParams =
            serde_yaml::from_str("{alpha: 0.0, ri_factor: 0.7, n_theta: 16, mls_basis: quadratic}").unwrap();
        assert_eq!(p.projection.alpha, 0.0);
        assert_eq!(p.rankine.ri_factor, 0.7);
        assert_eq!(p.rankine.n_theta, 16);
        assert_eq!(p.rankine.mls_basis, MlsBasisParam::Quadratic);
        assert_eq!(p.rankine.rw_over_s, 2.5);
        // serialised flat, and read back to itself
        let v = serde_yaml::to_value(p).unwrap();
        let m = v.as_mapping().unwrap();
        assert!(m.contains_key("alpha") && m.contains_key("ri_factor") && m.contains_key("centre_term"));
        assert_eq!(m.len(), all_keys().len());
        assert_eq!(serde_yaml::from_value::<IsphRParams>(v).unwrap(), p);
        let e = serde_yaml::from_str::<IsphRParams>("{ri_facter: 0.5}").unwrap_err().to_string();
        assert!(
            e.contains("unknown field `ri_facter`") && e.contains("`ri_factor`") && e.contains("`alpha`"),
            "{e}"
        );
        // the SPH-divergence gradient term is refused with its reason (0, the default, is accepted)
        let e = serde_yaml::from_str::<IsphRParams>("{gradient_stabilisation: 1.0}").unwrap_err().to_string();
        assert!(e.contains("gradient_stabilisation") && e.contains("not to ISPH_R"), "{e}");
        assert!(serde_yaml::from_str::<IsphRParams>("{gradient_stabilisation: 0.0}").is_ok());
    }
}
