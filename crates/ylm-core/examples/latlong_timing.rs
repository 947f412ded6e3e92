//! Timing of the pixel-exact lat-long projection (development aid; the side-by-side
//! benchmark is bench/bench_envmap.py). `cargo run --release -p ylm-core --example latlong_timing [W H]`
//! with env `LS` (l_max list, default 0,2,8), `THREADS` (default 1) and `SLEEP_MS` (a pause
//! before each timed call, default 0: shows what an idle machine's wake-up costs).
use std::time::Instant;
use ylm_core::envmap::{latlong::project_latlong, NanPolicy};
use ylm_core::parallel::Threads;

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (w, h) = if args.len() >= 2 { (args[0], args[1]) } else { (2048, 1024) };
    let c = 3;
    let mut s = 1u64;
    let px: Vec<f32> = (0..w * h * c)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        })
        .collect();
    let t = Instant::now();
    let mut acc = 0.0f32;
    for _ in 0..5 {
        let mut a = [0.0f32; 16];
        for ch in px.chunks_exact(16) {
            for k in 0..16 {
                a[k] += ch[k];
            }
        }
        acc += a.iter().sum::<f32>();
    }
    println!("plain pass: {:.2} ms ({acc})", t.elapsed().as_secs_f64() * 1e3 / 5.0);
    let ls: Vec<usize> = std::env::var("LS").map(|v| v.split(',').map(|x| x.parse().unwrap()).collect()).unwrap_or(vec![0, 2, 8]);
    for l_max in ls {
        let mut times = Vec::new();
        let mut first = 0.0;
        let pause = std::time::Duration::from_millis(std::env::var("SLEEP_MS").ok().and_then(|t| t.parse().ok()).unwrap_or(0));
        for _ in 0..9 {
            std::thread::sleep(pause);
            let t = Instant::now();
            let out = project_latlong(&px, w, h, c, l_max, true, NanPolicy::Error, Threads::Count(std::env::var("THREADS").ok().and_then(|t| t.parse().ok()).unwrap_or(1))).unwrap();
            times.push(t.elapsed().as_secs_f64() * 1e3);
            first = out[0];
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!("{w}x{h}x{c} l_max {l_max}: median {:.2} ms  min {:.2} ms  (c00 {first})", times[4], times[0]);
    }
}
