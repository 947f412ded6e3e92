//! The `ylm` binary end to end: `ylm approx` output against an independent computation
//! written here (hat functions, Simpson's rule, the Thomas algorithm), and bad input.

use crate::common::ylm;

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

/// `ylm rotate` turns the function: y_1^0 ∝ z rotated by Ry(90°) becomes ∝ x, which is
/// −y_1^1 with the Condon–Shortley phase and +y_1^1 without (geometry, not ylm's maths).
#[test]
fn rotate_turns_the_function_and_records_it() {
    for (cs, want) in [(true, -1.0), (false, 1.0)] {
        let input = tmp(&format!("rot-in-{cs}.json"));
        let output = tmp(&format!("rot-out-{cs}.json"));
        std::fs::write(
            &input,
            format!(
                r#"{{"l_max": 1, "channels": ["R", "G"], "coefficients": [[0, 0], [0, 0], [1, 2], [0, 0]],
                   "conventions": {{"cs_phase": {cs}, "index": "l(l+1)+m", "quantity": "radiance"}}}}"#
            ),
        )
        .unwrap();
        let out = ylm().args(["rotate"]).arg(&input).args(["--euler", "0,90,0", "-o"]).arg(&output).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&output).unwrap()).unwrap();
        let rows = v["coefficients"].as_array().unwrap();
        for (i, expect) in [(0usize, [0.0, 0.0]), (1, [0.0, 0.0]), (2, [0.0, 0.0]), (3, [want, 2.0 * want])] {
            for ch in 0..2 {
                let got = rows[i][ch].as_f64().unwrap();
                assert!((got - expect[ch]).abs() < 1e-15, "cs={cs} row {i}: {got} vs {}", expect[ch]);
            }
        }
        assert_eq!(v["conventions"]["quantity"], "radiance");
        assert_eq!(v["conventions"]["rotations"][0]["euler_zyz"], serde_json::json!([0.0, 90.0, 0.0]));
    }
}

