//! Conductance network and steady-state solver (PHYSICS.md §4): exact series/parallel solutions, dense
//! elimination, radiation against bisection roots, explicit integration, error cases, and a benchmark.

#![allow(clippy::needless_range_loop)]

use std::time::Instant;
use thermobed_systems::heat::network::*;

/// SplitMix64: a small deterministic generator for the tests.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn f(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn opts(pre: Preconditioner) -> SolverOptions {
    SolverOptions { preconditioner: pre, ..Default::default() }
}

const BOTH: [Preconditioner; 2] = [Preconditioner::Jacobi, Preconditioner::Ic0];

/// Dense reference: assemble the free-node system independently and solve it by Gaussian elimination with
/// partial pivoting.
fn dense_solve(n: usize, sets: &[LinkSet], fixed: &[Option<f64>], source: Option<&[f64]>) -> Vec<f64> {
    let free: Vec<usize> = (0..n).filter(|&k| fixed[k].is_none()).collect();
    let mut idx = vec![usize::MAX; n];
    for (f, &k) in free.iter().enumerate() {
        idx[k] = f;
    }
    let m = free.len();
    let mut a = vec![vec![0.0; m]; m];
    let mut b: Vec<f64> = free.iter().map(|&k| source.map_or(0.0, |q| q[k])).collect();
    for s in sets {
        for k in 0..s.len() {
            let (i, j, g) = (s.i[k] as usize, s.j[k] as usize, s.g[k]);
            for (x, y) in [(i, j), (j, i)] {
                if idx[x] != usize::MAX {
                    a[idx[x]][idx[x]] += g;
                    if idx[y] != usize::MAX {
                        a[idx[x]][idx[y]] -= g;
                    } else {
                        b[idx[x]] += g * fixed[y].unwrap();
                    }
                }
            }
        }
    }
    for c in 0..m {
        let piv = (c..m).max_by(|&p, &q| a[p][c].abs().partial_cmp(&a[q][c].abs()).unwrap()).unwrap();
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..m {
            let f = a[r][c] / a[c][c];
            if f != 0.0 {
                for k in c..m {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
    }
    let mut x = vec![0.0; m];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    let mut t: Vec<f64> = fixed.iter().map(|f| f.unwrap_or(0.0)).collect();
    for (f, &k) in free.iter().enumerate() {
        t[k] = x[f];
    }
    t
}

fn max_rel(a: &[f64], b: &[f64], scale: f64) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() / scale).fold(0.0, f64::max)
}

#[test]
fn chain_matches_series_solution() {
    let mut rng = Rng(1);
    // (n, decades of conductance, preconditioners). The node numbering is shuffled, so IC(0) is not the
    // exact factor. A 200-node chain spanning ±2 decades (condition number ~1e8) reaches only 4e-11
    // (IC(0)) to 3e-11 (Jacobi) at a 1e-14 residual, hence the narrower ranges of the long chains.
    let cases: [(usize, f64, &[Preconditioner]); 5] =
        [(2, 2.0, &BOTH), (3, 2.0, &BOTH), (10, 2.0, &BOTH), (60, 1.0, &BOTH), (100, 0.5, &BOTH)];
    for (n, decades, pres) in cases {
        // Nodes placed along the chain in a shuffled numbering; each conductance split into two links in
        // two sets listed in reverse order, so repeats and ordering are exercised.
        let mut perm: Vec<usize> = (0..n).collect();
        for k in (1..n).rev() {
            perm.swap(k, rng.below(k + 1));
        }
        let g: Vec<f64> = (0..n - 1).map(|_| 10f64.powf(rng.range(-decades, decades))).collect();
        let mut a = LinkSet::new("a");
        let mut b = LinkSet::new("b");
        for k in (0..n - 1).rev() {
            let s = rng.range(0.1, 0.9);
            a.push(perm[k], perm[k + 1], s * g[k]);
            b.push(perm[k + 1], perm[k], (1.0 - s) * g[k]);
        }
        let (t0, t1) = (400.0, 300.0);
        let mut fixed = vec![None; n];
        fixed[perm[0]] = Some(t0);
        fixed[perm[n - 1]] = Some(t1);
        let sets = [a, b];
        let p = SteadyProblem { n, linear: &sets, radiation: None, fixed: &fixed, source: None };
        let rsum: f64 = g.iter().map(|x| 1.0 / x).sum();
        let q = (t0 - t1) / rsum;
        let mut exact = vec![0.0; n];
        let mut acc = 0.0;
        for k in 0..n {
            exact[perm[k]] = t0 - q * acc;
            if k + 1 < n {
                acc += 1.0 / g[k];
            }
        }
        for &pre in pres {
            // The solution error is up to the condition number times the residual: ask for 1e-14.
            let s = solve_steady(&p, &SolverOptions { tolerance: 1e-14, ..opts(pre) }).unwrap();
            let err = max_rel(&s.temperature, &exact, t0 - t1);
            println!("chain n {n}, 1e±{decades} {pre:?}: {} iterations, error {err:.1e}", s.iterations);
            assert!(err < 1e-12, "n {n} {pre:?}: error {err:e}");
            let hb = heat_balance(&p, &s.temperature, None).unwrap();
            assert!((hb.out_of_hot - q).abs() < 1e-11 * q, "{} vs {q}", hb.out_of_hot);
            assert!((hb.into_cold - q).abs() < 1e-11 * q);
        }
    }
}

/// A random connected network with a few fixed nodes and sources.
fn random_network(rng: &mut Rng, n: usize, extra: usize) -> (Vec<LinkSet>, Vec<Option<f64>>, Vec<f64>) {
    let mut a = LinkSet::new("tree");
    let mut b = LinkSet::new("extra");
    for k in 1..n {
        a.push(k, rng.below(k), 10f64.powf(rng.range(-1.0, 1.0)));
    }
    for _ in 0..extra {
        let (i, j) = (rng.below(n), rng.below(n));
        if i != j {
            b.push(i, j, 10f64.powf(rng.range(-3.0, 1.0)));
        }
    }
    let mut fixed = vec![None; n];
    for _ in 0..1 + n / 10 {
        fixed[rng.below(n)] = Some(rng.range(250.0, 500.0));
    }
    let source: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    (vec![a, b], fixed, source)
}

#[test]
fn random_networks_match_dense_elimination() {
    let mut rng = Rng(2);
    for case in 0..40 {
        let n = 5 + rng.below(60);
        let (sets, fixed, source) = random_network(&mut rng, n, 2 * n);
        let src = if case % 2 == 0 { Some(&source[..]) } else { None };
        let p = SteadyProblem { n, linear: &sets, radiation: None, fixed: &fixed, source: src };
        let reference = dense_solve(n, &sets, &fixed, src);
        let scale = reference.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for pre in BOTH {
            let s = solve_steady(&p, &opts(pre)).unwrap();
            let err = max_rel(&s.temperature, &reference, scale);
            assert!(err < 1e-10, "case {case} n {n} {pre:?}: {err:e}");
            assert!(s.residual <= 1e-12);
            let hb = heat_balance(&p, &s.temperature, None).unwrap();
            let gmax = sets.iter().flat_map(|f| f.g.iter()).fold(0.0f64, |a, &b| a.max(b));
            let gross = gmax * scale;
            assert!(hb.max_free_imbalance < 1e-10 * gross, "{} vs {gross}", hb.max_free_imbalance);
        }
    }
}

/// Simple-cubic lattice `n × n × m`, laterally periodic, layer 0 hot and layer m−1 cold.
struct Lattice {
    n: usize,
    m: usize,
    vertical: LinkSet,
    lateral: LinkSet,
    fixed: Vec<Option<f64>>,
}

fn node(n: usize, x: usize, y: usize, z: usize) -> usize {
    x + n * (y + n * z)
}

fn lattice(n: usize, m: usize, g: f64, th: f64, tc: f64) -> Lattice {
    let mut vertical = LinkSet::new("vertical");
    let mut lateral = LinkSet::new("lateral");
    for z in 0..m {
        for y in 0..n {
            for x in 0..n {
                let a = node(n, x, y, z);
                if n > 1 {
                    lateral.push(a, node(n, (x + 1) % n, y, z), g);
                    lateral.push(a, node(n, x, (y + 1) % n, z), g);
                }
                if z + 1 < m {
                    vertical.push(a, node(n, x, y, z + 1), g);
                }
            }
        }
    }
    let fixed = (0..n * n * m)
        .map(|k| match k / (n * n) {
            0 => Some(th),
            z if z == m - 1 => Some(tc),
            _ => None,
        })
        .collect();
    Lattice { n, m, vertical, lateral, fixed }
}

#[test]
fn cubic_lattice_heat_flow_is_exact() {
    for &(n, m) in &[(3usize, 3usize), (5, 8), (12, 20)] {
        let g = 2.5e-3;
        let (th, tc) = (350.0, 300.0);
        let l = lattice(n, m, g, th, tc);
        let sets = [l.vertical.clone(), l.lateral.clone()];
        let p = SteadyProblem { n: n * n * m, linear: &sets, radiation: None, fixed: &l.fixed, source: None };
        let exact = (n * n) as f64 * g * (th - tc) / (m - 1) as f64;
        for pre in BOTH {
            let s = solve_steady(&p, &opts(pre)).unwrap();
            let hb = heat_balance(&p, &s.temperature, None).unwrap();
            for q in [hb.out_of_hot, hb.into_cold, hb.sets[0].out_of_hot] {
                assert!(((q - exact) / exact).abs() < 1e-9, "{n}x{n}x{m} {pre:?}: {q} vs {exact}");
            }
            assert!(hb.sets[1].out_of_hot.abs() < 1e-9 * exact, "lateral links carry no heat out");
            // Linear profile.
            for z in 0..m {
                let t = s.temperature[node(n, 1 % n, 0, z)];
                let e = th - (th - tc) * z as f64 / (m - 1) as f64;
                assert!((t - e).abs() < 1e-9 * (th - tc));
            }
        }
        let _ = (l.n, l.m);
    }
}

#[test]
fn cubic_lattice_with_defects_matches_dense() {
    let mut rng = Rng(3);
    let (n, m) = (5, 7);
    let l = lattice(n, m, 1.0, 500.0, 300.0);
    let mut vertical = l.vertical.clone();
    let mut lateral = l.lateral.clone();
    for k in 0..vertical.len() {
        match rng.below(5) {
            0 => vertical.g[k] = 0.0,
            1 => vertical.g[k] *= 1e3,
            _ => vertical.g[k] *= rng.range(0.1, 10.0),
        }
    }
    for k in 0..lateral.len() {
        if rng.below(3) == 0 {
            lateral.g[k] = 0.0;
        } else {
            lateral.g[k] *= rng.range(0.01, 100.0);
        }
    }
    let sets = [vertical, lateral];
    let nn = n * n * m;
    let reference = dense_solve(nn, &sets, &l.fixed, None);
    let p = SteadyProblem { n: nn, linear: &sets, radiation: None, fixed: &l.fixed, source: None };
    let hb_ref = heat_balance(&p, &reference, None).unwrap();
    for pre in BOTH {
        let s = solve_steady(&p, &opts(pre)).unwrap();
        assert!(max_rel(&s.temperature, &reference, 200.0) < 1e-10);
        let hb = heat_balance(&p, &s.temperature, None).unwrap();
        assert!(((hb.out_of_hot - hb_ref.out_of_hot) / hb_ref.out_of_hot).abs() < 1e-9);
        assert!(((hb.out_of_hot - hb.into_cold) / hb.out_of_hot).abs() < 1e-9);
    }
}

/// Random geometric graph: points uniform in a box (laterally periodic), pairs closer than `cut` linked
/// (contact if closer than `d`, gas otherwise), each point also linked to its nearest neighbour; bottom
/// and top layers of thickness `layer` fixed.
struct Bed {
    n: usize,
    sets: Vec<LinkSet>,
    fixed: Vec<Option<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn random_bed(rng: &mut Rng, n: usize, lx: f64, lz: f64, d: f64, cut: f64, contrast: f64, layer: f64) -> Bed {
    let pts: Vec<[f64; 3]> = (0..n).map(|_| [rng.range(0.0, lx), rng.range(0.0, lx), rng.range(0.0, lz)]).collect();
    let mut contact = LinkSet::new("contact");
    let mut gas = LinkSet::new("gas");
    let wrap = |v: f64| v - lx * (v / lx).round();
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        let (x, y, z) = (wrap(a[0] - b[0]), wrap(a[1] - b[1]), a[2] - b[2]);
        (x * x + y * y + z * z).sqrt()
    };
    let mut nearest = vec![(f64::INFINITY, 0usize); n];
    for i in 0..n {
        for j in i + 1..n {
            let r = dist(&pts[i], &pts[j]);
            if r < nearest[i].0 {
                nearest[i] = (r, j);
            }
            if r < nearest[j].0 {
                nearest[j] = (r, i);
            }
            if r < cut {
                if r < d {
                    contact.push(i, j, contrast * rng.range(0.5, 1.5));
                } else {
                    gas.push(i, j, 1.0 / (r - d + 0.05));
                }
            }
        }
    }
    for (i, &(r, j)) in nearest.iter().enumerate() {
        if r >= cut {
            gas.push(i, j, 1.0 / (r - d).max(0.0) + 0.05);
        }
    }
    let fixed = pts
        .iter()
        .map(|p| {
            if p[2] < layer {
                Some(1000.0)
            } else if p[2] > lz - layer {
                Some(300.0)
            } else {
                None
            }
        })
        .collect();
    Bed { n, sets: vec![contact, gas], fixed }
}

#[test]
fn ill_conditioned_networks_converge_and_balance() {
    for &contrast in &[1e4, 1e6] {
        let mut rng = Rng(4);
        let bed = random_bed(&mut rng, 1500, 20.0, 30.0, 2.5, 3.0, contrast, 5.0);
        let p = SteadyProblem { n: bed.n, linear: &bed.sets, radiation: None, fixed: &bed.fixed, source: None };
        let mut sols = Vec::new();
        for pre in BOTH {
            let s = solve_steady(&p, &opts(pre)).unwrap();
            let hb = heat_balance(&p, &s.temperature, None).unwrap();
            let rel = (hb.out_of_hot - hb.into_cold).abs() / hb.out_of_hot;
            println!(
                "contrast {contrast:e} {}: {} iterations, residual {:.2e}, Q_hot {:.6e}, Q_cold {:.6e}, rel {rel:.1e}",
                s.method, s.iterations, s.residual, hb.out_of_hot, hb.into_cold
            );
            assert!(rel < 1e-9, "{rel:e}");
            assert!(s.temperature.iter().all(|t| (300.0 - 1e-6..=1000.0 + 1e-6).contains(t)), "maximum principle");
            sols.push(s.temperature);
        }
        assert!(max_rel(&sols[0], &sols[1], 700.0) < 1e-8);
    }
}

const SIGMA: f64 = 5.670374419e-8;

/// Root of a decreasing function on [a, b] by bisection.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    assert!(f(a) > 0.0 && f(b) < 0.0);
    for _ in 0..200 {
        let c = 0.5 * (a + b);
        if c == a || c == b {
            break;
        }
        if f(c) > 0.0 {
            a = c;
        } else {
            b = c;
        }
    }
    0.5 * (a + b)
}

