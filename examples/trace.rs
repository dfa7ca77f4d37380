//! Any case with any method, step by step, printing the solver's work, the largest fluid speed and
//! acceleration and where they are, the free-surface count and how it changed, and the pressure range:
//! `cargo run --release --example trace -- CASE 'CASE_YAML' METHOD 'METHOD_YAML' DT_TILDE STEPS EVERY`,
//! e.g. `trace sloshing_small '{particles: 800}' cisph2 '{alpha: 0.0}' 0.002 3000 50`.
//! A line is printed every EVERY steps, at every step whose largest acceleration exceeds ACCEL (env,
//! in g; default 1) and at the failing step; the phase times at the end. `WATCH=i` lists particle i's
//! neighbours after step 1; `BOX='k0 k1 x0 x1 y0 y1'` lists every particle in the box after steps
//! k0…k1; `TRACK='i j …'` prints those particles after every step. The still tank of
//! docs/experiments.md: `trace still_water '{}' cisph2 '{…}' 0.002 1108 92` (`{wall_offset: lattice}` for
//! the lattice walls).
use isphr::core::particles::Kind;
use isphr::experiment::registry;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let name = arg(3, "cisph2");
    // the wall layout each method prefers, as the sweep picks it
    let (case, mut m) = registry::case_and_method(
        &arg(1, "sloshing_small"),
        serde_yaml::from_str(&arg(2, "{}")).unwrap(),
        &name,
        &serde_yaml::from_str(&arg(4, "{}")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{}: {}", e.path, e.message));
    let dt_tilde: f64 = arg(5, "0.002").parse().unwrap();
    let nsteps: u64 = arg(6, "1000").parse().unwrap();
    let every: u64 = arg(7, "50").parse().unwrap();
    let accel_g: f64 = std::env::var("ACCEL").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    let watch: Option<usize> = std::env::var("WATCH").ok().and_then(|v| v.parse().ok());
    // BOX='k0 k1 x0 x1 y0 y1': every particle in the box after each step k0..=k1
    let dump_box: Option<(u64, u64, [f64; 4])> = std::env::var("BOX").ok().map(|v| {
        let f: Vec<f64> = v.split_whitespace().map(|x| x.parse().expect("BOX: six numbers")).collect();
        assert_eq!(f.len(), 6, "BOX: 'k0 k1 x0 x1 y0 y1'");
        (f[0] as u64, f[1] as u64, [f[2], f[3], f[4], f[5]])
    });
    let track: Vec<usize> = std::env::var("TRACK")
        .map(|v| v.split_whitespace().map(|x| x.parse().expect("TRACK: particle indices")).collect())
        .unwrap_or_default();
    let setup = case.setup().unwrap();
    let mut sys = setup.system(1);
    m.prepare(&mut sys).unwrap();
    let dt = dt_tilde * setup.physics.t_ref();
    let g = setup.physics.g;
    let mut prev_vel = sys.particles.vel.clone();
    let mut prev_fs = sys.particles.free_surface.clone();
    let (t0, mut tn, mut ta, mut ts, mut iters) = (std::time::Instant::now(), 0.0, 0.0, 0.0, 0u64);
    let (mut lu_fb, mut row_fb) = (0u64, 0u64);
    for k in 1..=nsteps {
        sys.step = k;
        prev_vel.copy_from_slice(&sys.particles.vel);
        prev_fs.copy_from_slice(&sys.particles.free_surface);
        // as the runner's time loop: a step that leaves particles outside the tank (or non-finite) fails
        let r = m.step(&mut sys, dt).and_then(|info| {
            sys.t = k as f64 * dt;
            sys.check(m.checks_density()).map(|_| info)
        });
        let p = &sys.particles;
        let (mut umax, mut iu, mut amax, mut ia) = (0.0, 0, 0.0, 0);
        let (mut pmax, mut pmin) = (f64::MIN, f64::MAX);
        let (mut fs, mut on, mut off) = (0, 0, 0);
        for i in 0..p.len() {
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let v = p.vel[i][0].hypot(p.vel[i][1]);
            if v > umax {
                (umax, iu) = (v, i);
            }
            let acc = (p.vel[i][0] - prev_vel[i][0]).hypot(p.vel[i][1] - prev_vel[i][1]) / dt / g;
            if acc > amax {
                (amax, ia) = (acc, i);
            }
            pmax = pmax.max(p.p[i]);
            pmin = pmin.min(p.p[i]);
            fs += p.free_surface[i] as usize;
            match (prev_fs[i], p.free_surface[i]) {
                (false, true) => on += 1,
                (true, false) => off += 1,
                _ => {}
            }
        }
        if let Ok(x) = &r {
            (tn, ta, ts, iters) =
                (tn + x.t_neighbours, ta + x.t_assembly, ts + x.t_solve, iters + x.solver_iterations as u64);
            (lu_fb, row_fb) = (lu_fb + x.lu_fallbacks as u64, row_fb + x.row_fallback as u64);
            if x.row_fallback || x.lu_fallbacks > 0 {
                println!("step {k}: {} LU fallback(s), fallback rows {}", x.lu_fallbacks, x.row_fallback);
            }
        }
        if k % every == 0 || r.is_err() || amax > accel_g {
            let s = r.as_ref().map(|x| (x.solver_iterations, x.residual)).map_err(|e| e.to_string());
            let rgd = setup.physics.rho0 * g * setup.physics.l_ref;
            println!(
                "step {k} t~ {:.3}: {s:?} fs {fs} (+{on} −{off}) | max|u| {umax:.3e} at {iu} ({:.4}, {:.4}) fs {} \
                 | max|du/dt|/g {amax:.3e} at {ia} ({:.4}, {:.4}) fs {} | p/ρgL [{:.3}, {:.3}]",
                sys.t_tilde(),
                p.pos[iu][0],
                p.pos[iu][1],
                p.free_surface[iu],
                p.pos[ia][0],
                p.pos[ia][1],
                p.free_surface[ia],
                pmin / rgd,
                pmax / rgd,
            );
        }
        if let Some((k0, k1, b)) = dump_box {
            if (k0..=k1).contains(&k) {
                let rgd = setup.physics.rho0 * g * setup.physics.l_ref;
                for i in 0..p.len() {
                    let [x, y] = p.pos[i];
                    if x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] {
                        println!(
                            "  box {k} {i} {:?} ({x:.5}, {y:.5}) u ({:.4}, {:.4}) p/ρgL {:.4} fs {} ρ*/ρ0 {:.4}",
                            p.kind[i],
                            p.vel[i][0],
                            p.vel[i][1],
                            p.p[i] / rgd,
                            p.free_surface[i],
                            p.rho[i] / setup.physics.rho0
                        );
                    }
                }
            }
        }
        for &i in &track {
            let rgd = setup.physics.rho0 * g * setup.physics.l_ref;
            println!(
                "  track {k} {i} ({:.5}, {:.5}) u ({:.4}, {:.4}) p/ρgL {:.4} fs {} ρ*/ρ0 {:.4}",
                p.pos[i][0],
                p.pos[i][1],
                p.vel[i][0],
                p.vel[i][1],
                p.p[i] / rgd,
                p.free_surface[i],
                p.rho[i] / setup.physics.rho0
            );
        }
        if let Some(w) = watch {
            if k == 1 {
                let rho0 = setup.physics.rho0;
                println!(
                    "particle {w} at {:?} ρ*/ρ0 {:.4} fs {}",
                    p.pos[w],
                    p.rho[w] / rho0,
                    p.free_surface[w]
                );
                for &j in sys.nbrs.of(w) {
                    let j = j as usize;
                    let (dx, dy) = (p.pos[j][0] - p.pos[w][0], p.pos[j][1] - p.pos[w][1]);
                    let wet = sys.nbrs.of(j).iter().any(|&q| p.kind[q as usize] == Kind::Fluid);
                    println!(
                        "  {j} {:?} angle {:.1}° r/s {:.2} ρ*/ρ0 {:.4} wet {wet}",
                        p.kind[j],
                        dy.atan2(dx).to_degrees(),
                        dx.hypot(dy) / setup.s,
                        p.rho[j] / rho0
                    );
                }
            }
        }
        if r.is_err() {
            break;
        }
    }
    println!(
        "wall {:.3} s: neighbours {tn:.3}, assembly {ta:.3}, solve {ts:.3}; {iters} solver iterations; \
         {lu_fb} LU fallbacks, {row_fb} steps with the fallback rows",
        t0.elapsed().as_secs_f64()
    );
}
