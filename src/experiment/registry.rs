//! Which cases and methods exist, their default parameters as YAML mappings, and their
//! construction from resolved parameters. The only place that maps names to types.

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_yaml::{Mapping, Value};

use crate::cases::dam_break::{DamBreak, DamBreakParams};
use crate::cases::laplacian_patch::{LaplacianPatch, LaplacianPatchParams};
use crate::cases::sloshing::{SloshingSmall, SloshingSmallParams, SloshingViolent, SloshingViolentParams};
use crate::cases::still_water::{StillWater, StillWaterParams};
use crate::cases::Case;
use crate::methods::isph_r::{IsphR, IsphRParams};
use crate::methods::projection::{Projection, ProjectionParams};
use crate::methods::wcsph::{Wcsph, WcsphParams};
use crate::methods::Method;

/// Case names, as written in experiment files.
pub const CASES: &[&str] =
    &["dam_break", "still_water", "sloshing_small", "sloshing_violent", "laplacian_patch"];

/// Cases without a time loop: their jobs take no method, dt or t_end.
pub fn is_static_case(name: &str) -> bool {
    name == "laplacian_patch"
}
/// Method names, as written in experiment files.
pub const METHODS: &[&str] = &["wcsph", "isph", "cisph1", "cisph2", "isph_r"];

/// A parameter that does not fit its type: the path inside the parameters and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// Field path inside the parameter mapping (may be empty).
    pub path: String,
    /// What is wrong.
    pub message: String,
}

fn to_mapping<T: Serialize>(t: &T) -> Mapping {
    match serde_yaml::to_value(t).expect("parameters serialise") {
        Value::Mapping(m) => m,
        _ => unreachable!("parameter structs serialise to mappings"),
    }
}

/// Deserialise `T` from a mapping, and return it with its fully resolved mapping (defaults
/// filled in, values normalised by type), which is what job ids are hashed from.
pub fn resolve<T: DeserializeOwned + Serialize>(params: &Mapping) -> Result<(T, Mapping), ParamError> {
    let t: T = serde_path_to_error::deserialize(Value::Mapping(params.clone())).map_err(|e| {
        let path = e.path().to_string();
        ParamError {
            path: if path == "." { String::new() } else { path },
            message: e.into_inner().to_string(),
        }
    })?;
    let m = to_mapping(&t);
    Ok((t, m))
}

/// Default parameters of a case.
pub fn case_defaults(name: &str) -> Option<Mapping> {
    Some(match name {
        "dam_break" => to_mapping(&DamBreakParams::default()),
        "still_water" => to_mapping(&StillWaterParams::default()),
        "sloshing_small" => to_mapping(&SloshingSmallParams::default()),
        "sloshing_violent" => to_mapping(&SloshingViolentParams::default()),
        "laplacian_patch" => to_mapping(&LaplacianPatchParams::default()),
        _ => return None,
    })
}

/// Give a case that has walls the layout `method` prefers (`crate::methods::default_wall_offset`) when its
/// parameters leave `wall_offset` unset or `auto`, as the sweep does for every job.
pub fn prefer_wall_offset(case_defaults: &Mapping, case_params: &mut Mapping, method: &str) {
    let auto = case_params.get("wall_offset").is_none_or(|v| v.as_str() == Some("auto"));
    if case_defaults.contains_key("wall_offset") && auto {
        case_params.insert("wall_offset".into(), crate::methods::default_wall_offset(method).into());
    }
}

/// Resolve a case's parameters: its resolved mapping, or the offending field.
pub fn resolve_case(name: &str, params: &Mapping) -> Result<Mapping, ParamError> {
    match name {
        "dam_break" => resolve::<DamBreakParams>(params).map(|r| r.1),
        "still_water" => resolve::<StillWaterParams>(params).map(|r| r.1),
        "sloshing_small" => resolve::<SloshingSmallParams>(params).map(|r| r.1),
        "sloshing_violent" => resolve::<SloshingViolentParams>(params).map(|r| r.1),
        "laplacian_patch" => resolve::<LaplacianPatchParams>(params).map(|r| r.1),
        _ => Err(ParamError { path: String::new(), message: format!("unknown case `{name}`") }),
    }
}

