//! Kernel-sum density ρ/ρ0 of the still tank at t = 0, per row of the middle column and along the bottom
//! row: `cargo run --release --example rho_rows` (`LATTICE=1` for `wall_offset: lattice`).
use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::particles::Kind;

fn main() {
    let lattice = std::env::var("LATTICE").is_ok();
    let case = StillWater {
        params: StillWaterParams {
            particles: 800,
            wall_offset: if lattice { WallOffset::Lattice } else { WallOffset::OnWall },
            ..Default::default()
        },
    };
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    sys.update_neighbours();
    let p = &sys.particles;
    let k = sys.kernel;
    let rho = |i: usize| {
        let mut r = p.mass[i] * k.w(0.0);
        for &j in sys.nbrs.of(i) {
            let j = j as usize;
            r += p.mass[j] * k.w((p.pos[i][0] - p.pos[j][0]).hypot(p.pos[i][1] - p.pos[j][1]));
        }
        r / case.params.rho0
    };
    let s = setup.s;
    let mid = 0.5 * case.params.width;
    let fluid: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] == Kind::Fluid).collect();
    let mut col: Vec<usize> =
        fluid.iter().copied().filter(|&i| (p.pos[i][0] - mid).abs() < 0.6 * s).collect();
    col.sort_by(|&a, &b| p.pos[b][1].total_cmp(&p.pos[a][1]));
    println!("middle column (x = {:.4}), top to bottom:", p.pos[col[0]][0]);
    for &i in &col {
        println!("  y/s {:6.2}  rho/rho0 {:.4}", p.pos[i][1] / s, rho(i));
    }
    let ymin = fluid.iter().map(|&i| p.pos[i][1]).fold(f64::INFINITY, f64::min);
    let mut row: Vec<usize> =
        fluid.iter().copied().filter(|&i| (p.pos[i][1] - ymin).abs() < 0.1 * s).collect();
    row.sort_by(|&a, &b| p.pos[a][0].total_cmp(&p.pos[b][0]));
    println!("bottom row, first 5 from the left wall:");
    for &i in row.iter().take(5) {
        println!("  x/s {:6.2}  rho/rho0 {:.4}", p.pos[i][0] / s, rho(i));
    }
}