#[test]
fn radiation_two_node_and_chain_match_bisection() {
    let (th, tc) = (1500.0, 300.0);
    // hot –(rad w1 + lin g1)– a –(rad w2 + lin g2)– cold.
    let w1 = SIGMA * 1e-4;
    let w2 = SIGMA * 3e-4;
    let (g1, g2) = (2e-3, 5e-4);
    let mut lin = LinkSet::new("gas");
    lin.push(0, 1, g1);
    lin.push(1, 2, g2);
    let mut rad = LinkSet::new("radiation");
    rad.push(1, 0, w1);
    rad.push(2, 1, w2);
    let fixed = [Some(th), None, Some(tc)];
    let sets = [lin];
    let p = SteadyProblem { n: 3, linear: &sets, radiation: Some(&rad), fixed: &fixed, source: None };
    let bal = |t: f64| w1 * (th.powi(4) - t.powi(4)) + g1 * (th - t) + w2 * (tc.powi(4) - t.powi(4)) + g2 * (tc - t);
    let root = bisect(bal, tc, th);
    for pre in BOTH {
        let s = solve_steady(&p, &opts(pre)).unwrap();
        println!(
            "one free node {}: outer {}, inner {}, residual {:.1e}",
            s.method, s.outer_iterations, s.iterations, s.residual
        );
        assert!((s.temperature[1] - root).abs() < 1e-9 * th, "{} vs {root}", s.temperature[1]);
        assert!(s.outer_iterations <= 8, "{}", s.outer_iterations);
        let hb = heat_balance(&p, &s.temperature, None).unwrap();
        assert!(((hb.out_of_hot - hb.into_cold) / hb.out_of_hot).abs() < 1e-10);
    }

    // Two free nodes, radiation only between them and to the walls: hot – a – b – cold.
    let w = [SIGMA * 2e-4, SIGMA * 5e-5, SIGMA * 1e-4];
    let g = [1e-4, 3e-4, 2e-4];
    let mut lin = LinkSet::new("gas");
    let mut rad = LinkSet::new("radiation");
    for k in 0..3 {
        lin.push(k, k + 1, g[k]);
        rad.push(k, k + 1, w[k]);
    }
    let fixed = [Some(th), None, None, Some(tc)];
    let sets = [lin];
    let p = SteadyProblem { n: 4, linear: &sets, radiation: Some(&rad), fixed: &fixed, source: None };
    let q = |k: usize, a: f64, b: f64| w[k] * (a.powi(4) - b.powi(4)) + g[k] * (a - b);
    // For a given T_a, T_b balances q1(a, b) = q2(b, cold); then T_a balances q0(hot, a) = q1(a, T_b(a)).
    let tb_of = |ta: f64| bisect(|tb| q(1, ta, tb) - q(2, tb, tc), tc, ta);
    let ta = bisect(|ta| q(0, th, ta) - q(1, ta, tb_of(ta)), tc + 1e-9, th);
    let tb = tb_of(ta);
    for pre in BOTH {
        let s = solve_steady(&p, &opts(pre)).unwrap();
        println!(
            "two free nodes {}: outer {}, inner {}, residual {:.1e}",
            s.method, s.outer_iterations, s.iterations, s.residual
        );
        assert!((s.temperature[1] - ta).abs() < 1e-8 * th && (s.temperature[2] - tb).abs() < 1e-8 * th);
        assert!(s.outer_iterations <= 8);
    }
}

