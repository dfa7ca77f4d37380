//! Print chosen columns of a results summary: `cargo run --release --example summary -- results/X col1 col2 …`
//! (columns are matched by substring; `id`, `method`, `status` always shown).
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(&args[1]);
    let df = isphr::experiment::store::read_parquet(&dir.join("summary.parquet"))?;
    let mut cols: Vec<String> = vec!["method".into(), "status".into()];
    for pat in &args[2..] {
        for c in df.get_column_names() {
            if c.as_str().contains(pat.as_str()) && !cols.contains(&c.to_string()) {
                cols.push(c.to_string());
            }
        }
    }
    let sel = df.select(cols)?;
    std::env::set_var("POLARS_FMT_MAX_ROWS", "200");
    std::env::set_var("POLARS_FMT_MAX_COLS", "40");
    std::env::set_var("POLARS_FMT_STR_LEN", "60");
    std::env::set_var("POLARS_FMT_TABLE_WIDTH", "250");
    println!("{sel}");
    Ok(())
}
