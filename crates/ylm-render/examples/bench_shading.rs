//! Per-pixel shading benchmark: a 1920×1080 transfer image at l_max = 4 (n = 25, `f32`)
//! shaded under an RGB light, single thread and all threads; median of 15 runs. Then the
//! same for an RGB transfer image (n·3 planes, a coloured albedo), which reads 3× the data.
//!
//! `cargo run --release -p ylm-render --example bench_shading`

use std::time::Instant;
use ylm_core::Threads;
use ylm_render::shading::{self, TransferImage};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let (w, h, n, c) = (1920usize, 1080usize, 25usize, 3usize);
    let mut s = 0x1234_5678u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let light: Vec<f32> = (0..n * c).map(|_| next()).collect();
    let mut out = vec![0.0f32; w * h * c];
    for (kind, tc) in [("transfer (n,)", 1usize), ("RGB transfer (n, 3)", c)] {
        let planes: Vec<f32> = (0..w * h * n * tc).map(|_| next()).collect();
        let img = TransferImage { width: w, height: h, n, channels: tc, planes, coverage: vec![1.0; w * h] };
        for (label, threads) in [("1 thread", Threads::Count(1)), ("all threads", Threads::All)] {
            let mut times = Vec::new();
            for _ in 0..15 {
                let t = Instant::now();
                shading::shade_into(&img, &light, c, &mut out, threads).unwrap();
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let (med, min) = (median(times.clone()), times.iter().cloned().fold(f64::MAX, f64::min));
            println!("shade 1920x1080, l_max 4, RGB light, {kind}, {label}: median {med:.1} ms (min {min:.1})");
        }
    }
}
