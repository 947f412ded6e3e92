//! `ylm light` on every cube-map form of one environment: a horizontal cross, its six cells
//! cut out as six face files (the documented claim: the OpenGL-order faces *are* the
//! cross's cells, +z the front, the back cell as it lies in the horizontal cross), the same
//! six faces as a horizontal and a vertical strip, and the vertical cross (whose back cell
//! is the −z face turned by 180°). Every form holds the same texels at the same directions,
//! so the coefficients must agree to rounding; the lat-long map of the same analytic sky
//! agrees to its pixelisation. `--handedness left` mirrors (m < 0 terms change sign).

use std::path::Path;
use ylm_core::envmap::{texels, Layout};
use ylm_io::Image;
use crate::common::ylm;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ylm-cube-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// An asymmetric smooth sky (every l ≤ 3 coefficient nonzero), RGB.
fn sky(d: &[f64]) -> [f32; 3] {
    let lobe = (3.0 * (0.48 * d[0] - 0.6 * d[1] + 0.64 * d[2] - 1.0)).exp();
    [(0.2 + 2.0 * lobe + 0.3 * d[0]) as f32, (0.5 + lobe) as f32, (1.0 + 0.2 * d[1] * d[2]) as f32]
}

fn draw(layout: Layout, w: usize, h: usize) -> Image {
    let (dirs, wt) = texels(layout, w, h).unwrap();
    let mut img = Image::new(w, h, 3);
    for i in 0..w * h {
        if wt[i] > 0.0 {
            img.data[3 * i..3 * i + 3].copy_from_slice(&sky(&dirs[3 * i..3 * i + 3]));
        }
    }
    img
}

fn save(path: &Path, img: &Image) {
    std::fs::write(path, ylm_io::pfm::encode(img).unwrap()).unwrap();
}

/// Cell (cx, cy) of a cross with face size n, optionally turned by 180°.
fn cell(img: &Image, n: usize, cx: usize, cy: usize, turn: bool) -> Image {
    let mut out = Image::new(n, n, 3);
    for y in 0..n {
        for x in 0..n {
            let (sx, sy) = if turn { (n - 1 - x, n - 1 - y) } else { (x, y) };
            out.pixel_mut(x, y).copy_from_slice(img.pixel(cx * n + sx, cy * n + sy));
        }
    }
    out
}

