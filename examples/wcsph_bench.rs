//! WCSPH step timing for A/B comparisons on a busy machine: the dam break at M particles and
//! h/s, each build of the pair loop (portable, AVX2, AVX-512 where the processor has them)
//! advanced in turns of `chunk` steps, `rounds` times, timed by thread CPU time. Prints the
//! fastest and the median turn per build in ms per step (the fastest is the least disturbed).
//!
//! cargo run --release --example wcsph_bench -- [M=7200] [h/s=1.3] [chunk=20] [rounds=10] [threads=1]
//! [builds=portable,avx2,avx512]

use isphr::cases::dam_break::{DamBreak, DamBreakParams};
use isphr::cases::tank::WallOffset;
use isphr::cases::Case;
use isphr::core::method::Method;
use isphr::experiment::runner::thread_cpu_seconds;
use isphr::methods::wcsph::{Simd, Wcsph, WcsphParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| args.get(k).map(|s| s.parse().unwrap()).unwrap_or(d);
    let (m, hs, chunk, rounds) =
        (arg(1, 7200.0) as usize, arg(2, 1.3), arg(3, 20.0) as u64, arg(4, 10.0) as usize);
    // the wall layout the runner gives WCSPH (`auto` → lattice), as in `make bench`
    let params =
        DamBreakParams { particles: m, h_over_s: hs, wall_offset: WallOffset::Lattice, ..Default::default() };
    let case = DamBreak { params };
    let setup = case.setup().unwrap();
    let dt = 0.000313 * setup.physics.t_ref();
    let threads = arg(5, 1.0) as usize;
    let names = args.get(6).cloned().unwrap_or_else(|| "portable,avx2,avx512".into());
    let builds: Vec<Simd> = [Simd::Portable, Simd::Avx2, Simd::Avx512]
        .into_iter()
        .filter(|s| s.available() && names.split(',').any(|n| n.eq_ignore_ascii_case(&format!("{s:?}"))))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| run(&setup, dt, &builds, threads, chunk, rounds));
}

fn run(setup: &isphr::cases::CaseSetup, dt: f64, builds: &[Simd], threads: usize, chunk: u64, rounds: usize) {
    // thread CPU time measures one thread only: with more, take the wall clock
    let clock =
        |t0: std::time::Instant| if threads > 1 { t0.elapsed().as_secs_f64() } else { thread_cpu_seconds() };
    let mut runs: Vec<_> = builds
        .iter()
        .map(|&b| {
            let mut sys = setup.system(threads);
            let mut w = Wcsph::new(WcsphParams::default()).with_simd(b);
            w.prepare(&mut sys).unwrap();
            (b, sys, w, Vec::new())
        })
        .collect();
    for _ in 0..rounds {
        for (_, sys, w, times) in runs.iter_mut() {
            let w0 = std::time::Instant::now();
            let t0 = clock(w0);
            for _ in 0..chunk {
                sys.step += 1;
                w.step(sys, dt).unwrap();
                sys.t = sys.step as f64 * dt;
            }
            times.push((clock(w0) - t0) / chunk as f64 * 1e3);
        }
    }
    for (b, sys, _, times) in runs.iter_mut() {
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let nf = sys.particles.count(isphr::core::particles::Kind::Fluid) as f64;
        println!(
            "{b:?}: fastest {:.3} ms/step ({:.2} MIPPS), median {:.3} ms/step, after {} steps",
            times[0],
            nf / times[0] / 1e3,
            times[times.len() / 2],
            sys.step
        );
    }
}
