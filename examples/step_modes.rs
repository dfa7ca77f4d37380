//! The growth factor of one time step on small velocities (`isphr::core::step_modes`): power iteration
//! with the particles frozen and the body force off, from a case's start. Prints ‖u⁺‖/‖u‖, the sign of
//! (u⁺, u) (− : the mode flips each step) and where the largest |u⁺| is; the factor tends to the step's
//! largest |eigenvalue| on the fluid velocities (1 or below for a stable projection).
//! `cargo run --release --example step_modes -- CASE 'CASE_YAML' METHOD 'METHOD_YAML' DT_TILDE ITERS EVERY`,
//! e.g. `step_modes still_water '{}' cisph2 '{alpha: 0.0}' 0.002 800 100`. `DUMP_ABOVE=y` prints the
//! last u⁺ of the fluid above height y (m), over its largest |u⁺|. `GRAVITY=1` keeps the body force and lets
//! the particles move (the disturbance of a state the step keeps at rest, such as an exact still tank).
use isphr::core::particles::Kind;
use isphr::core::step_modes::StepModes;
use isphr::experiment::registry;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let name = arg(3, "cisph2");
    // the wall layout each method prefers, as the sweep picks it
    let (case, mut m) = registry::case_and_method(
        &arg(1, "still_water"),
        serde_yaml::from_str(&arg(2, "{}")).unwrap(),
        &name,
        &serde_yaml::from_str(&arg(4, "{}")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{}: {}", e.path, e.message));
    let dt_tilde: f64 = arg(5, "0.002").parse().unwrap();
    let iters: u64 = arg(6, "800").parse().unwrap();
    let every: u64 = arg(7, "100").parse().unwrap();
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    m.prepare(&mut sys).unwrap();
    let dt = dt_tilde * setup.physics.t_ref();
    // GRAVITY=1: keep the body force and let the particles move (`StepModes::with_gravity`)
    let mut modes = if std::env::var("GRAVITY").is_ok() {
        StepModes::with_gravity(&mut sys, 7, 1e-9)
    } else {
        StepModes::new(&mut sys, 7, 1e-9)
    };
    let mut log_sum = 0.0;
    for k in 1..=iters {
        let f = match modes.iterate(m.as_mut(), &mut sys, dt) {
            Ok(f) => f,
            Err(e) => {
                println!("iteration {k}: {e}");
                return;
            }
        };
        log_sum += f.factor.ln();
        if k % every == 0 || k == iters {
            let x = modes.positions()[f.largest];
            println!(
                "iteration {k}: factor {:.6} (sign of (u+, u) {}), mean factor so far {:.6}; largest |u+| {:.3} of \
                 the rms at {} ({:.4}, {:.4}) fs {}",
                f.factor,
                if f.same_sign { "+" } else { "−" },
                (log_sum / k as f64).exp(),
                f.largest_over_rms,
                f.largest,
                x[0],
                x[1],
                sys.particles.free_surface[f.largest]
            );
        }
    }
    if let Ok(ymin) = std::env::var("DUMP_ABOVE") {
        let ymin: f64 = ymin.parse().expect("DUMP_ABOVE: a height in m");
        let (u, x) = (modes.velocity(), modes.positions());
        let umax = u.iter().fold(0.0f64, |m, v| m.max(v[0].hypot(v[1])));
        for i in 0..u.len() {
            if sys.particles.kind[i] == Kind::Fluid && x[i][1] > ymin {
                println!(
                    "  {i} ({:.4}, {:.4}) fs {} u/umax ({:+.4}, {:+.4})",
                    x[i][0],
                    x[i][1],
                    sys.particles.free_surface[i] as u8,
                    u[i][0] / umax,
                    u[i][1] / umax
                );
            }
        }
    }
}
