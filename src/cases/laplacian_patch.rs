//! The Laplacian patch test as a case of the runner (docs/method.md §12.0, Figs. 1–3): no time
//! loop; one job evaluates one operator on one disordered particle set and reports E_r,ave,
//! E_r,max, E_r,rms and the 10 % histogram, with the per-particle errors as a table.
//! The numerics are in `patch_test`; this file maps YAML parameters onto them.

use serde::{Deserialize, Serialize};

use super::patch_test::{run_patch, PatchOperator, PatchParams, RankinePatchOptions};
use super::{Case, CaseError, CaseSetup, Metric, StaticOutput};
use crate::core::laplacian::{CentreTerm, Cisph1Gradient, Normaliser};
use crate::core::mls::MlsWeight;
use crate::core::probes::Series;

/// Operator names as written in experiment files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorName {
    /// ISPH, Eq. (20a).
    Isph,
    /// CISPH1, Eqs. (20b) + (20c).
    Cisph1,
    /// CISPH2, Eqs. (20b) + (20d).
    Cisph2,
    /// ISPH_R circle mean with linear MLS (§6.5 diagnostic).
    RankineLinear,
    /// ISPH_R circle mean with quadratic MLS (beyond the paper).
    RankineQuadratic,
}

impl OperatorName {
    /// The name, as in experiment files and results.
    pub fn as_str(self) -> &'static str {
        match self {
            OperatorName::Isph => "isph",
            OperatorName::Cisph1 => "cisph1",
            OperatorName::Cisph2 => "cisph2",
            OperatorName::RankineLinear => "rankine_linear",
            OperatorName::RankineQuadratic => "rankine_quadratic",
        }
    }

    fn operator(self) -> PatchOperator {
        match self {
            OperatorName::Isph => PatchOperator::Isph,
            OperatorName::Cisph1 => PatchOperator::Cisph1,
            OperatorName::Cisph2 => PatchOperator::Cisph2,
            OperatorName::RankineLinear => PatchOperator::RankineLinear,
            OperatorName::RankineQuadratic => PatchOperator::RankineQuadratic,
        }
    }
}

/// Normaliser of the corrected Laplacian (§5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormaliserName {
    /// τ, the η-consistent trace (default).
    Tau,
    /// tr Γ.
    Trace,
}

/// Form of the CISPH1 gradient (20c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientForm {
    /// Σ V_j (f_j − f_i) ∇W (default).
    Difference,
    /// Σ V_j f_j ∇W.
    Plain,
}

/// MLS weight of the ISPH_R diagnostic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightName {
    /// 1 − 6q² + 8q³ − 3q⁴ (default).
    Quartic,
    /// Ma's Gaussian with c = r_w.
    Gaussian,
}

/// Patch-test parameters; defaults are §12.0 and §14.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaplacianPatchParams {
    /// Cells per side n on [2, 3]² (s = 1/n; the paper: 10, 20, …, 100).
    pub cells: usize,
    /// Disorder k: each particle moves by k·s·(U − 0.5) in x and in y.
    pub k: f64,
    /// Seed of the displacements.
    pub seed: u64,
    /// The operator under test.
    pub operator: OperatorName,
    /// h/s (1.8).
    pub h_over_s: f64,
    /// η²/h² (0.01).
    pub eta2_over_h2: f64,
    /// Corrected Laplacian normaliser.
    pub normaliser: NormaliserName,
    /// CISPH1 gradient form.
    pub cisph1_gradient: GradientForm,
    /// ISPH_R diagnostic: MLS weight.
    pub mls_weight: WeightName,
    /// ISPH_R diagnostic: r_w / s (2.5).
    pub rw_over_s: f64,
    /// ISPH_R diagnostic: circle points N_θ (8).
    pub n_theta: usize,
    /// ISPH_R diagnostic: R_I = c_R·min(d_min, s) (0.5).
    pub ri_factor: f64,
}

