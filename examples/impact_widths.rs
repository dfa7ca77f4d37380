//! How the violent sloshing's impact count depends on `impact_smoothing`: re-read the stored jobs of a
//! results directory with each width and print impacts and impact period of one pressure column.
//! `cargo run --release --example impact_widths -- results/X p_left_100mm_fluid 0 0.01 0.02 0.05 0.1 0.2`
use isphr::experiment::{registry, store};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 4, "usage: impact_widths RESULTS COLUMN WIDTH…");
    let out = Path::new(&args[1]);
    let column = &args[2];
    let widths: Vec<f64> = args[3..].iter().map(|w| w.parse()).collect::<Result<_, _>>()?;
    for id in store::stored_job_ids(out) {
        let record = store::read_job(out, &id)?;
        let Ok(series) = store::read_series(&store::job_dir(out, &id)) else { continue };
        let mut line = format!(
            "{id} M = {}:",
            record
                .case_params
                .get("particles")
                .and_then(|v| v.as_u64())
                .map_or("?".into(), |m| m.to_string())
        );
        for &w in &widths {
            let mut params = record.case_params.clone();
            params.insert("impact_smoothing".into(), w.into());
            let case = registry::make_case(&record.case, &params)
                .map_err(|e| anyhow::anyhow!("{}: {}", e.path, e.message))?;
            let m = case.metrics(&series);
            let get = |k: &str| m.iter().find(|x| x.0 == format!("{column}_{k}")).map_or(f64::NAN, |x| x.1);
            line += &format!("  {w}: {} at {:.2} T", get("impacts"), get("impact_period"));
        }
        println!("{line}");
    }
    Ok(())
}
