//! Micro-benchmarks behind figures quoted in the README (a program, not a test):
//! `cargo bench --bench kernels`
//! - the Hertz–Mindlin kernel alone, ns per call, on static-contact inputs;
//! - the cost of waking an idle rayon worker: two parallel tasks of 800 µs after a sequential
//!   section of S µs, with 1 and 2 threads (ideal: S + 1600 and S + 800 µs).

use std::time::Instant;

use rayon::prelude::*;
use thermobed::systems::glam::DVec3;
use thermobed::systems::kernels::hertz_mindlin::{hertz_mindlin, ContactKinematics, PairParams};

fn spin(us: f64) -> f64 {
    let t = Instant::now();
    let mut y = 1.0f64;
    while t.elapsed().as_secs_f64() * 1e6 < us {
        y = (y * 1.000_000_1 + 0.5).sqrt();
    }
    y
}

fn main() {
    let p = PairParams {
        e_star: 2.747e7,
        c_n: 0.35,
        c_t: 0.35,
        friction: 0.5,
        rolling_friction: 0.0,
        slip_factor: 1.7 / 1.4,
        vdw: None,
    };
    let n = 2000;
    let mut hist: Vec<DVec3> = (0..n).map(|i| DVec3::new(1e-9 * (i % 7) as f64, 2e-9, 0.0)).collect();
    let ks: Vec<ContactKinematics> = (0..n)
        .map(|i| ContactKinematics {
            normal: DVec3::new(0.0, 0.6, 0.8),
            overlap: 1e-6 * (1.0 + (i % 5) as f64),
            r_eff: 5e-4,
            m_eff: 5e-6,
            v_rel: DVec3::new(1e-5, -2e-5, 1e-6),
            omega_rel: DVec3::ZERO,
            i_eff: 1e-12,
            dt: 1e-5,
        })
        .collect();
    let reps = 2000;
    let t = Instant::now();
    let mut acc = DVec3::ZERO;
    for _ in 0..reps {
        for i in 0..n {
            acc += hertz_mindlin(&p, &ks[i], &mut hist[i]).force;
        }
    }
    println!(
        "hertz_mindlin_ns_per_call={:.1} (checksum {:.3e})",
        t.elapsed().as_nanos() as f64 / (reps * n) as f64,
        acc.x
    );

    for seq in [20.0, 150.0, 300.0] {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let reps = 300;
            let t = Instant::now();
            pool.install(|| {
                for _ in 0..reps {
                    spin(seq);
                    let _: Vec<f64> = (0..2).into_par_iter().map(|_| spin(800.0)).collect();
                }
            });
            let ideal = seq + if threads == 1 { 1600.0 } else { 800.0 };
            println!(
                "rayon_wakeup sequential_us={seq} threads={threads} us_per_rep={:.0} ideal_us={ideal:.0}",
                t.elapsed().as_secs_f64() / reps as f64 * 1e6
            );
        }
    }
}
