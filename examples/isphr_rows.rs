//! Statistics of the ISPH_R inner rows (§6.4) on the dam-break A start (M = 800, walls on_wall): the sign
//! of the diagonal and the weight of the off-diagonal entries, per particle class:
//! `cargo run --release --example isphr_rows -- '{mls_basis: quadratic}'`.
use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::laplacian::RankineOperator;
use isphr::core::particles::Kind;
use isphr::methods::isph_r::IsphRParams;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let yaml = args.get(1).cloned().unwrap_or_else(|| "{}".into());
    let rp: IsphRParams = serde_yaml::from_str(&yaml).unwrap();
    let case = DamBreak {
        params: DamBreakParams { particles: 800, wall_offset: WallOffset::OnWall, ..Default::default() },
    };
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    sys.update_neighbours();
    let p = &sys.particles;
    let include: Vec<bool> = p.kind.iter().map(|&k| k != Kind::Dummy).collect();
    let op =
        RankineOperator::new(&p.pos, &sys.nbrs, &include, sys.kernel.support(), rp.rankine.options(sys.s));
    let mut row = Vec::new();
    let (mut pos_diag, mut worst_ratio, mut worst_i, mut min_neg) = (0, 0.0f64, 0usize, 0.0f64);
    for i in 0..p.len() {
        // inner particles only: not the top row or the face column (the initial free surface)
        if p.kind[i] != Kind::Fluid || p.pos[i][1] > 1.0 - sys.s || p.pos[i][0] > 0.5 - sys.s {
            continue;
        }
        row.clear();
        op.rankine_circle_row(i, &mut row);
        let d = row[0].1;
        let off_neg: f64 = row[1..].iter().filter(|e| e.1 < 0.0).map(|e| e.1).sum();
        let off_abs: f64 = row[1..].iter().map(|e| e.1.abs()).sum();
        if d >= 0.0 {
            pos_diag += 1;
        }
        let ratio = off_abs / d.abs();
        if ratio > worst_ratio {
            (worst_ratio, worst_i) = (ratio, i);
        }
        min_neg = min_neg.min(off_neg / d.abs());
    }
    let i = worst_i;
    println!(
        "{yaml}: {pos_diag} rows with A_II ≥ 0; max Σ|A_IJ|/|A_II| {worst_ratio:.2} at {i} ({:.4}, {:.4}); \
         most negative Σ(A_IJ < 0)/|A_II| {min_neg:.2}",
        p.pos[i][0], p.pos[i][1]
    );
}
