//! BVH ray-casting benchmark: shadow (any-hit) and closest-hit rays from every vertex of a
//! mesh, offset `1e-4 × bbox diagonal` along the angle-weighted normal, in the Fibonacci
//! directions of 128 points that lie in the normal's upper hemisphere (about 64 per vertex),
//! `t_max = ∞`; single thread; median of 5 runs.
//!
//! `cargo run --release -p ylm-render --example bench_bvh -- MESH`

use std::time::Instant;
use ylm_render::bvh::Bvh;

fn median(mut v: Vec<f64>) -> f64 {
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
    let dirs: Vec<[f64; 3]> = ylm_core::grid::fibonacci(128).chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let mut rays: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for (p, n) in mesh.positions.iter().zip(&normals) {
        let o = [0, 1, 2].map(|c| p[c] + eps * n[c]);
        for w in &dirs {
            if n[0] * w[0] + n[1] * w[1] + n[2] * w[2] > 0.0 {
                rays.push((o, *w));
            }
        }
    }
    println!(
        "{path}: {} triangles, {} nodes, build {:.1} ms, {} rays",
        bvh.n_triangles(),
        bvh.n_nodes(),
        build * 1e3,
        rays.len()
    );
    let mut times = Vec::new();
    let mut n_occ = 0;
    for _ in 0..5 {
        let t = Instant::now();
        n_occ = rays.iter().filter(|(o, d)| bvh.occluded(*o, *d, f64::INFINITY)).count();
        times.push(t.elapsed().as_secs_f64());
    }
    let occ = rays.len() as f64 / median(times) / 1e6;
    let mut times = Vec::new();
    let mut t_sum = 0.0;
    let mut n_hit = 0;
    for _ in 0..5 {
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
    println!("intersect: {hit:.3} Mrays/s ({n_hit} hits, sum t = {t_sum:.9e})");
}