impl Default for LaplacianPatchParams {
    fn default() -> Self {
        Self {
            cells: 20,
            k: 0.0,
            seed: 1,
            operator: OperatorName::Isph,
            h_over_s: 1.8,
            eta2_over_h2: 0.01,
            normaliser: NormaliserName::Tau,
            cisph1_gradient: GradientForm::Difference,
            mls_weight: WeightName::Quartic,
            rw_over_s: 2.5,
            n_theta: 8,
            ri_factor: 0.5,
        }
    }
}

/// The patch-test case.
#[derive(Debug, Clone, PartialEq)]
pub struct LaplacianPatch {
    /// Its parameters.
    pub params: LaplacianPatchParams,
}

impl LaplacianPatch {
    fn patch_params(&self) -> PatchParams {
        let q = &self.params;
        let mut p = PatchParams::new(q.cells, q.k, q.seed, q.operator.operator());
        p.h_over_s = q.h_over_s;
        p.eta2_over_h2 = q.eta2_over_h2;
        p.corrected.normaliser = match q.normaliser {
            NormaliserName::Tau => Normaliser::Tau,
            NormaliserName::Trace => Normaliser::Trace,
        };
        p.corrected.cisph1_gradient = match q.cisph1_gradient {
            GradientForm::Difference => Cisph1Gradient::Difference,
            GradientForm::Plain => Cisph1Gradient::Plain,
        };
        p.rankine = RankinePatchOptions {
            weight: match q.mls_weight {
                WeightName::Quartic => MlsWeight::Quartic,
                WeightName::Gaussian => MlsWeight::Gaussian,
            },
            rw_over_s: q.rw_over_s,
            n_theta: q.n_theta,
            c_r: q.ri_factor,
            centre: CentreTerm::Mls,
        };
        p
    }
}

impl Case for LaplacianPatch {
    fn name(&self) -> &'static str {
        "laplacian_patch"
    }

    fn validate(&self) -> Result<(), CaseError> {
        let q = &self.params;
        let bad = |field: &str, reason: String| Err(CaseError::Invalid { field: field.into(), reason });
        if q.cells < 5 {
            return bad("cells", format!("needs at least 5 cells per side, got {}", q.cells));
        }
        if !(q.k >= 0.0 && q.k.is_finite()) {
            return bad("k", format!("must be ≥ 0, got {}", q.k));
        }
        for (f, v) in [("h_over_s", q.h_over_s), ("rw_over_s", q.rw_over_s), ("ri_factor", q.ri_factor)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, format!("must be positive, got {v}"));
            }
        }
        if q.n_theta < 3 {
            return bad("n_theta", format!("needs at least 3 circle points, got {}", q.n_theta));
        }
        Ok(())
    }

    fn setup(&self) -> Result<CaseSetup, CaseError> {
        Err(CaseError::Invalid { field: "case".into(), reason: "the patch test has no time loop".into() })
    }

    fn metrics(&self, _series: &Series) -> Vec<Metric> {
        Vec::new()
    }

    fn evaluate(&self) -> Option<Result<StaticOutput, CaseError>> {
        Some(self.validate().map(|_| {
            let r = run_patch(&self.patch_params());
            let n = self.params.cells;
            let mut metrics: Vec<Metric> = vec![
                ("e_ave".into(), r.e_ave),
                ("e_max".into(), r.e_max),
                ("e_rms".into(), r.e_rms),
                ("n_window".into(), r.n_window as f64),
                ("bin_10_20".into(), r.bin_10_20() as f64),
                ("over_20pct".into(), r.over_20pct as f64),
            ];
            for (b, &c) in r.histogram.iter().enumerate() {
                metrics.push((format!("bin_{:02}_{:02}", b * 10, (b + 1) * 10), c as f64));
            }
            StaticOutput {
                label: self.params.operator.as_str().to_string(),
                metrics,
                particles: n * n,
                s: 1.0 / n as f64,
                columns: vec![("error".into(), r.errors)],
            }
        }))
    }
}
