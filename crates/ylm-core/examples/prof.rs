use ylm_core::{ShEval, Threads};
fn main() {
    let l: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(2);
    let n = 200_000;
    let mut xyz = Vec::with_capacity(3 * n);
    let mut s = 1u64;
    for _ in 0..3 * n {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        xyz.push((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
    }
    let plan = ShEval::<f64>::new(l, true, false).unwrap();
    let mut out = vec![0.0; n * plan.n()];
    let t = std::time::Instant::now();
    for _ in 0..10 {
        plan.eval_xyz_into(&xyz, &mut out, None, Threads::Count(1)).unwrap();
    }
    println!("{:.1} ns/pt", t.elapsed().as_nanos() as f64 / (10 * n) as f64);
}