#[test]
fn radiation_lattice_matches_layer_bisection() {
    // 4×4×3 lattice: one free layer, every node at the same temperature by symmetry.
    let (th, tc) = (1500.0, 300.0);
    let (n, m) = (4, 3);
    let gl = 1e-3;
    let wv = SIGMA * 2e-5;
    let l = lattice(n, m, gl, th, tc);
    let mut rad = LinkSet::new("radiation");
    for set in [&l.vertical, &l.lateral] {
        for k in 0..set.len() {
            rad.push(set.i[k] as usize, set.j[k] as usize, wv);
        }
    }
    let sets = [l.vertical.clone(), l.lateral.clone()];
    let nn = n * n * m;
    let p = SteadyProblem { n: nn, linear: &sets, radiation: Some(&rad), fixed: &l.fixed, source: None };
    let root = bisect(|t| wv * (th.powi(4) + tc.powi(4) - 2.0 * t.powi(4)) + gl * (th + tc - 2.0 * t), tc, th);
    let s = solve_steady(&p, &SolverOptions::default()).unwrap();
    println!(
        "lattice 4x4x3 {}: outer {}, inner {}, residual {:.1e}",
        s.method, s.outer_iterations, s.iterations, s.residual
    );
    for k in n * n..2 * n * n {
        assert!((s.temperature[k] - root).abs() < 1e-9 * th);
    }
    assert!(s.outer_iterations <= 8);

    // 3×3×10 lattice, radiation dominant (4wT³ ≈ 20–800 × g): by symmetry every column is the same chain
    // and lateral links carry nothing; reference profile by shooting: bisection on T(z=1) with each next
    // layer's temperature from the constant column flux (bisection again), until the cold end matches.
    let (n, m) = (3, 10);
    let (w, g) = (SIGMA * 1e-4, 1e-5);
    let flux = |a: f64, b: f64| w * (a.powi(4) - b.powi(4)) + g * (a - b);
    let profile = |t1: f64| -> Option<Vec<f64>> {
        let q = flux(th, t1);
        let mut t = vec![th, t1];
        for _ in 2..m {
            let a = *t.last().unwrap();
            if flux(a, 0.0) <= q {
                return None;
            }
            t.push(bisect(|b| flux(a, b) - q, 0.0, a));
        }
        Some(t)
    };
    let end = |t1: f64| profile(t1).map_or(1e9, |t| tc - t[m - 1]);
    let reference = profile(bisect(end, tc + 1e-9, th - 1e-9)).unwrap();
    let l = lattice(n, m, g, th, tc);
    let mut rad = LinkSet::new("radiation");
    for set in [&l.vertical, &l.lateral] {
        for k in 0..set.len() {
            rad.push(set.i[k] as usize, set.j[k] as usize, w);
        }
    }
    let sets = [l.vertical.clone(), l.lateral.clone()];
    let nn = n * n * m;
    let p = SteadyProblem { n: nn, linear: &sets, radiation: Some(&rad), fixed: &l.fixed, source: None };
    // A poor initial guess (everything at 1 K) must not produce non-positive temperatures.
    for initial in [None, Some(vec![1.0; nn])] {
        let o = SolverOptions { initial, ..Default::default() };
        let s = solve_steady(&p, &o).unwrap();
        println!(
            "lattice 3x3x10 {}: outer {}, fallback {}, inner {}, residual {:.1e}",
            s.method, s.outer_iterations, s.fallback_steps, s.iterations, s.residual
        );
        assert!(s.temperature.iter().all(|&t| t > 0.0 && t <= th + 1e-9));
        let hb = heat_balance(&p, &s.temperature, None).unwrap();
        assert!(((hb.out_of_hot - hb.into_cold) / hb.out_of_hot).abs() < 1e-9);
        for z in 0..m {
            for k in 0..n * n {
                let t = s.temperature[k + n * n * z];
                assert!((t - reference[z]).abs() < 1e-9 * th, "layer {z}: {t} vs {}", reference[z]);
            }
        }
    }
}

