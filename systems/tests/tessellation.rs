//! The radical tessellation of a bed (the Voronoi cone's faces): exact cells of a lattice, and the
//! tiling and face symmetry of a random polydisperse bed.

use thermobed_systems::glam::DVec3;
use thermobed_systems::heat::tessellation::radical_faces;
use thermobed_systems::walls::Domain;

/// A simple cubic lattice of equal spheres (spacing a, radius r < a/2), periodic in x and y: every
/// interior face is a², the lateral faces of the bottom and top layers a (r + a/2) (their cells
/// reach from the wall at the sphere bottoms to the mid-plane), and the cells tile the box.
#[test]
fn simple_cubic_lattice_faces() {
    let (a, r, n) = (1.0e-3, 0.45e-3, 4usize);
    let layers = 3usize;
    let mut c = Vec::new();
    for k in 0..layers {
        for j in 0..n {
            for i in 0..n {
                c.push(DVec3::new((i as f64 + 0.5) * a, (j as f64 + 0.5) * a, r + k as f64 * a));
            }
        }
    }
    let radii = vec![r; c.len()];
    let lz = 2.0 * r + (layers - 1) as f64 * a;
    let domain = Domain::new(DVec3::new(n as f64 * a, n as f64 * a, lz), [true, true], false, DVec3::ZERO);
    let f = radical_faces(&c, &radii, &domain);
    assert_eq!(f.missing_cells, 0);
    let vol = (n as f64 * a).powi(2) * lz;
    assert!((f.cell_volume - vol).abs() < 1e-9 * vol, "cells {} vs box {vol}", f.cell_volume);
    let idx = |i: usize, j: usize, k: usize| (k * n * n + j * n + i) as u32;
    let mut checked = 0;
    for k in 0..layers {
        for j in 0..n {
            for i in 0..n {
                let here = idx(i, j, k);
                let lateral = if k == 0 || k == layers - 1 { a * (r + 0.5 * a) } else { a * a };
                for (other, want) in [(idx((i + 1) % n, j, k), lateral), (idx(i, (j + 1) % n, k), lateral)] {
                    let got = f.area(here, other);
                    assert!((got - want).abs() < 1e-9 * want, "face {here}-{other}: {got:e}, want {want:e}");
                    checked += 1;
                }
                if k + 1 < layers {
                    let got = f.area(here, idx(i, j, k + 1));
                    assert!((got - a * a).abs() < 1e-9 * a * a, "vertical face: {got:e}");
                    checked += 1;
                }
                // No face to a diagonal neighbour.
                assert_eq!(f.area(here, idx((i + 1) % n, (j + 1) % n, k)), 0.0);
            }
        }
    }
    assert_eq!(f.area.len(), checked, "no other faces");
}

/// A random bed of two sizes (no overlaps), periodic in x only: the cells tile the box and every
/// particle has a plausible number of faces.
#[test]
fn random_polydisperse_bed_tiles_the_box() {
    let mut s: u64 = 99;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let size = DVec3::new(8e-3, 6e-3, 10e-3);
    let (mut c, mut radii) = (Vec::new(), Vec::new());
    'outer: while c.len() < 150 {
        let r = if rnd() < 0.5 { 0.4e-3 } else { 0.6e-3 };
        let p = DVec3::new(rnd() * size.x, r + rnd() * (size.y - 2.0 * r), r + rnd() * (size.z - 2.0 * r));
        for (q, rq) in c.iter().zip(&radii) {
            let mut d: DVec3 = p - *q;
            d.x -= size.x * (d.x / size.x).round();
            if d.length() < r + rq {
                continue 'outer;
            }
        }
        c.push(p);
        radii.push(r);
    }
    let domain = Domain::new(size, [true, false], false, DVec3::ZERO);
    let f = radical_faces(&c, &radii, &domain);
    assert_eq!(f.missing_cells, 0);
    let vol = size.x * size.y * size.z;
    // voro++ tiles this bed to about 1e-5 of its volume (9e-6 here; the lattice above to 1e-9).
    assert!(
        (f.cell_volume - vol).abs() < 3e-5 * vol,
        "cells {:e} vs box {vol:e}, {} missing",
        f.cell_volume,
        f.missing_cells
    );
    let per: f64 = f.area.len() as f64 * 2.0 / c.len() as f64;
    println!("150 spheres of two sizes: {} faces, {per:.1} per particle", f.area.len());
    assert!(per > 8.0 && per < 18.0);
    assert!(f.area.values().all(|a| *a > 0.0 && a.is_finite()));
}

/// A bed large enough to be tessellated by several workers gives the same faces, areas and cell
/// volume to the last bit with one worker and with three (each worker computes one stretch of
/// voro++'s loop in its own container; the stretches are merged in loop order).
#[test]
fn faces_do_not_depend_on_the_number_of_workers() {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    // 8,000 spheres of three sizes on a jittered lattice (overlaps allowed: a radical
    // tessellation takes them), periodic in x and y.
    let (m, a) = (20usize, 1.0e-3);
    let (mut c, mut radii) = (Vec::new(), Vec::new());
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let jitter = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.3 * a;
                c.push(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a + jitter);
                radii.push([0.35e-3, 0.45e-3, 0.5e-3][(rnd() * 3.0) as usize % 3]);
            }
        }
    }
    let domain = Domain::new(DVec3::new(m as f64 * a, m as f64 * a, m as f64 * a), [true, true], false, DVec3::ZERO);
    let with = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| radical_faces(&c, &radii, &domain))
    };
    let one = with(1);
    let three = with(3);
    assert_eq!(one.missing_cells, 0);
    assert!(one.area.len() > 5 * c.len(), "{} faces", one.area.len());
    assert_eq!(one.cell_volume.to_bits(), three.cell_volume.to_bits());
    assert_eq!(one.area.len(), three.area.len());
    for (k, a) in &one.area {
        assert_eq!(a.to_bits(), three.area[k].to_bits(), "face {k:?}");
    }
}
