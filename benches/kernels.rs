//! Micro-benchmarks behind figures quoted in docs/performance.md (a program, not a test):
//! `cargo bench --bench kernels`
//! - the Hertz–Mindlin kernel alone, ns per call, on static-contact inputs, and the same contacts in
//!   the batched kernel (structure of arrays, as the contact force stage runs it), ns per contact;
//! - the narrowphase pair geometry of touching α = 2 prolate spheroids (random orientations,
//!   overlap 1 µm, warm-started from last step's normal moved by ~1e-6 rad and stored in f32), ns
//!   per call (including the per-call shape matrices, which the engine computes once per body);
//! - the cost of waking an idle rayon worker: two parallel tasks of 800 µs after a sequential
//!   section of S µs, with 1 and 2 threads (ideal: S + 1600 and S + 800 µs).

use std::time::Instant;

use rayon::prelude::*;
use thermobed::systems::glam::DQuat;
use thermobed::systems::glam::DVec3;
use thermobed::systems::kernels::hertz_mindlin::{hertz_mindlin, ContactKinematics, PairParams};
use thermobed::systems::kernels::hertz_mindlin_batch::{PairBatch, BATCH};
use thermobed::systems::narrowphase::pair_geometry;
use thermobed::systems::shape::Shape;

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
        sqrt_slip_factor: (1.7f64 / 1.4).sqrt(),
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

    // The same contacts in batches of BATCH lanes (structure of arrays), as the contact force stage
    // runs them: the bits of each result are those of the scalar kernel.
    let mut batches: Vec<PairBatch> = Vec::new();
    for (i, k) in ks.iter().enumerate() {
        if i % BATCH == 0 {
            batches.push(PairBatch::default());
        }
        let (b, l) = (batches.last_mut().unwrap(), i % BATCH);
        // The scalar loop's starting history; relative velocity all in v_j (no spin).
        let h = DVec3::new(1e-9 * (i % 7) as f64, 2e-9, 0.0);
        for a in 0..3 {
            b.n[a][l] = k.normal[a];
            b.v_j[a][l] = k.v_rel[a];
            b.history[a][l] = h[a];
        }
        b.gap[l] = -k.overlap;
        b.r_eff[l] = k.r_eff;
        b.inv_m[l] = 1.0 / k.m_eff;
        b.set_params(l, &p);
    }
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..reps {
        for b in batches.iter_mut() {
            b.run(1e-5);
            b.history = b.history_out; // carried to the next step, as the contact force stage does
            acc += b.force[0][0];
        }
    }
    println!(
        "hertz_mindlin_batch_ns_per_contact={:.1} (batches of {BATCH}; checksum {acc:.3e})",
        t.elapsed().as_nanos() as f64 / (reps * batches.len() * BATCH) as f64
    );

    // Touching spheroid pairs as in a settled bed.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        (seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let shape = Shape::Ellipsoid { semi_axes: DVec3::new(1.587e-3, 0.794e-3, 0.794e-3) };
    let mut pairs = Vec::new();
    while pairs.len() < 2000 {
        let mut quat = || DQuat::from_axis_angle(DVec3::new(rnd(), rnd(), rnd()).normalize(), 3.0 * rnd());
        let (qi, qj) = (quat(), quat());
        let u = DVec3::new(rnd(), rnd(), rnd()).normalize();
        let mut d = 2.4e-3 * u;
        let mut g = None;
        for _ in 0..6 {
            g = pair_geometry(&shape, &shape, qi, qj, d, None, 1.0, 10.0);
            d += (-1e-6 - g.unwrap().gap) * u;
        }
        let g = g.unwrap();
        if (g.gap + 1e-6).abs() > 1e-9 {
            continue;
        }
        let nw = (g.normal + 1e-6 * DVec3::new(rnd(), rnd(), rnd())).normalize();
        let w = if std::env::var_os("F64").is_some() {
            nw
        } else {
            DVec3::new(nw.x as f32 as f64, nw.y as f32 as f64, nw.z as f32 as f64).normalize()
        };
        pairs.push((qi, qj, d + 1e-9 * DVec3::new(rnd(), rnd(), rnd()), w));
    }
    let mut best = f64::INFINITY;
    let mut sum = 0.0;
    for _ in 0..30 {
        let t = Instant::now();
        for (qi, qj, d, w) in &pairs {
            sum += pair_geometry(&shape, &shape, *qi, *qj, *d, Some(*w), 0.0, 10.0).map_or(0.0, |g| g.gap);
        }
        best = best.min(t.elapsed().as_nanos() as f64 / pairs.len() as f64);
    }
    println!("ellipsoid_pair_ns_per_call={best:.1} (best of 30 passes over 2,000 touching pairs; checksum {sum:.6e})");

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