#[test]
fn explicit_integration_reaches_the_steady_state() {
    let mut rng = Rng(5);
    let n = 12;
    let mut lin = LinkSet::new("lin");
    let mut rad = LinkSet::new("rad");
    for k in 1..n {
        lin.push(k, k - 1, rng.range(0.5, 2.0));
        rad.push(k, rng.below(k), SIGMA * rng.range(1.0, 3.0));
    }
    for _ in 0..n {
        let (i, j) = (rng.below(n), rng.below(n));
        if i != j {
            lin.push(i, j, rng.range(0.1, 1.0));
        }
    }
    let mut fixed = vec![None; n];
    fixed[0] = Some(1500.0);
    fixed[n - 1] = Some(300.0);
    let source: Vec<f64> = (0..n).map(|_| rng.range(0.0, 50.0)).collect();
    let capacity: Vec<f64> = (0..n).map(|_| rng.range(0.5, 2.0)).collect();
    let sets = [lin];
    for with_rad in [false, true] {
        let p = SteadyProblem {
            n,
            linear: &sets,
            radiation: if with_rad { Some(&rad) } else { None },
            fixed: &fixed,
            source: Some(&source),
        };
        let steady = solve_steady(&p, &SolverOptions::default()).unwrap();
        let ex = ExplicitIntegrator::new(&p, &capacity).unwrap();
        let mut t = vec![800.0; n];
        let dt = 0.9 * ex.stable_time_step(&[1600.0]);
        let mut steps = 0;
        let mut err = f64::INFINITY;
        while steps < 2_000_000 && err > 1e-7 {
            ex.run(&mut t, dt, 1000);
            steps += 1000;
            err = max_rel(&t, &steady.temperature, 1200.0);
        }
        println!("explicit (radiation {with_rad}): {steps} steps of {dt:.3e} s, max rel diff {err:.1e}");
        assert!(err < 1e-6, "{err:e}");
        assert!(t.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn singular_and_invalid_networks_are_errors() {
    // Nodes 0–1–2 anchored by 0; 3–4 and 5 are free and isolated from any fixed node.
    let mut s = LinkSet::new("lin");
    s.push(0, 1, 1.0);
    s.push(1, 2, 1.0);
    s.push(3, 4, 1.0);
    s.push(2, 5, 0.0); // zero coefficient does not connect
    let fixed = [Some(300.0), None, None, None, None, None];
    let sets = [s];
    let p = SteadyProblem { n: 6, linear: &sets, radiation: None, fixed: &fixed, source: None };
    let e = solve_steady(&p, &SolverOptions::default()).unwrap_err();
    assert_eq!(e, SolveError::Singular { nodes: 3, components: 2, first: 3 });
    println!("{e}");
    assert!(e.to_string().contains("3 free node"));

    let mut bad = sets[0].clone();
    bad.push(2, 2, 1.0);
    let sets2 = [bad];
    let p = SteadyProblem { n: 6, linear: &sets2, radiation: None, fixed: &fixed, source: None };
    assert!(matches!(solve_steady(&p, &SolverOptions::default()), Err(SolveError::InvalidLink { index: 4, .. })));
    let mut bad = sets[0].clone();
    bad.push(1, 6, 1.0);
    let sets3 = [bad];
    let p = SteadyProblem { n: 6, linear: &sets3, radiation: None, fixed: &fixed, source: None };
    assert!(matches!(solve_steady(&p, &SolverOptions::default()), Err(SolveError::InvalidLink { .. })));
    let mut bad = sets[0].clone();
    bad.g[0] = -1.0;
    let sets4 = [bad];
    let p = SteadyProblem { n: 6, linear: &sets4, radiation: None, fixed: &fixed, source: None };
    assert!(matches!(solve_steady(&p, &SolverOptions::default()), Err(SolveError::InvalidLink { .. })));

    // No fixed node at all.
    let fixed = [None; 6];
    let p = SteadyProblem { n: 6, linear: &sets, radiation: None, fixed: &fixed, source: None };
    assert!(matches!(solve_steady(&p, &SolverOptions::default()), Err(SolveError::Singular { nodes: 6, .. })));

    // Too few iterations: an error with the residual reached, not NaN.
    let l = lattice(6, 12, 1.0, 400.0, 300.0);
    let sets = [l.vertical, l.lateral];
    let p = SteadyProblem { n: 6 * 6 * 12, linear: &sets, radiation: None, fixed: &l.fixed, source: None };
    let o = SolverOptions { max_iterations: 2, preconditioner: Preconditioner::Jacobi, ..Default::default() };
    match solve_steady(&p, &o) {
        Err(SolveError::NotConverged { residual, .. }) => assert!(residual.is_finite() && residual > 1e-12),
        other => panic!("{other:?}"),
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let mut rng = Rng(6);
    let bed = random_bed(&mut rng, 800, 15.0, 25.0, 2.5, 3.0, 1e4, 5.0);
    let p = SteadyProblem { n: bed.n, linear: &bed.sets, radiation: None, fixed: &bed.fixed, source: None };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_steady(&p, &SolverOptions::default()).unwrap().temperature)
    };
    assert_eq!(run(1), run(2));
    // Large enough (≥ 65,536 free rows) for the parallel matrix–vector product and dot products.
    let l = lattice(40, 43, 1.0, 400.0, 300.0);
    let sets = [l.vertical, l.lateral];
    let p = SteadyProblem { n: 40 * 40 * 43, linear: &sets, radiation: None, fixed: &l.fixed, source: None };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let o = SolverOptions { preconditioner: Preconditioner::Jacobi, ..Default::default() };
        pool.install(|| solve_steady(&p, &o).unwrap().temperature)
    };
    assert_eq!(run(1), run(2));
}

/// A network of at least 65,536 free nodes is renumbered as two halves and the nodes joining
/// them, and IC(0)'s triangular solves run the halves side by side: the same temperatures with
/// one thread and with two, and on a uniform lattice the exact linear profile.
#[test]
fn a_large_network_solved_in_two_halves() {
    let (n, m) = (40, 43);
    let l = lattice(n, m, 1.0, 400.0, 300.0);
    let sets = [l.vertical, l.lateral];
    let free = l.fixed.iter().filter(|f| f.is_none()).count();
    assert!(free >= 65_536, "{free} free nodes: too few for the split");
    let p = SteadyProblem { n: n * n * m, linear: &sets, radiation: None, fixed: &l.fixed, source: None };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_steady(&p, &SolverOptions::default()).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.method, "pcg-ic0");
    assert_eq!(one.temperature, two.temperature);
    let worst = (0..n * n * m)
        .map(|k| {
            let z = (k / (n * n)) as f64;
            (one.temperature[k] - (400.0 - 100.0 * z / (m - 1) as f64)).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "largest departure from the linear profile {worst:e} K");
    println!("{} iterations, largest departure from the linear profile {worst:.2e} K", one.iterations);
}

#[test]
#[ignore]
fn bench_solver() {
    let mut rng = Rng(7);
    let t0 = Instant::now();
    // 6,700 points in a 40×40×60 box (laterally periodic); d = 2.5 (φ ≈ 0.57 for spheres of that size),
    // cut-off 3.0: ~4.8 contact-like and ~3.8 gas-like links per node.
    let d = 2.5;
    let n = 6700;
    let lx = 40.0;
    let lz = 60.0;
    for contrast in [1e4, 1e6] {
        let bed = random_bed(&mut rng, n, lx, lz, d, 3.0, contrast, 2.0 * d);
        let links: usize = bed.sets.iter().map(|s| s.len()).sum();
        let nfixed = bed.fixed.iter().filter(|f| f.is_some()).count();
        println!(
            "bed: {n} nodes, {links} links ({:.2} per node; {} contact, {} gas), {nfixed} fixed, built in {:.0} ms",
            2.0 * links as f64 / n as f64,
            bed.sets[0].len(),
            bed.sets[1].len(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        let p = SteadyProblem { n, linear: &bed.sets, radiation: None, fixed: &bed.fixed, source: None };
        for tol in [1e-10, 1e-12] {
            for pre in BOTH {
                let o = SolverOptions { preconditioner: pre, tolerance: tol, ..Default::default() };
                // Minimum over repetitions (the machine is shared). `max_iterations: 0` times the setup alone:
                // validation, connectivity, assembly and the preconditioner.
                let reps = 10;
                let (mut best, mut setup) = (f64::INFINITY, f64::INFINITY);
                let mut s = None;
                for _ in 0..reps {
                    let t = Instant::now();
                    s = Some(solve_steady(&p, &o).unwrap());
                    best = best.min(t.elapsed().as_secs_f64() * 1e3);
                    let t = Instant::now();
                    let e = solve_steady(&p, &SolverOptions { max_iterations: 0, ..o.clone() });
                    assert!(matches!(e, Err(SolveError::NotConverged { .. })));
                    setup = setup.min(t.elapsed().as_secs_f64() * 1e3);
                }
                let ms = best;
                let s = s.unwrap();
                let hb = heat_balance(&p, &s.temperature, None).unwrap();
                println!(
                    "contrast {contrast:.0e} tol {tol:.0e} {:>10}: {:5} iterations, {ms:7.2} ms (setup {setup:.2} ms), \
                     residual {:.2e}, \
                     Q_hot {:.8e}, (Q_hot - Q_cold)/Q {:.1e}",
                    s.method,
                    s.iterations,
                    s.residual,
                    hb.out_of_hot,
                    (hb.out_of_hot - hb.into_cold) / hb.out_of_hot
                );
            }
        }
        // With radiation between every linked pair (T_hot 1000 K): Newton.
        let mut rad = LinkSet::new("radiation");
        for set in &bed.sets {
            for k in 0..set.len() {
                rad.push(set.i[k] as usize, set.j[k] as usize, 5.67e-8 * 1e-2);
            }
        }
        let p = SteadyProblem { n, linear: &bed.sets, radiation: Some(&rad), fixed: &bed.fixed, source: None };
        for pre in BOTH {
            // Jacobi-preconditioned BiCGStab stagnates at 1e6 contrast (1e5 iterations, ~1 min): cap it.
            let o = SolverOptions { preconditioner: pre, tolerance: 1e-10, max_iterations: 5000, ..Default::default() };
            let t = Instant::now();
            let s = solve_steady(&p, &o).unwrap();
            println!(
                "radiation contrast {contrast:.0e} {}: outer {}, fallback {}, inner {}, {:.1} ms, residual {:.1e}",
                s.method,
                s.outer_iterations,
                s.fallback_steps,
                s.iterations,
                t.elapsed().as_secs_f64() * 1e3,
                s.residual
            );
        }
    }
}
