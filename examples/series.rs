//! Print chosen columns of a job's time series, every k-th row:
//! `cargo run --release --example series -- results/X/jobs/ID K col1 col2 …` (columns matched by substring;
//! `t_tilde` always shown).
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(&args[1]);
    let every: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(100);
    let df = isphr::experiment::store::read_parquet(&dir.join("series.parquet"))?;
    let mut cols: Vec<String> = vec!["t_tilde".into()];
    for pat in &args[3..] {
        for c in df.get_column_names() {
            if c.as_str().contains(pat.as_str()) && !cols.contains(&c.to_string()) {
                cols.push(c.to_string());
            }
        }
    }
    let n = df.height();
    let rows: Vec<u32> = (0..n).step_by(every.max(1)).map(|r| r as u32).collect();
    let idx = polars::prelude::IdxCa::from_vec("idx".into(), rows);
    let sel = df.select(cols)?.take(&idx)?;
    std::env::set_var("POLARS_FMT_MAX_ROWS", "400");
    std::env::set_var("POLARS_FMT_MAX_COLS", "40");
    std::env::set_var("POLARS_FMT_TABLE_WIDTH", "250");
    println!("{sel}");
    Ok(())
}
