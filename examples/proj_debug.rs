use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::method::Method;
use isphr::core::particles::Kind;
use isphr::methods::projection::{Projection, ProjectionParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(|s| s.as_str()).unwrap_or("cisph2");
    let yaml = args.get(2).cloned().unwrap_or_else(|| "{}".into());
    let params: ProjectionParams = serde_yaml::from_str(&yaml).unwrap();
    let case = StillWater {
        params: StillWaterParams {
            particles: 800,
            wall_offset: if std::env::var("LATTICE").is_ok() {
                WallOffset::Lattice
            } else {
                WallOffset::OnWall
            },
            ..Default::default()
        },
    };
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    let mut m = match name {
        "isph" => Projection::isph(params),
        "cisph1" => Projection::cisph1(params),
        _ => Projection::cisph2(params),
    };
    m.prepare(&mut sys).unwrap();
    let dt = 0.002 * setup.physics.t_ref();
    let nsteps: u64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(20);
    let t0 = std::time::Instant::now();
    let (mut ts, mut ta, mut tn, mut it) = (0.0, 0.0, 0.0, 0u64);
    for k in 1..=nsteps {
        sys.step = k;
        let r = m.step(&mut sys, dt);
        sys.t = k as f64 * dt;
        let p = &sys.particles;
        let mut worst = (0.0, 0usize);
        for i in 0..p.len() {
            if p.kind[i] == Kind::Fluid {
                let v = p.vel[i][0].hypot(p.vel[i][1]);
                if v > worst.0 {
                    worst = (v, i);
                }
            }
        }
        let i = worst.1;
        if let Ok(x) = &r {
            ts += x.t_solve;
            ta += x.t_assembly;
            tn += x.t_neighbours;
            it += x.solver_iterations as u64;
        }
        if k % (nsteps / 12).max(1) == 0 || r.is_err() {
            println!(
                "step {k}: {:?} max|u| {:.4e} at {i} {:?} p {:.1} fs {} | {:?}",
                r.as_ref().map(|x| x.solver_iterations),
                worst.0,
                p.pos[i],
                p.p[i],
                p.free_surface[i],
                m.last_solve().fs
            );
        }
        if std::env::var("DUMP_AT").ok().and_then(|v| v.parse::<u64>().ok()) == Some(k) {
            let mut idx: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] == Kind::Fluid).collect();
            idx.sort_by(|&a, &b| p.vel[b][0].hypot(p.vel[b][1]).total_cmp(&p.vel[a][0].hypot(p.vel[a][1])));
            for &i in idx.iter().take(16) {
                println!(
                    "  {i}: x {:.5} {:.5} u {:+.3e} {:+.3e} p {:.2} fs {} rho* {:.4}",
                    p.pos[i][0],
                    p.pos[i][1],
                    p.vel[i][0],
                    p.vel[i][1],
                    p.p[i],
                    p.free_surface[i],
                    p.rho[i] / 1000.0
                );
            }
        }
        if r.is_err() {
            println!("{:?}", r);
            break;
        }
    }
    println!(
        "wall {:.3} s, neighbours {tn:.3}, assembly {ta:.3}, solve {ts:.3}, iterations {it}",
        t0.elapsed().as_secs_f64()
    );
}
