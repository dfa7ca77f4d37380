//! Free-surface identification on a dam-break snapshot (docs/method.md §9, the paper's Fig. 5):
//! `cargo run --release --example fs_fig5 -- [method] [M] [t_end] [out.png]` (defaults cisph2 3200 2.0
//! results/fs_fig5.png). Runs the dam break (case defaults, walls on_wall) to t~ = t_end with the method's
//! defaults (but α = 0), then on that one state detects the surface with zheng2012 (history = the method's last two
//! steps' flags) and with density_only (ρ*/ρ0 ≤ 0.9), and counts the *interior false positives*: flagged
//! particles with a full neighbourhood, i.e. whose largest angular gap between neighbours (all kinds,
//! within 2h) is below 90°. Draws both panels (flagged red, false positives blue) into the PNG.

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::free_surface::{detect_free_surface, FsInput, FsMode, FsParams};
use isphr::core::particles::Kind;
use isphr::core::system::System;
use isphr::core::time_loop::{run, RunControl};
use isphr::methods::projection::{Projection, ProjectionParams};
use plotters::prelude::*;

fn largest_gap_deg(sys: &System, i: usize) -> f64 {
    let p = &sys.particles;
    let mut a: Vec<f64> = sys
        .nbrs
        .of(i)
        .iter()
        .map(|&j| {
            let q = p.pos[j as usize];
            (q[1] - p.pos[i][1]).atan2(q[0] - p.pos[i][0]).to_degrees()
        })
        .collect();
    if a.len() < 2 {
        return 360.0;
    }
    a.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let mut gap = a[0] + 360.0 - a[a.len() - 1];
    for w in a.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    gap
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let method = args.get(1).cloned().unwrap_or_else(|| "cisph2".into());
    let m: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(3200);
    let t_end: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(2.0);
    let out = args.get(4).cloned().unwrap_or_else(|| "results/fs_fig5.png".into());
    let case = DamBreak {
        params: DamBreakParams { particles: m, wall_offset: WallOffset::OnWall, ..Default::default() },
    };
    let setup = case.setup().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut sys = setup.system(2);
    // α = 0: the paper's α = 0.1 diverges in this reconstruction (docs/experiments.md)
    let params = ProjectionParams { alpha: 0.0, ..ProjectionParams::default() };
    let mut pm = match method.as_str() {
        "isph" => Projection::isph(params),
        "cisph1" => Projection::cisph1(params),
        _ => Projection::cisph2(params),
    };
    let dt_tilde = 0.002;
    let ctl = RunControl {
        dt: dt_tilde * setup.physics.t_ref(),
        n_steps: (t_end / dt_tilde).round() as u64,
        output_every: 1000,
        snapshot_steps: vec![],
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let res = pool.install(|| run(&mut sys, &mut pm, &[], &ctl, &mut |_, _| {}));
    if let Some(e) = res.error {
        anyhow::bail!("run failed: {e}");
    }
    // one state: neighbours and ρ* at the final positions
    sys.update_neighbours();
    let n = sys.particles.len();
    let rho0 = sys.physics.rho0;
    let mut ratio = vec![0.0; n];
    for i in 0..n {
        let p = &sys.particles;
        let mut r = p.mass[i] * sys.kernel.w(0.0);
        for &j in sys.nbrs.of(i) {
            let q = p.pos[j as usize];
            r += p.mass[j as usize] * sys.kernel.w((p.pos[i][0] - q[0]).hypot(p.pos[i][1] - q[1]));
        }
        ratio[i] = r / rho0;
    }
    let history = sys.particles.free_surface.clone();
    let input = FsInput {
        pos: &sys.particles.pos,
        kind: &sys.particles.kind,
        rho_ratio: &ratio,
        neighbours: &sys.nbrs,
        previous: &history,
        before_previous: &history,
        walls_fill: None,
    };
    let gaps: Vec<f64> = (0..n).map(|i| largest_gap_deg(&sys, i)).collect();
    let root = BitMapBackend::new(&out, (1600, 850)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    let fluid = sys.particles.count(Kind::Fluid);
    println!("{method}, M = {m}, t~ = {t_end}: {fluid} fluid particles");
    for (k, mode) in [FsMode::Zheng2012, FsMode::DensityOnly].into_iter().enumerate() {
        let mut flags = vec![false; n];
        let c = detect_free_surface(&FsParams { mode, ..FsParams::default() }, &input, &mut flags, false);
        let fp: Vec<usize> = (0..n).filter(|&i| flags[i] && gaps[i] < 90.0).collect();
        println!(
            "  {mode:?}: flagged {}, interior false positives (largest neighbour gap < 90°) {}",
            c.flagged,
            fp.len()
        );
        let area = &panels[k];
        let (w, h) = area.dim_in_pixel();
        let scale = (w as f64 - 20.0) / 2.05;
        let to_px = |x: [f64; 2]| -> (i32, i32) {
            (10 + (x[0] * scale) as i32, h as i32 - 10 - (x[1] * scale) as i32)
        };
        ensure_font();
        area.draw(&Text::new(
            format!("{mode:?}: {} flagged (red), {} interior false positives (blue)", c.flagged, fp.len()),
            (20, 20),
            ("sans-serif", 22),
        ))?;
        for i in 0..n {
            let p = &sys.particles;
            if p.kind[i] == Kind::Dummy || p.pos[i][1] > 1.2 {
                continue;
            }
            let colour = if p.kind[i] == Kind::Wall {
                BLACK.mix(0.6)
            } else if flags[i] && gaps[i] < 90.0 {
                BLUE.mix(1.0)
            } else if flags[i] {
                RED.mix(1.0)
            } else {
                RGBColor(170, 170, 170).mix(1.0)
            };
            let r = if flags[i] { 3 } else { 2 };
            area.draw(&Circle::new(to_px(p.pos[i]), r, colour.filled()))?;
        }
    }
    root.present()?;
    println!("  picture: {out}");
    Ok(())
}

fn ensure_font() {
    static ONCE: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| ())
            .expect("font");
    });
}
