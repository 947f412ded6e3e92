//! Timing of the ring-grid transforms (development aid; the side-by-side benchmark is
//! bench/bench_sht.py). `LS=256,1024 cargo run --release -p ylm-core --example sht_timing`
//! prints the median of 5 runs per l_max on the Gauss–Legendre grid (l_max+1) × (2 l_max+2),
//! 1 thread, one channel, and the relative round-trip error. `GRID=dh` times the
//! Driscoll–Healy grid (2 l_max + 2) × (2 l_max + 2) instead; `MIN=1` prints the fastest run
//! instead of the median.
use std::time::Instant;
use ylm_core::grid::{GridKind, RingGrid};
use ylm_core::parallel::Threads;
use ylm_core::sht::ShtPlan;

/// The median, or with `MIN=1` the fastest run (on a shared, noisy host the least disturbed).
fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if std::env::var("MIN").as_deref() == Ok("1") {
        return t[0];
    }
    t[t.len() / 2]
}

fn main() {
    let ls: Vec<usize> = std::env::var("LS")
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![64, 256, 1024]);
    // OP=synthesis or OP=analysis times only that one (for profiling)
    let op = std::env::var("OP").unwrap_or_default();
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    for l_max in ls {
        let grid = if std::env::var("GRID").as_deref() == Ok("dh") {
            RingGrid::equiangular(GridKind::DriscollHealy, 2 * l_max + 2, 2 * l_max + 2).unwrap()
        } else {
            RingGrid::gauss_legendre(l_max + 1, 2 * l_max + 2).unwrap()
        };
        let t = Instant::now();
        let plan = ShtPlan::new(grid, l_max, true).unwrap();
        let t_plan = t.elapsed().as_secs_f64() * 1e3;
        let n = plan.n_coeffs();
        let mut s = 1u64;
        let coeffs: Vec<f64> = (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mut samples = vec![0.0; plan.grid().n_samples()];
        let mut back = vec![0.0; n];
        let (mut ts, mut ta) = (Vec::new(), Vec::new());
        if op == "analysis" {
            plan.synthesis(&coeffs, &mut samples, 1, Threads::Count(1))
                .unwrap();
        }
        for _ in 0..reps {
            let t = Instant::now();
            if op != "analysis" {
                plan.synthesis(&coeffs, &mut samples, 1, Threads::Count(1))
                    .unwrap();
            }
            ts.push(t.elapsed().as_secs_f64() * 1e3);
            if op == "synthesis" {
                continue;
            }
            let t = Instant::now();
            plan.analysis(&samples, &mut back, 1, Threads::Count(1))
                .unwrap();
            ta.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let err = coeffs
            .iter()
            .zip(&back)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
            / coeffs.iter().map(|a| a * a).sum::<f64>().sqrt();
        if ta.is_empty() {
            ta.push(0.0);
        }
        println!(
            "l_max {l_max:5}: synthesis {:9.3} ms  analysis {:9.3} ms  round trip {err:.2e}  plan {t_plan:.3} ms",
            median(ts),
            median(ta)
        );
    }
}
