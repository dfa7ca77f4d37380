use isphr::cases::still_water::{StillWater, StillWaterParams};
use isphr::cases::Case;
use isphr::core::kernel::CubicSpline;
use isphr::core::system::System;
use isphr::core::time_loop::{run, RunControl};
use isphr::methods::wcsph::{Wcsph, WcsphParams};
fn main() {
    let case = StillWater {
        params: StillWaterParams {
            particles: 800,
            wall_offset: std::env::var("OFF")
                .map(|v| {
                    if v == "lattice" {
                        isphr::cases::tank::WallOffset::Lattice
                    } else {
                        isphr::cases::tank::WallOffset::OnWall
                    }
                })
                .unwrap_or_default(),
            h_over_s: std::env::var("HS").map(|v| v.parse().unwrap()).unwrap_or(1.8),
            ..Default::default()
        },
    };
    let setup = case.setup().unwrap();
    let kernel = CubicSpline::from_spacing(setup.s, setup.h_over_s);
    let mut sys =
        System::new(setup.particles, kernel, setup.s, setup.physics, setup.body_force, setup.domain, 1);
    let dtt: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.001);
    let n = (2.0 / setup.physics.t_ref() / dtt) as u64;
    let ctl = RunControl {
        dt: dtt * setup.physics.t_ref(),
        n_steps: n,
        output_every: n / 40,
        snapshot_steps: vec![],
    };
    let out = run(&mut sys, &mut Wcsph::new(WcsphParams::default()), &setup.probes, &ctl, &mut |_, _| {});
    println!("{:?}", out.error);
    for k in 0..out.series.len() {
        print!("{:8.3}", out.series.t_tilde[k]);
        for v in &out.series.values {
            print!(" {:9.4}", v[k]);
        }
        println!();
    }
    // where are the fastest particles
    let p = &sys.particles;
    let mut worst = (0.0, 0);
    for i in 0..p.len() {
        let v = p.vel[i][0].hypot(p.vel[i][1]);
        if v > worst.0 {
            worst = (v, i);
        }
    }
    println!("fastest {:?} at {:?} kind {:?}", worst, p.pos[worst.1], p.kind[worst.1]);
}