/// Build a case from resolved parameters.
pub fn make_case(name: &str, params: &Mapping) -> Result<Box<dyn Case>, ParamError> {
    Ok(match name {
        "dam_break" => Box::new(DamBreak { params: resolve(params)?.0 }),
        "still_water" => Box::new(StillWater { params: resolve(params)?.0 }),
        "sloshing_small" => Box::new(SloshingSmall { params: resolve(params)?.0 }),
        "sloshing_violent" => Box::new(SloshingViolent { params: resolve(params)?.0 }),
        "laplacian_patch" => Box::new(LaplacianPatch { params: resolve(params)?.0 }),
        _ => return Err(ParamError { path: String::new(), message: format!("unknown case `{name}`") }),
    })
}

/// Default parameters of a method.
pub fn method_defaults(name: &str) -> Option<Mapping> {
    Some(match name {
        "wcsph" => to_mapping(&WcsphParams::default()),
        "isph" | "cisph1" | "cisph2" => to_mapping(&ProjectionParams::default()),
        "isph_r" => to_mapping(&IsphRParams::default()),
        _ => return None,
    })
}

/// Resolve a method's parameters.
pub fn resolve_method(name: &str, params: &Mapping) -> Result<Mapping, ParamError> {
    match name {
        "wcsph" => resolve::<WcsphParams>(params).map(|r| r.1),
        "isph" | "cisph1" | "cisph2" => resolve::<ProjectionParams>(params).map(|r| r.1),
        "isph_r" => resolve::<IsphRParams>(params).map(|r| r.1),
        _ => Err(ParamError { path: String::new(), message: format!("unknown method `{name}`") }),
    }
}

/// Build a method from resolved parameters.
pub fn make_method(name: &str, params: &Mapping) -> Result<Box<dyn Method>, ParamError> {
    Ok(match name {
        "wcsph" => Box::new(Wcsph::new(resolve(params)?.0)),
        "isph" => Box::new(Projection::isph(resolve(params)?.0)),
        "cisph1" => Box::new(Projection::cisph1(resolve(params)?.0)),
        "cisph2" => Box::new(Projection::cisph2(resolve(params)?.0)),
        "isph_r" => Box::new(IsphR::new(resolve(params)?.0)),
        _ => return Err(ParamError { path: String::new(), message: format!("unknown method `{name}`") }),
    })
}

/// A case and a method from their names and parameter mappings, with the wall layout the method prefers
/// filled in as the sweep does it ([`prefer_wall_offset`]) and the pair checked as at plan time: for the
/// step-by-step tools in examples/ (`trace`, `step_modes`).
pub fn case_and_method(
    case: &str,
    mut case_params: Mapping,
    method: &str,
    method_params: &Mapping,
) -> Result<(Box<dyn Case>, Box<dyn Method>), ParamError> {
    let defaults = case_defaults(case)
        .ok_or_else(|| ParamError { path: String::new(), message: format!("unknown case `{case}`") })?;
    prefer_wall_offset(&defaults, &mut case_params, method);
    let case_params = resolve_case(case, &case_params)?;
    let method_params = resolve_method(method, method_params)?;
    check_method_on_case(method, &method_params, &case_params)?;
    Ok((make_case(case, &case_params)?, make_method(method, &method_params)?))
}

/// Check what a method needs of the case it runs on, from both resolved parameter sets, at plan time.
/// On failure `path` lists the fields involved, comma-separated, the first the one to blame by default.
pub fn check_method_on_case(
    method: &str,
    method_params: &Mapping,
    case_params: &Mapping,
) -> Result<(), ParamError> {
    if method == "isph_r" {
        let (p, _) = resolve::<IsphRParams>(method_params)?;
        if let Some(h_over_s) = case_params.get("h_over_s").and_then(Value::as_f64) {
            p.rankine
                .check_support(2.0 * h_over_s)
                .map_err(|message| ParamError { path: "h_over_s,rw_over_s,ri_factor".into(), message })?;
        }
    }
    Ok(())
}
