//! The BVH against brute force on random rays over random triangle soups.

use super::common::{Rng, RNG_SEED};
use ylm_render::bvh::{brute_force_intersect, coherent_order, Bvh, PACKET};

/// `n` random triangles in [0, 1]^3 with edges up to `size`.
fn soup(rng: &mut Rng, n: usize, size: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for f in 0..n {
        let c = [rng.unit(), rng.unit(), rng.unit()];
        for _ in 0..3 {
            pos.push([0, 1, 2].map(|k| c[k] + size * rng.range(-0.5, 0.5)));
        }
        let b = 3 * f as u32;
        tris.push([b, b + 1, b + 2]);
    }
    (pos, tris)
}

fn check(pos: &[[f64; 3]], tris: &[[u32; 3]], rng: &mut Rng, n_rays: usize) -> (usize, usize) {
    let bvh = Bvh::new(pos, tris).unwrap();
    let (mut hits, mut finite) = (0, 0);
    for r in 0..n_rays {
        let o = [rng.range(-0.5, 1.5), rng.range(-0.5, 1.5), rng.range(-0.5, 1.5)];
        let mut d = rng.direction();
        if r % 2 == 1 {
            // Aim at a point near a random triangle, so small soups get hits too.
            let t = tris[(rng.next_u64() % tris.len() as u64) as usize];
            let c = [0, 1, 2].map(|k| t.iter().map(|&i| pos[i as usize][k]).sum::<f64>() / 3.0 + rng.range(-0.05, 0.05));
            d = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
        }
        if r % 10 == 0 {
            d[r / 10 % 3] = 0.0; // axis-parallel components: inf in the slab test
        }
        let t_max = if r % 3 == 0 { rng.range(0.0, 1.0) } else { f64::INFINITY };
        finite += (t_max.is_finite()) as usize;
        let want = brute_force_intersect(pos, tris, o, d, t_max);
        let got = bvh.intersect(o, d, t_max);
        assert_eq!(bvh.occluded(o, d, t_max), want.is_some(), "ray {r}: any-hit disagrees ({want:?})");
        // Same Möller–Trumbore arithmetic on the same edges: the closest hit agrees exactly
        // (on exact ties between copies of one triangle, either copy is right).
        match (got, want) {
            (Some(g), Some(w)) => {
                assert_eq!((g.t, g.u, g.v), (w.t, w.u, w.v), "ray {r}: closest hit disagrees");
                let corners = |t: u32| tris[t as usize].map(|i| pos[i as usize]);
                assert_eq!(corners(g.triangle), corners(w.triangle), "ray {r}: hit triangles {} vs {}", g.triangle, w.triangle);
            }
            (g, w) => assert_eq!(g, w, "ray {r}: closest hit disagrees"),
        }
        hits += want.is_some() as usize;
    }
    (hits, finite)
}

#[test]
fn any_hit_and_closest_hit_agree_with_brute_force_on_a_random_soup() {
    let mut rng = Rng::new(RNG_SEED);
    for (n, size) in [(1, 0.5), (7, 0.5), (300, 0.2), (2000, 0.05)] {
        let (pos, tris) = soup(&mut rng, n, size);
        let (hits, finite) = check(&pos, &tris, &mut rng, 4000);
        assert!(hits > 500 && finite > 1000, "n = {n}: only {hits} hits; the test would prove little");
    }
}

