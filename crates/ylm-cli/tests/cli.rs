//! The `ylm` binary end to end: `ylm approx` output against an independent computation
//! written here (hat functions, Simpson's rule, the Thomas algorithm), and bad input.

use std::process::Command;

fn ylm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ylm"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ylm-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Composite Simpson on [a, b] with m (even) panels.
fn simpson(a: f64, b: f64, m: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (b - a) / m as f64;
    let mut s = f(a) + f(b);
    for i in 1..m {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// Best L2 tent approximation of g on n uniform knots of [a, b] and its L2 error, computed
/// independently of ylm: b_i by Simpson on each knot span, the tridiagonal Gram system by
/// the Thomas algorithm.
fn tent_reference(g: impl Fn(f64) -> f64 + Copy, n: usize, a: f64, b: f64) -> (Vec<f64>, f64, f64) {
    let h = (b - a) / (n - 1) as f64;
    let knot = |i: usize| a + i as f64 * h;
    let hat = |i: usize, x: f64| (1.0 - ((x - knot(i)) / h).abs()).max(0.0);
    let mut rhs = vec![0.0; n];
    for (i, r) in rhs.iter_mut().enumerate() {
        if i > 0 {
            *r += simpson(knot(i - 1), knot(i), 2000, |x| g(x) * hat(i, x));
        }
        if i + 1 < n {
            *r += simpson(knot(i), knot(i + 1), 2000, |x| g(x) * hat(i, x));
        }
    }
    let diag: Vec<f64> = (0..n).map(|i| if i == 0 || i == n - 1 { h / 3.0 } else { 2.0 * h / 3.0 }).collect();
    let off = h / 6.0;
    // Thomas algorithm
    let mut cp = vec![0.0; n];
    let mut dp = vec![0.0; n];
    cp[0] = off / diag[0];
    dp[0] = rhs[0] / diag[0];
    for i in 1..n {
        let m = diag[i] - off * cp[i - 1];
        cp[i] = off / m;
        dp[i] = (rhs[i] - off * dp[i - 1]) / m;
    }
    let mut c = vec![0.0; n];
    c[n - 1] = dp[n - 1];
    for i in (0..n - 1).rev() {
        c[i] = dp[i] - cp[i] * c[i + 1];
    }
    let approx = |x: f64| (0..n).map(|i| c[i] * hat(i, x)).sum::<f64>();
    let mut e2 = 0.0;
    let mut g2 = 0.0;
    for i in 0..n - 1 {
        e2 += simpson(knot(i), knot(i + 1), 2000, |x| (g(x) - approx(x)).powi(2));
        g2 += simpson(knot(i), knot(i + 1), 2000, |x| g(x).powi(2));
    }
    (c, e2.sqrt(), (e2 / g2).sqrt())
}

#[test]
fn approx_prints_coefficients_and_the_l2_error() {
    let out = tmp("approx.png");
    let r = ylm()
        .args(["approx", "--basis", "tent", "--n", "8", "--function", "sin(3*x)*exp(-x)", "--domain", "0,2", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8(r.stdout).unwrap();
    let (c_ref, abs_ref, rel_ref) = tent_reference(|x| (3.0 * x).sin() * (-x).exp(), 8, 0.0, 2.0);
    let coeffs: Vec<f64> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("c[").and_then(|l| l.split(" = ").nth(1)))
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(coeffs.len(), 8);
    for (c, r) in coeffs.iter().zip(&c_ref) {
        assert!((c - r).abs() < 1e-10, "{c} vs {r}");
    }
    let line = text.lines().find(|l| l.starts_with("L2 error: ")).expect("an L2 error line");
    // "L2 error: <absolute> (relative <relative>)", each with ≥ 8 significant digits
    let rest = line.strip_prefix("L2 error: ").unwrap();
    let (abs_s, rel_s) = rest.split_once(" (relative ").unwrap();
    let rel_s = rel_s.strip_suffix(')').unwrap();
    let digits = |s: &str| s.split('e').next().unwrap().chars().filter(|c| c.is_ascii_digit()).count();
    assert!(digits(abs_s) >= 8 && digits(rel_s) >= 8, "{line}");
    let (a, r): (f64, f64) = (abs_s.parse().unwrap(), rel_s.parse().unwrap());
    assert!((a - abs_ref).abs() < 1e-9 * abs_ref, "{a} vs {abs_ref}");
    assert!((r - rel_ref).abs() < 1e-9 * rel_ref, "{r} vs {rel_ref}");
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn approx_writes_svg_for_every_basis() {
    for basis in ["tent", "box", "bspline", "legendre", "chebyshev"] {
        let out = tmp(&format!("{basis}.svg"));
        let r = ylm().args(["approx", "--basis", basis, "--n", "6", "-o"]).arg(&out).output().unwrap();
        assert!(r.status.success(), "{basis}: {}", String::from_utf8_lossy(&r.stderr));
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }
    let out = tmp("assoc.svg");
    let r = ylm()
        .args(["approx", "--basis", "assoc-legendre", "--m", "2", "--n", "5", "--domain", "-1,1", "--function", "1-x^2", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // (1 - x²) is in the span of P̄_2^2..: the error is rounding
    let text = String::from_utf8(r.stdout).unwrap();
    let rel: f64 = text.lines().find_map(|l| l.split("(relative ").nth(1)).unwrap().trim_end_matches(')').parse().unwrap();
    assert!(rel < 1e-13, "{text}");
}

#[test]
fn bad_input_fails_cleanly_without_writing() {
    let cases: &[(&[&str], &str)] = &[
        (&["--function", "__import__('os').system('true')"], "--function"),
        (&["--function", "sin(3x)"], "write 3*x"),
        (&["--function", "y+1"], "unknown variable 'y'"),
        (&["--domain", "2,0"], "empty or reversed"),
        (&["--domain", "0"], "two numbers"),
        (&["--n", "0"], "n >= 2"),
        (&["--n", "-3", "--basis", "legendre"], "n >= 1"),
        (&["--function", "log(x)", "--domain", "-1,1"], "non-finite"),
        (&["--basis", "assoc-legendre", "--domain", "0,2"], "[-1, 1]"),
    ];
    for (args, msg) in cases {
        let out = tmp("never.png");
        let _ = std::fs::remove_file(&out);
        let r = ylm().arg("approx").args(*args).arg("-o").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} should fail");
        assert!(err.contains(msg), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left a file");
    }
    let r = ylm().args(["approx", "-o", "out.txt"]).output().unwrap();
    assert!(!r.status.success());
}
