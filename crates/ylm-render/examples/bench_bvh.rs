//! BVH ray-casting benchmark: shadow (any-hit) and closest-hit rays from every vertex of a
//! mesh, offset `1e-4 × bbox diagonal` along the angle-weighted normal, in the Fibonacci
//! directions of 128 points (or `$BENCH_BVH_DIRS`) that lie in the normal's upper
//! hemisphere (about 64 per vertex),
//! `t_max = ∞`; single thread; median of 5 runs.
//!
//! The same shadow rays are also cast as packets ([`Bvh::occluded_packet`]): per vertex,
//! the 128 directions in [`coherent_order`], eight at a time, the lanes below the tangent
//! plane inactive.
//!
//! `cargo run --release -p ylm-render --example bench_bvh -- MESH [RAYS.f64]`
//!
//! With a second argument the rays are also written there as raw little-endian `f64`,
//! shape (R, 6) = (origin, direction) per row, so that `bench/bench_bvh_embree.py` can time
//! Embree on exactly the same rays.

use std::time::Instant;
use ylm_render::bvh::{coherent_order, Bvh, PACKET};

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let path = std::env::args().nth(1).expect("usage: bench_bvh MESH");
    let (mesh, _) = ylm_io::mesh::read_mesh(&path).expect("reading the mesh");
    let t = Instant::now();
    let bvh = Bvh::new(&mesh.positions, &mesh.triangles).unwrap();
    let build = t.elapsed().as_secs_f64();
    let (normals, _, _) = mesh.angle_weighted_normals();
    let eps = 1e-4 * mesh.diagonal();
    let n_dirs: usize = std::env::var("BENCH_BVH_DIRS").ok().and_then(|v| v.parse().ok()).unwrap_or(128);
    let dirs: Vec<[f64; 3]> = ylm_core::grid::fibonacci(n_dirs).chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let mut rays: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for (p, n) in mesh.positions.iter().zip(&normals) {
        let o = [0, 1, 2].map(|c| p[c] + eps * n[c]);
        for w in &dirs {
            if n[0] * w[0] + n[1] * w[1] + n[2] * w[2] > 0.0 {
                rays.push((o, *w));
            }
        }
    }
    if let Some(out) = std::env::args().nth(2) {
        let bytes: Vec<u8> = rays.iter().flat_map(|(o, d)| o.iter().chain(d).flat_map(|x| x.to_le_bytes())).collect();
        std::fs::write(&out, bytes).expect("writing the rays");
    }
    println!(
        "{path}: {} triangles, {} nodes, build {:.1} ms, {} rays",
        bvh.n_triangles(),
        bvh.n_nodes(),
        build * 1e3,
        rays.len()
    );
    // `BENCH_BVH_ONLY=packets` times the packets alone.
    let all = std::env::var("BENCH_BVH_ONLY").map_or(true, |v| v != "packets");
    let mut times = Vec::new();
    let mut n_occ = 0;
    for _ in 0..if all { 5 } else { 0 } {
        let t = Instant::now();
        n_occ = rays.iter().filter(|(o, d)| bvh.occluded(*o, *d, f64::INFINITY)).count();
        times.push(t.elapsed().as_secs_f64());
    }
    let occ = rays.len() as f64 / median(times) / 1e6;
    // Packets: per vertex, the directions in coherent order, eight at a time.
    let order = coherent_order(&dirs);
    let origins: Vec<[f64; 3]> =
        mesh.positions.iter().zip(&normals).map(|(p, n)| [0, 1, 2].map(|c| p[c] + eps * n[c])).collect();
    let mut times = Vec::new();
    let (mut n_packet_rays, mut n_packet_occ) = (0usize, 0usize);
    for _ in 0..5 {
        let t = Instant::now();
        (n_packet_rays, n_packet_occ) = (0, 0);
        for (o, n) in origins.iter().zip(&normals) {
            for chunk in order.chunks(PACKET) {
                let mut d = [[0.0; 3]; PACKET];
                let mut active = 0u8;
                for (k, &i) in chunk.iter().enumerate() {
                    let w = dirs[i as usize];
                    d[k] = w;
                    if n[0] * w[0] + n[1] * w[1] + n[2] * w[2] > 0.0 {
                        active |= 1 << k;
                    }
                }
                n_packet_rays += active.count_ones() as usize;
                n_packet_occ += bvh.occluded_packet(*o, &d, active, f64::INFINITY).count_ones() as usize;
            }
        }
        times.push(t.elapsed().as_secs_f64());
    }
    let packet = n_packet_rays as f64 / median(times) / 1e6;
    let mut times = Vec::new();
    let mut t_sum = 0.0;
    let mut n_hit = 0;
    for _ in 0..if all { 5 } else { 0 } {
        let t = Instant::now();
        t_sum = 0.0;
        n_hit = 0;
        for (o, d) in &rays {
            if let Some(h) = bvh.intersect(*o, *d, f64::INFINITY) {
                n_hit += 1;
                t_sum += h.t;
            }
        }
        times.push(t.elapsed().as_secs_f64());
    }
    let hit = rays.len() as f64 / median(times) / 1e6;
    println!("occluded:  {occ:.3} Mrays/s ({n_occ} occluded)");
    println!("packets:   {packet:.3} Mrays/s ({n_packet_occ} occluded of {n_packet_rays})");
    println!("intersect: {hit:.3} Mrays/s ({n_hit} hits, sum t = {t_sum:.9e})");
}