fn light(input: &Path, extra: &[&str]) -> (Vec<f64>, serde_json::Value) {
    let out = tmp(&format!("out-{}-{}", input.file_name().unwrap().to_string_lossy(), extra.join("")));
    let o = ylm().arg("light").arg(input).args(["--l-max", "3", "--no-preview", "-o"]).arg(&out).args(extra).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap();
    let c = v["coefficients"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect();
    (c, v)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn every_cube_form_gives_the_same_coefficients() {
    let n = 24;
    let hcross = draw(Layout::HorizontalCross, 4 * n, 3 * n);
    save(&tmp("hcross.pfm"), &hcross);
    // six files: +x right (2,1), −x left (0,1), +y top (1,0), −y bottom (1,2), +z front (1,1), −z back (3,1)
    let cells = [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)];
    let faces: Vec<Image> = cells.iter().map(|&(cx, cy)| cell(&hcross, n, cx, cy, false)).collect();
    let dir = tmp("faces");
    std::fs::create_dir_all(&dir).unwrap();
    for (f, name) in ["posx", "negx", "posy", "negy", "posz", "negz"].iter().enumerate() {
        save(&dir.join(format!("studio_{name}.pfm")), &faces[f]);
    }
    // strips of the same faces
    let mut hstrip = Image::new(6 * n, n, 3);
    let mut vstrip = Image::new(n, 6 * n, 3);
    for (f, face) in faces.iter().enumerate() {
        for y in 0..n {
            for x in 0..n {
                hstrip.pixel_mut(f * n + x, y).copy_from_slice(face.pixel(x, y));
                vstrip.pixel_mut(x, f * n + y).copy_from_slice(face.pixel(x, y));
            }
        }
    }
    save(&tmp("hstrip.pfm"), &hstrip);
    save(&tmp("vstrip.pfm"), &vstrip);
    // the vertical cross: the same five cells, the back one below the bottom turned by 180°
    let mut vcross = Image::new(3 * n, 4 * n, 3);
    for (f, &(cx, cy)) in cells.iter().enumerate() {
        let (tx, ty, turn) = if f == 5 { (1, 3, true) } else { (cx, cy, false) };
        let c = if turn { cell(&faces[5], n, 0, 0, true) } else { faces[f].clone() };
        for y in 0..n {
            for x in 0..n {
                vcross.pixel_mut(tx * n + x, ty * n + y).copy_from_slice(c.pixel(x, y));
            }
        }
    }
    save(&tmp("vcross.pfm"), &vcross);

    let (want, _) = light(&tmp("hcross.pfm"), &[]);
    for (input, layout) in [(dir.clone(), "vstrip"), (tmp("hstrip.pfm"), "hstrip"), (tmp("vstrip.pfm"), "vstrip"), (tmp("vcross.pfm"), "vcross")] {
        let (got, v) = light(&input, &[]);
        assert_eq!(v["conventions"]["layout"], layout);
        let d = max_diff(&got, &want);
        assert!(d < 1e-12, "{}: differs from the horizontal cross by {d:e}", input.display());
    }
    // the lat-long map of the same sky: agreement to the cube's midpoint rule at n = 24
    let ll = draw(Layout::LatLong, 256, 128);
    save(&tmp("ll.pfm"), &ll);
    let (lat, _) = light(&tmp("ll.pfm"), &[]);
    let d = max_diff(&lat, &want);
    assert!(d < 5e-3, "cube vs lat-long: {d:e}");
    // a mirror ball of the same sky, named explicitly (a square defaults to the angular map)
    save(&tmp("ball.pfm"), &draw(Layout::MirrorBall, 256, 256));
    let (ball, v) = light(&tmp("ball.pfm"), &["--layout", "mirrorball"]);
    assert_eq!(v["conventions"]["layout"], "mirrorball");
    let d = max_diff(&ball, &lat);
    assert!(d < 2e-2, "mirror ball vs lat-long: {d:e}");

    // left-handed: the mirror image, y → −y, flips exactly the m < 0 terms
    let (left, v) = light(&tmp("hcross.pfm"), &["--handedness", "left"]);
    assert!(v["conventions"]["input_handedness"].as_str().unwrap().starts_with("left"));
    for l in 0..=3i64 {
        for m in -l..=l {
            let i = (l * (l + 1) + m) as usize;
            let s = if m < 0 { -1.0 } else { 1.0 };
            for ch in 0..3 {
                assert_eq!(left[3 * i + ch], s * want[3 * i + ch], "l={l} m={m}");
            }
        }
    }
}

#[test]
fn bad_cube_maps_are_clear_errors() {
    let dir = tmp("broken-faces");
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["px", "nx", "py", "ny", "pz"] {
        save(&dir.join(format!("{name}.pfm")), &Image::new(4, 4, 3));
    }
    let out = tmp("broken-out");
    let o = ylm().arg("light").arg(&dir).arg("-o").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("no file for face -z"), "{err}");
    assert!(!out.join("coefficients.json").exists());
    // a layout that does not fit names both
    save(&tmp("sq.pfm"), &Image::new(8, 8, 3));
    let o = ylm().arg("light").arg(tmp("sq.pfm")).args(["--layout", "hstrip", "-o"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("hstrip") && err.contains("8 × 8"), "{err}");
    // a directory with a single-image layout
    save(&dir.join("nz.pfm"), &Image::new(4, 4, 3));
    let o = ylm().arg("light").arg(&dir).args(["--layout", "hcross", "-o"]).arg(&out).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("directory of cube faces"));
}
