//! `ylm convert` end to end: round trips through every format back to the original
//! coefficients, the engine files against `ylm_io::export` itself, and bad input (a clear
//! error naming expected and got, and no output file).
//!
//! Tolerance: every conversion is a fixed scale, sign or exact rotation per band, so a
//! round trip is exact to a few ulps: 1e-14 of max |c|. Filament's `sh.txt` prints 15
//! decimals (cmgen's format), 5e-16 absolute per value, which the π and basis-constant
//! factors (≤ 4) make 2e-15; 1e-14 covers it too for |c| ≈ 1.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use crate::common::ylm;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ylm-convert-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn random(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

/// A coefficients.json in ylm's defaults (CS phase, +Z, radiance), RGB.
fn write_ylm(path: &Path, l_max: usize, coeffs: &[f64]) {
    let rows: Vec<Value> = coeffs.chunks(3).map(|r| json!(r)).collect();
    let v = json!({
        "l_max": l_max,
        "channels": ["R", "G", "B"],
        "coefficients": rows,
        "conventions": {"normalisation": "orthonormal", "cs_phase": true, "index": "l(l+1)+m", "up": "+Z",
                        "handedness": "right", "quantity": "radiance", "units": "W/m^2/sr"},
        "note": "kept"
    });
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

fn read_ylm(path: &Path) -> (Vec<f64>, Value) {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let c = v["coefficients"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect();
    (c, v)
}

fn run(args: &[&str]) -> std::process::Output {
    ylm().args(args).output().unwrap()
}

fn ok(args: &[&str]) {
    let r = run(args);
    assert!(r.status.success(), "ylm {args:?} failed: {}", String::from_utf8_lossy(&r.stderr));
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn round_trips_through_every_format() {
    let d = dir("rt");
    let input = d.join("in.json");
    let c = random(27, 1);
    write_ylm(&input, 2, &c);
    let formats = [
        ("ylm:nocs", "json"),
        ("ylm:y-up:irradiance", "json"),
        ("ylm-npy", "npy"),
        ("ylm-npy:nocs:y-up:exit_radiance", "npy"),
        ("pyshtools", "npy"),
        ("pyshtools:ortho:cs", "npy"),
        ("pyshtools:schmidt:nocs", "npy"),
        ("pyshtools:unnorm:cs", "npy"),
        ("healpy", "npy"),
        ("ducc0", "npy"),
        ("e3nn", "npy"),
        ("e3nn:component", "npy"),
        ("e3nn:norm", "npy"),
        ("sphericart", "npy"),
        ("threejs", "json"),
        ("gltf", "json"),
        ("unity", "cs"),
        ("filament", "txt"),
    ];
    for (k, (spec, ext)) in formats.iter().enumerate() {
        let mid = d.join(format!("mid{k}.{ext}"));
        let back = d.join(format!("back{k}.json"));
        ok(&["convert", s(&input), "--to", spec, "-o", s(&mid)]);
        let from = if *ext == "npy" { vec!["--from", spec] } else { vec![] };
        let mut args = vec!["convert", s(&mid), "--to", "ylm:cs:z-up:radiance", "-o", s(&back)];
        args.extend(from);
        ok(&args);
        let (got, v) = read_ylm(&back);
        let e = max_err(&got, &c);
        assert!(e < 1e-14, "{spec}: round trip error {e:e}");
        assert_eq!(v["conventions"]["cs_phase"], json!(true), "{spec}");
        assert_eq!(v["conventions"]["up"], json!("+Z"), "{spec}");
        assert_eq!(v["conventions"]["quantity"], json!("radiance"), "{spec}");
    }
    // ylm → ylm keeps unknown keys and units
    let (_, v) = read_ylm(&d.join("back0.json"));
    assert_eq!(v["note"], json!("kept"));
    assert_eq!(v["conventions"]["units"], json!("W/m^2/sr"));
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn higher_degrees_and_one_channel_arrays() {
    let d = dir("high");
    let l = 9;
    let c = random(3 * (l + 1) * (l + 1), 2);
    let input = d.join("in.json");
    write_ylm(&input, l, &c);
    for spec in ["pyshtools:4pi", "pyshtools:unnorm:cs", "healpy", "e3nn:norm", "sphericart", "ylm-npy:y-up"] {
        let mid = d.join("mid.npy");
        let back = d.join("back.json");
        ok(&["convert", s(&input), "--to", spec, "-o", s(&mid)]);
        ok(&["convert", s(&mid), "--from", spec, "--to", "ylm:z-up:cs", "-o", s(&back)]);
        let e = max_err(&read_ylm(&back).0, &c);
        assert!(e < 1e-14, "{spec}: l_max = {l} round trip error {e:e}");
    }
    // a healpy (n_alm,) complex128 array, one channel: shape and dtype as numpy writes them
    let one = d.join("one.npy");
    ylm_io::npy::write(&one, &[(l + 1) * (l + 1)], &c[..(l + 1) * (l + 1)]).unwrap();
    let alm = d.join("alm.npy");
    ok(&["convert", s(&one), "--from", "ylm-npy", "--to", "healpy", "-o", s(&alm)]);
    let a = ylm_io::npy::read(&alm).unwrap();
    assert_eq!(a.shape, [(l + 1) * (l + 2) / 2]);
    let ylm_io::npy::NpyData::C128(z) = a.data else { panic!("healpy output is not complex128") };
    assert_eq!(z[0], [c[0], 0.0]);
    // m = 1, l = 1 sits at index l_max + 1: (c_11 - i c_1-1) / sqrt 2
    let r = std::f64::consts::FRAC_1_SQRT_2;
    assert!((z[l + 1][0] - r * c[3]).abs() < 1e-16 && (z[l + 1][1] + r * c[1]).abs() < 1e-16);
    // pyshtools (2, L+1, L+1) for one channel
    let p = d.join("p.npy");
    ok(&["convert", s(&one), "--from", "ylm-npy", "--to", "pyshtools", "-o", s(&p)]);
    assert_eq!(ylm_io::npy::read(&p).unwrap().shape, [2, l + 1, l + 1]);
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn engine_files_are_the_exports() {
    use ylm_io::export::{self, ShCoefficients};
    let d = dir("engine");
    let input = d.join("in.json");
    write_ylm(&input, 2, &random(27, 3));
    // the values as the CLI parses them (serde_json, the same parser)
    let c = read_ylm(&input).0;
    let rgb: Vec<String> = ["R", "G", "B"].map(String::from).to_vec();
    for (target, file) in [("threejs", "sh_threejs.json"), ("gltf", "EXT_lights_image_based.json"), ("unity", "sh_unity.cs"), ("filament", "sh.txt")] {
        let out = d.join(file);
        ok(&["convert", s(&input), "--to", target, "-o", s(&out)]);
        let sh = ShCoefficients { units: Some("W/m^2/sr"), ..ShCoefficients::new(&c, 2, &rgb) };
        assert_eq!(std::fs::read_to_string(&out).unwrap(), export::export(target, &sh).unwrap(), "{target}");
    }
    // read back in the engine's own frame and quantity, recorded
    let back = d.join("back.json");
    ok(&["convert", s(&d.join("EXT_lights_image_based.json")), "--to", "ylm", "-o", s(&back)]);
    let (_, v) = read_ylm(&back);
    assert_eq!(v["conventions"]["quantity"], json!("irradiance"));
    assert_eq!(v["conventions"]["up"], json!("+Y"));
    assert_eq!(v["conventions"]["converted_from"], json!("gltf"));
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn engine_limits_need_truncate() {
    let d = dir("trunc");
    let c = random(3 * 16, 4);
    let input = d.join("in.json");
    write_ylm(&input, 3, &c);
    let out = d.join("sh.json");
    let r = run(&["convert", s(&input), "--to", "threejs", "-o", s(&out)]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("l <= 2") && e.contains("l_max = 3") && e.contains("--truncate"), "{e}");
    assert!(!out.exists());
    ok(&["convert", s(&input), "--to", "threejs", "--truncate", "-o", s(&out)]);
    let back = d.join("back.json");
    ok(&["convert", s(&out), "--to", "ylm:z-up:cs", "-o", s(&back)]);
    let e = max_err(&read_ylm(&back).0, &c[..27]);
    assert!(e < 1e-14, "{e:e}");
    std::fs::remove_dir_all(d).unwrap();
}

/// A failing conversion: its message contains every `needle`, and `out` is not written.
fn fails(args: &[&str], out: &Path, needles: &[&str]) {
    let r = run(args);
    assert!(!r.status.success(), "ylm {args:?} succeeded");
    let e = String::from_utf8_lossy(&r.stderr);
    for n in needles {
        assert!(e.contains(n), "ylm {args:?}: {e:?} lacks {n:?}");
    }
    assert!(!out.exists(), "ylm {args:?} left {}", out.display());
}

#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let d = dir("bad");
    let input = d.join("in.json");
    write_ylm(&input, 4, &random(75, 5));
    let out = d.join("out.npy");
    let o = s(&out);
    fails(&["convert", s(&input), "--to", "shtns", "-o", o], &out, &["unknown format \"shtns\"", "pyshtools"]);
    fails(&["convert", s(&input), "--to", "healpy:nocs", "-o", o], &out, &["does not apply to healpy"]);
    // a quantity change at l > 2 is lossy: refused
    fails(&["convert", s(&input), "--to", "pyshtools:irradiance", "-o", o], &out, &["l_max = 4", "a_3", "radiance"]);
    // a .npy does not say what it holds
    let sq = d.join("sq.npy");
    ylm_io::npy::write(&sq, &[10, 3], &[0.5f64; 30]).unwrap();
    fails(&["convert", s(&sq), "--to", "ylm", "-o", o], &out, &["--from"]);
    fails(&["convert", s(&sq), "--from", "ylm-npy", "--to", "ylm", "-o", o], &out, &["(l_max+1)^2", "(10, 3)"]);
    fails(&["convert", s(&sq), "--from", "pyshtools", "--to", "ylm", "-o", o], &out, &["(2, L+1, L+1)", "(10, 3)"]);
    fails(&["convert", s(&sq), "--from", "healpy", "--to", "ylm", "-o", o], &out, &["complex128"]);
    let nan = d.join("nan.npy");
    let mut v = vec![0.25f64; 27];
    v[13] = f64::NAN;
    ylm_io::npy::write(&nan, &[9, 3], &v).unwrap();
    fails(&["convert", s(&nan), "--from", "ylm-npy", "--to", "ylm", "-o", o], &out, &["not finite", "row 4"]);
    fails(&["convert", s(&nan), "--from", "e3nn", "--to", "ylm", "-o", o], &out, &["not finite"]);
    // imaginary m = 0 from healpy
    let alm = d.join("alm.npy");
    ylm_io::npy::write(&alm, &[3], &[[1.0, 0.5], [0.1, 0.0], [0.2, 0.3]]).unwrap();
    fails(&["convert", s(&alm), "--from", "healpy", "--to", "ylm", "-o", o], &out, &["Im a_(0,0)"]);
    // broken engine files
    let js = d.join("sh_threejs.json");
    std::fs::write(&js, r#"{"type": "LightProbe", "sh": [1, 2, 3]}"#).unwrap();
    fails(&["convert", s(&js), "--to", "ylm", "-o", o], &out, &["expected 27 numbers, got 3"]);
    let cs = d.join("sh_unity.cs");
    std::fs::write(&cs, "sh[0, 0] = 1.0f;\n").unwrap();
    fails(&["convert", s(&cs), "--to", "ylm", "-o", o], &out, &["sh[1, 0] is not set"]);
    // an engine target needs R, G, B
    let one = d.join("one.npy");
    ylm_io::npy::write(&one, &[9], &[0.5f64; 9]).unwrap();
    fails(&["convert", s(&one), "--from", "ylm-npy", "--to", "gltf", "-o", o], &out, &["R, G, B"]);
    // a failed write over an existing file leaves it as it was
    std::fs::write(&out, b"old").unwrap();
    let r = run(&["convert", s(&nan), "--from", "ylm-npy", "--to", "ylm", "-o", o]);
    assert!(!r.status.success());
    assert_eq!(std::fs::read(&out).unwrap(), b"old");
    std::fs::remove_dir_all(d).unwrap();
}