#[test]
fn rotate_then_inverse_is_lossless_and_bad_input_writes_nothing() {
    let input = tmp("rot-rt.json");
    let mid = tmp("rot-rt-mid.json");
    let back = tmp("rot-rt-back.json");
    let coeffs: Vec<f64> = (0..9).map(|i| ((i * 7 % 5) as f64 - 2.0) / 3.0).collect();
    let rows: Vec<String> = coeffs.iter().map(|c| format!("[{c:?}]")).collect();
    std::fs::write(&input, format!(r#"{{"l_max": 2, "channels": ["Y"], "coefficients": [{}]}}"#, rows.join(","))).unwrap();
    let run = |a: &std::path::Path, e: &str, b: &std::path::Path| ylm().arg("rotate").arg(a).args(["--euler", e, "-o"]).arg(b).output().unwrap();
    assert!(run(&input, "30,-50,110", &mid).status.success());
    assert!(run(&mid, "-110,50,-30", &back).status.success());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&back).unwrap()).unwrap();
    for (i, c) in coeffs.iter().enumerate() {
        assert!((v["coefficients"][i][0].as_f64().unwrap() - c).abs() < 1e-15);
    }
    assert_eq!(v["conventions"]["rotations"].as_array().unwrap().len(), 2);
    // bad input: clear message, non-zero exit, no output file
    let bad_out = tmp("rot-bad.json");
    for args in [
        vec!["--matrix", "1,0.1,0,0,1,0,0,0,1"],
        vec!["--quaternion", "0,0,0,0"],
        vec!["--euler", "1,2"],
        vec![],
    ] {
        let out = ylm().arg("rotate").arg(&input).args(&args).arg("-o").arg(&bad_out).output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("ylm: error:"), "{err}");
        assert!(!bad_out.exists());
    }
    std::fs::write(&input, r#"{"l_max": 2, "coefficients": [[1]]}"#).unwrap();
    let out = run(&input, "0,0,0", &bad_out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 9 rows"));
    assert!(!bad_out.exists());
}

fn write_hdr(path: &std::path::Path, w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) {
    let mut img = ylm_io::Image::new(w, h, 3);
    for y in 0..h {
        for x in 0..w {
            img.pixel_mut(x, y).copy_from_slice(&f(x, y));
        }
    }
    std::fs::write(path, ylm_io::hdr::encode(&img).unwrap()).unwrap();
}

/// `ylm light` on a constant lat-long map: c₀₀ = √(4π)·value per channel (RGBE stores 1, 2,
/// 3 exactly), the conventions recorded, the .npy beside it; `--irradiance` multiplies c₀₀
/// by π (the clamped cosine's â₀).
#[test]
fn light_projects_a_constant_map_and_records_conventions() {
    let env = tmp("const.hdr");
    write_hdr(&env, 64, 32, |_, _| [1.0, 2.0, 3.0]);
    for (flag, scale, quantity) in [(None, 1.0, "radiance"), (Some("--irradiance"), std::f64::consts::PI, "irradiance")] {
        let out = tmp(&format!("light-{quantity}"));
        let mut cmd = ylm();
        cmd.arg("light").arg(&env).args(["--l-max", "2", "-o"]).arg(&out);
        if let Some(f) = flag {
            cmd.arg(f);
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap();
        assert_eq!(v["channels"], serde_json::json!(["R", "G", "B"]));
        assert_eq!(v["conventions"]["quantity"], quantity);
        assert_eq!(v["conventions"]["layout"], "latlong");
        assert_eq!(v["conventions"]["cs_phase"], true);
        for ch in 0..3 {
            let want = (ch + 1) as f64 * (4.0 * std::f64::consts::PI).sqrt() * scale;
            let got = v["coefficients"][0][ch].as_f64().unwrap();
            assert!((got - want).abs() < 1e-12 * want, "{quantity} ch {ch}: {got} vs {want}");
        }
        let npy = ylm_io::npy::read(out.join("coefficients.npy")).unwrap();
        assert_eq!(npy.shape, vec![9, 3]);
    }
}

/// A bright top band (towards ylm's +z) is "up": with `--up y` it shows in y_1^{-1} (∝ −y
/// with the phase, so negative), with the default `--up z` in y_1^0 (∝ z, positive).
#[test]
fn light_up_axis_moves_the_sky_to_y() {
    let env = tmp("sky.hdr");
    write_hdr(&env, 64, 32, |_, y| if y < 8 { [5.0; 3] } else { [0.5; 3] });
    let read = |up: &str| -> Vec<f64> {
        let out = tmp(&format!("sky-{up}"));
        let o = ylm().arg("light").arg(&env).args(["--l-max", "1", "--up", up, "-o"]).arg(&out).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap();
        (0..4).map(|i| v["coefficients"][i][0].as_f64().unwrap()).collect()
    };
    let z = read("z");
    let y = read("y");
    assert!(z[2] > 1.0 && z[1].abs() < 1e-9 && z[3].abs() < 1e-9, "{z:?}");
    assert!((y[1] + z[2]).abs() < 1e-12 && y[2].abs() < 1e-12 && y[3].abs() < 1e-12, "{y:?}");
}

#[test]
fn light_rejects_bad_files_without_writing() {
    let bad = tmp("bad.hdr");
    std::fs::write(&bad, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n\x02\x02").unwrap();
    let out = tmp("bad-out");
    let o = ylm().arg("light").arg(&bad).arg("-o").arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(!out.join("coefficients.json").exists());
    let odd = tmp("odd.hdr");
    write_hdr(&odd, 30, 7, |_, _| [1.0; 3]);
    let o = ylm().arg("light").arg(&odd).arg("-o").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("30 × 7"), "{err}");
}

/// `--window auto` on a map with a sun: the unwindowed l = 6 irradiance rings below zero
/// opposite the sun, the auto window (Sloan λ) removes it and is recorded.
#[test]
fn light_auto_window_removes_negative_irradiance() {
    let env = tmp("sun.hdr");
    write_hdr(&env, 64, 32, |x, y| if y == 3 && (x == 10 || x == 11) { [20000.0; 3] } else { [0.2; 3] });
    let out = tmp("sun-out");
    let o = ylm().arg("light").arg(&env).args(["--l-max", "6", "--irradiance", "--window", "auto", "-o"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap();
    let w = v["conventions"]["window"].as_str().unwrap();
    assert!(w.starts_with("sloan(lambda=") && w.contains("auto") && !w.starts_with("sloan(lambda=0)"), "{w}");
    let c: Vec<f64> = (0..49).map(|i| v["coefficients"][i][0].as_f64().unwrap()).collect();
    // independent check of positivity: evaluate Σ c y on a Fibonacci set with ylm-core
    let n = 20000;
    let dirs = ylm_core::grid::fibonacci(n);
    let y = ylm_core::eval_xyz(&dirs, 6, true, ylm_core::Threads::All).unwrap();
    let min = y.chunks_exact(49).map(|r| r.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>()).fold(f64::INFINITY, f64::min);
    // the window is judged on a grid (spacing π/(8L+8)); between its points a sampled-≥0
    // polynomial can dip by a small fraction of its mean
    assert!(min > -1e-3 * c[0] / (4.0 * std::f64::consts::PI).sqrt(), "windowed irradiance minimum {min} (mean {})", c[0] / (4.0 * std::f64::consts::PI).sqrt());
    let bad = ylm().arg("light").arg(&env).args(["--window", "blackman", "-o"]).arg(tmp("x")).output().unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--window"));
}

/// `ylm light` writes its report (the truncation error of a sky/ground step at every degree
/// against the closed form of the hemisphere light), the previews and index.html, and each
/// engine export; an unknown export target fails before anything is written.
#[test]
fn light_writes_report_previews_and_exports() {
    let env = tmp("step.hdr");
    // rows 0..16 of 32: the upper hemisphere exactly (the projection is pixel-exact)
    write_hdr(&env, 64, 32, |_, y| if y < 16 { [4.0, 2.0, 1.0] } else { [0.5, 0.5, 0.5] });
    let out = tmp("step-out");
    let o = ylm().arg("light").arg(&env).args(["--l-max", "4", "--export", "all", "-o"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let want = ylm_core::lights::hemisphere([0.0, 0.0, 1.0], 4.0, 0.5, 4, true).unwrap();
    let f2 = 2.0 * std::f64::consts::PI * (16.0 + 0.25);
    let mut acc = 0.0;
    for l in 0..=4usize {
        acc += (l * l..(l + 1) * (l + 1)).map(|i| want[i] * want[i]).sum::<f64>();
        let got = r["bands"][l]["relative_error"][0].as_f64().unwrap();
        let rel = ((f2 - acc) / f2).sqrt();
        assert!((got - rel).abs() < 1e-6, "l = {l}: {got} vs {rel}");
    }
    assert_eq!(r["radiance"]["negative_lobes"], false);
    for f in ["index.html", "preview/original.png", "preview/reconstruction.png", "preview/irradiance.png", "preview/error.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // the linear previews: the reconstruction EXR is Σ c y at the preview grid's pixel centres
    let rec = ylm_io::read_image(out.join("preview/reconstruction.exr")).unwrap();
    let (w, h) = (rec.width, rec.height);
    let c: Vec<f64> = serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap()["coefficients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[0].as_f64().unwrap())
        .collect();
    for (x, y) in [(3usize, 10usize), (w / 2, h / 2), (w - 1, h - 5)] {
        let (theta, phi) = (std::f64::consts::PI * (y as f64 + 0.5) / h as f64, 2.0 * std::f64::consts::PI * (x as f64 + 0.5) / w as f64);
        let d = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
        let yv = ylm_core::eval_xyz(&d, 4, true, ylm_core::Threads::Count(1)).unwrap();
        let want: f64 = c.iter().zip(&yv).map(|(a, b)| a * b).sum();
        let got = rec.get(x, y, 0) as f64;
        assert!((got - want).abs() < 1e-5 * (1.0 + want.abs()), "({x}, {y}): {got} vs {want}");
    }
    for f in ["sh.glsl", "sh.hlsl", "sh.wgsl", "sh_threejs.json", "EXT_lights_image_based.json", "sh_unity.cs", "sh.txt"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let glsl = std::fs::read_to_string(out.join("sh.glsl")).unwrap();
    assert!(glsl.contains("ylm_sh_eval"));
    let bad_out = tmp("step-bad");
    let o = ylm().arg("light").arg(&env).args(["--export", "glsl,vulkan", "-o"]).arg(&bad_out).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("vulkan"));
    assert!(!bad_out.exists());
}

/// The demo runs on its embedded sky: sky.hdr is a readable lat-long HDR whose projection
/// through `ylm light` keeps the sun brighter than the sky by ≥ 10⁴.
#[test]
fn demo_writes_the_sky_and_its_lighting() {
    let out = tmp("demo");
    let o = ylm().arg("demo").arg("-o").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Environment lighting") && html.contains("sky_l8.png"));
    let img = ylm_io::read_image(out.join("sky.hdr")).unwrap();
    assert_eq!((img.width, img.height, img.channels), (512, 256, 3));
    let max = img.data.iter().cloned().fold(0.0f32, f32::max);
    let zenith = img.get(0, 0, 2);
    assert!(max / zenith > 1e4, "{max} / {zenith}");
    // the glossy row: the same exposure as the interreflected one, with highlights added
    // (k_s > 0 times a lobe over non-negative light, up to ringing): brighter on average
    assert!(html.contains("scene_glossy_000.png") && html.contains("glossy transfer matrices"));
    let mean = |name: &str| {
        let im = ylm_io::read_image(out.join(name)).unwrap();
        im.data.iter().map(|&v| v as f64).sum::<f64>() / im.data.len() as f64
    };
    for deg in ["000", "180"] {
        let (diffuse, glossy) = (mean(&format!("scene_interreflected_{deg}.png")), mean(&format!("scene_glossy_{deg}.png")));
        assert!(glossy > 1.02 * diffuse, "light turned {deg}: glossy {glossy}, diffuse {diffuse}");
    }
    // the texel row: the same view per vertex and per texel, the texels' contact shadow
    // darker (its closed form is checked in ylm-render's texel tests)
    assert!(html.contains("texels_vertex.png") && html.contains("texels_texel.png"));
    let (v, t) = (mean("texels_vertex.png"), mean("texels_texel.png"));
    assert!(t < v && t > 0.8 * v, "per texel {t}, per vertex {v}");
}