#[test]
fn degenerate_soups_coincident_centroids_and_zero_area_triangles() {
    let mut rng = Rng::new(RNG_SEED ^ 1);
    let (mut pos, mut tris) = soup(&mut rng, 50, 0.3);
    // 500 copies of one triangle (all centroids equal: the median-split path), and
    // zero-area triangles (never hit).
    let base = pos.len() as u32;
    pos.extend([[0.2, 0.2, 0.5], [0.8, 0.3, 0.5], [0.4, 0.9, 0.5], [0.1, 0.1, 0.1], [0.9, 0.9, 0.9]]);
    tris.extend(std::iter::repeat_n([base, base + 1, base + 2], 500));
    tris.extend(std::iter::repeat_n([base + 3, base + 4, base + 3], 20));
    tris.push([base + 3, base + 3, base + 3]);
    check(&pos, &tris, &mut rng, 3000);
    // Bad input is an error, not a panic.
    assert!(Bvh::new(&pos, &[[0, 1, 99_999]]).is_err());
    assert!(Bvh::new(&[[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[[0, 1, 2]]).is_err());
    let empty = Bvh::new(&[], &[]).unwrap();
    assert!(!empty.occluded([0.0; 3], [0.0, 0.0, 1.0], f64::INFINITY));
}

#[test]
fn rays_outside_the_f32_box_test_range_take_the_f64_path_and_agree() {
    // A direction component of 1e-35 (1/d beyond f32), or a whole direction scaled by
    // 1e-31: the traversal falls back to the f64 slab test; answers still match brute force.
    let mut rng = Rng::new(RNG_SEED ^ 2);
    let (pos, tris) = soup(&mut rng, 300, 0.2);
    let bvh = Bvh::new(&pos, &tris).unwrap();
    for r in 0..2000 {
        let t = tris[r % tris.len()];
        let c = [0, 1, 2].map(|k| t.iter().map(|&i| pos[i as usize][k]).sum::<f64>() / 3.0);
        let mut d = rng.direction();
        d[r % 3] = if r % 2 == 0 { 1e-35 } else { -1e-35 };
        let scale = if r % 4 >= 2 { 1e-31 } else { 1.0 };
        let d = d.map(|x| x * scale);
        let o = [0, 1, 2].map(|k| c[k] - 0.7 * d[k]);
        let want = brute_force_intersect(&pos, &tris, o, d, f64::INFINITY);
        assert_eq!(bvh.occluded(o, d, f64::INFINITY), want.is_some(), "ray {r}");
        let got = bvh.intersect(o, d, f64::INFINITY);
        assert_eq!(got.map(|h| (h.t, h.u, h.v)), want.map(|h| (h.t, h.u, h.v)), "ray {r}");
    }
}

/// Packets of rays from one origin against brute force, lane by lane: coherent packets
/// (nearby directions), packets with mixed direction signs per axis, axis-parallel lanes
/// (1/d = ±inf), origins on a box plane (NaN slab distances), inactive lanes with
/// garbage directions, finite t_max, and lanes outside the f32 range (the fallback).
#[test]
fn packets_from_one_origin_agree_with_brute_force_lane_by_lane() {
    let mut rng = Rng::new(RNG_SEED ^ 3);
    let (pos, tris) = soup(&mut rng, 400, 0.15);
    let bvh = Bvh::new(&pos, &tris).unwrap();
    let fib: Vec<[f64; 3]> = ylm_core::grid::fibonacci(256).chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let order = coherent_order(&fib);
    let mut sorted = order.clone();
    sorted.sort();
    assert_eq!(sorted, (0..256).collect::<Vec<u32>>(), "coherent_order is a permutation");
    let (mut lanes, mut hits, mut mixed, mut uniform) = (0, 0, 0, 0);
    for r in 0..600 {
        let mut o = [rng.range(-0.2, 1.2), rng.range(-0.2, 1.2), rng.range(-0.2, 1.2)];
        if r % 7 == 0 {
            // On the plane of a triangle's vertex coordinate: slab planes through the origin.
            let t = tris[r % tris.len()];
            o[r % 3] = pos[t[0] as usize][r % 3];
        }
        let mut dirs = [[0.0; 3]; PACKET];
        if r % 2 == 0 {
            let start = (rng.next_u64() % 32) as usize * PACKET;
            for k in 0..PACKET {
                dirs[k] = fib[order[start + k] as usize];
            }
        } else {
            for d in dirs.iter_mut() {
                *d = rng.direction();
            }
        }
        if r % 5 == 0 {
            dirs[r % PACKET][r % 3] = 0.0;
            dirs[(r + 3) % PACKET][(r + 1) % 3] = -0.0;
        }
        if r % 11 == 0 {
            dirs[(r + 1) % PACKET][r % 3] = 1e-35; // 1/d beyond f32: the one-ray fallback
        }
        let active = if r % 3 == 0 { 0xff } else { (rng.next_u64() & 0xff) as u8 };
        for k in 0..PACKET {
            if active >> k & 1 == 0 && r % 4 == 0 {
                dirs[k] = [f64::NAN, 0.0, 0.0]; // inactive lanes are not read
            }
        }
        let t_max = if r % 4 == 1 { rng.range(0.05, 1.0) } else { f64::INFINITY };
        let signs = |c: usize| (0..PACKET).filter(|&k| active >> k & 1 == 1).map(|k| dirs[k][c].is_sign_negative()).collect::<Vec<_>>();
        let is_mixed = (0..3).any(|c| {
            let s = signs(c);
            s.iter().any(|&x| x) && s.iter().any(|&x| !x)
        });
        mixed += is_mixed as usize;
        // One sign per axis: the planes met first are chosen once for the packet.
        uniform += !is_mixed as usize;
        let got = bvh.occluded_packet(o, &dirs, active, t_max);
        for k in 0..PACKET {
            let want = active >> k & 1 == 1 && brute_force_intersect(&pos, &tris, o, dirs[k], t_max).is_some();
            assert_eq!(got >> k & 1 == 1, want, "packet {r}, lane {k}: any-hit disagrees");
            lanes += (active >> k & 1) as usize;
            hits += want as usize;
        }
    }
    assert!(
        hits > 300 && lanes - hits > 300 && mixed > 100 && uniform > 100,
        "{hits} hits of {lanes} lanes, {mixed} mixed and {uniform} one-sign packets: the test would prove little"
    );
    let empty = Bvh::new(&[], &[]).unwrap();
    assert_eq!(empty.occluded_packet([0.0; 3], &[[0.0, 0.0, 1.0]; PACKET], 0xff, f64::INFINITY), 0);
}
