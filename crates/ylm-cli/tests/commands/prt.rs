//! `ylm prt` and `ylm render` end to end: transfer.npz against the closed form of the
//! unshadowed transfer, interrupted bakes that resume to the same bits, rendered pixels
//! against the exit radiance under a constant light, and bad input that writes nothing.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;
use ylm_io::npy::NpyData;
use crate::common::ylm;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ylm-cli-prt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A ground square [-2, 2]² at z = 0 of `cells`² cells and, if `cube`, a unit cube above
/// it at height 0.5 (so the ground under it is shadowed), as OBJ text.
fn scene_obj(cells: usize, cube: bool) -> String {
    let mut s = String::new();
    let mut v = 0usize;
    let k = cells + 1;
    for j in 0..k {
        for i in 0..k {
            let (x, y) = (-2.0 + 4.0 * i as f64 / cells as f64, -2.0 + 4.0 * j as f64 / cells as f64);
            s += &format!("v {x} {y} 0\n");
        }
    }
    for j in 0..cells {
        for i in 0..cells {
            let a = 1 + j * k + i;
            s += &format!("f {} {} {}\nf {} {} {}\n", a, a + 1, a + k + 1, a, a + k + 1, a + k);
        }
    }
    v += k * k;
    if cube {
        for z in [0.5, 1.5] {
            for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                s += &format!("v {x} {y} {z}\n");
            }
        }
        let b = v + 1;
        for f in [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]] {
            s += &format!("f {} {} {}\nf {} {} {}\n", b + f[0], b + f[1], b + f[2], b + f[0], b + f[2], b + f[3]);
        }
    }
    s
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "failed: {}\n{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success(), "expected a failure, got: {}", String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn f64s(a: &ylm_io::npy::NpyArray) -> Vec<f64> {
    match &a.data {
        NpyData::F64(v) => v.clone(),
        d => panic!("expected f64, got {d:?}"),
    }
}

#[test]
fn unshadowed_transfer_matches_the_closed_form_and_npz_layout() {
    let d = dir("unshadowed");
    let mesh = d.join("ground.obj");
    write(&mesh, &scene_obj(4, false));
    let out = d.join("t.npz");
    run_ok(ylm().args(["prt", "--mode", "unshadowed", "--l-max", "4", "--albedo", "0.5", "--up", "z", "--no-progress", "-o"]).arg(&out).arg(&mesh));
    let npz = ylm_io::npz::read(&out).unwrap();
    assert_eq!(npz.names(), ["transfer", "vertices", "normals", "triangles", "albedo", "l_max", "conventions"]);
    let t = npz.get("transfer").unwrap();
    assert_eq!(t.shape, [25, 25]);
    assert_eq!(npz.get("triangles").unwrap().shape, [32, 3]);
    assert_eq!(npz.get("l_max").unwrap().data, NpyData::I64(vec![4]));
    let NpyData::Str(conv) = &npz.get("conventions").unwrap().data else { panic!("conventions is not a string") };
    let conv: serde_json::Value = serde_json::from_str(&conv[0]).unwrap();
    assert_eq!(conv["mode"], "unshadowed");
    assert_eq!(conv["up"], "+Z");
    assert_eq!(conv["cs_phase"], true);
    assert_eq!(conv["index"], "l(l+1)+m");
    // Normal +z: T_lm = (ρ/π) â_l y_lm(ẑ) = (ρ/π) â_l sqrt((2l+1)/4π) δ_m0, with the
    // clamped-cosine â_l = π, 2π/3, π/4, 0, −π/24 (Ramamoorthi–Hanrahan eq. 9).
    let a_hat = [PI, 2.0 * PI / 3.0, PI / 4.0, 0.0, -PI / 24.0];
    for row in f64s(t).chunks_exact(25) {
        for l in 0..=4usize {
            for m in -(l as i64)..=l as i64 {
                let i = (l * l + l) as i64 + m;
                let want = if m == 0 { 0.5 / PI * a_hat[l] * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() } else { 0.0 };
                assert!((row[i as usize] - want).abs() < 1e-15, "l={l} m={m}: {} vs {want}", row[i as usize]);
            }
        }
    }
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn an_interrupted_bake_leaves_no_output_and_resumes_to_the_same_bits() {
    let d = dir("resume");
    let mesh = d.join("scene.obj");
    write(&mesh, &scene_obj(24, true));
    let args = ["prt", "--mode", "interreflected", "--bounces", "1", "--rays", "64", "--l-max", "2", "--no-progress", "--checkpoint-every", "-1"];
    // the reference: one uninterrupted bake on one thread
    let reference = d.join("reference.npz");
    run_ok(ylm().args(args).args(["--threads", "1", "-o"]).arg(&reference).arg(&mesh));
    // interrupted inside the second pass (633 vertices per pass), on two threads
    let out = d.join("t.npz");
    let ck = d.join("t.npz.checkpoint");
    let e = run_err(ylm().args(args).args(["--threads", "2", "--interrupt-after", "900", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("interrupted") && e.contains("resume"), "{e}");
    assert!(!out.exists(), "no partial output file");
    assert!(ck.exists(), "a checkpoint is left");
    let leftovers: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.contains(".tmp")).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // other settings refuse the checkpoint
    let e = run_err(ylm().args(["prt", "--mode", "shadowed", "--rays", "64", "--l-max", "2", "--no-progress", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("another bake") && e.contains("--restart"), "{e}");
    // the same command resumes, and the result is the uninterrupted one, bit for bit
    let out2 = run_ok(ylm().args(args).args(["--threads", "2", "-o"]).arg(&out).arg(&mesh));
    assert!(out2.contains("wrote"), "{out2}");
    assert!(!ck.exists(), "the checkpoint is removed when the bake completes");
    let a = ylm_io::npz::read(&out).unwrap();
    let b = ylm_io::npz::read(&reference).unwrap();
    assert_eq!(f64s(a.get("transfer").unwrap()), f64s(b.get("transfer").unwrap()));
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn bad_bakes_are_clear_errors_and_write_nothing() {
    let d = dir("bad");
    let mesh = d.join("ground.obj");
    write(&mesh, &scene_obj(2, false));
    let out = d.join("t.npz");
    let e = run_err(ylm().args(["prt", "--rays", "100000000000", "--no-progress", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("--rays") && e.contains("expected"), "{e}");
    let e = run_err(ylm().args(["prt", "--no-progress", "-o"]).arg(d.join("t.txt")).arg(&mesh));
    assert!(e.contains(".npz"), "{e}");
    let e = run_err(ylm().args(["prt", "--mode", "interreflected", "--bounces", "0", "--no-progress", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("bounces"), "{e}");
    let bad = d.join("bad.obj");
    write(&bad, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    let e = run_err(ylm().args(["prt", "--no-progress", "-o"]).arg(&out).arg(&bad));
    assert!(e.contains("bad.obj"), "{e}");
    let empty = d.join("empty.obj");
    write(&empty, "# nothing\n");
    let e = run_err(ylm().args(["prt", "--no-progress", "-o"]).arg(&out).arg(&empty));
    assert!(e.to_lowercase().contains("empty") || e.contains("no vertices") || e.contains("no triangles"), "{e}");
    let nan = d.join("nan.obj");
    write(&nan, "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let e = run_err(ylm().args(["prt", "--no-progress", "-o"]).arg(&out).arg(&nan));
    assert!(e.contains("nan.obj"), "{e}");
    assert!(!out.exists());
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn render_shades_the_exit_radiance_and_checks_its_inputs() {
    let d = dir("render");
    let mesh = d.join("scene.obj");
    write(&mesh, &scene_obj(8, true));
    let t = d.join("t.npz");
    run_ok(ylm().args(["prt", "--mode", "unshadowed", "--l-max", "2", "--albedo", "0.75", "--up", "z", "--no-progress", "-o"]).arg(&t).arg(&mesh));
    // constant unit radiance: L_00 = sqrt(4π); a diffuse surface of albedo ρ then leaves ρ
    let light = d.join("light.json");
    let l00 = (4.0 * PI).sqrt();
    write(&light, &format!("{{\"l_max\": 0, \"channels\": [\"R\",\"G\",\"B\"], \"coefficients\": [[{l00}, {l00}, {l00}]], \"conventions\": {{\"cs_phase\": true, \"up\": \"+Z\", \"quantity\": \"radiance\"}}}}"));
    let img = d.join("frame.pfm");
    let o = run_ok(
        ylm()
            .args(["render", "--size", "48x32", "--supersample", "1", "--background", "black", "--rotate", "0,90", "--elevation", "60", "--transfer"])
            .arg(&t)
            .arg("--light")
            .arg(&light)
            .arg("-o")
            .arg(&img)
            .arg(&mesh),
    );
    assert!(o.contains("2 frame(s)"), "{o}");
    for k in ["frame_000.pfm", "frame_001.pfm"] {
        let im = ylm_io::pfm::read(d.join(k)).unwrap();
        let (mut lit, mut black) = (0, 0);
        for p in im.data.chunks_exact(3) {
            if p[0] == 0.0 {
                black += 1;
            } else {
                // f32 shading of f64 transfer: a few ulps of 0.75
                assert!((p[0] - 0.75).abs() < 1e-6 && p[1] == p[0] && p[2] == p[0], "{p:?}");
                lit += 1;
            }
        }
        assert!(lit > 200 && black > 0, "{lit} lit, {black} background pixels in {k}");
    }
    // an EXR output reads back
    let exr = d.join("frame.exr");
    run_ok(ylm().args(["render", "--size", "16x16", "--transfer"]).arg(&t).arg("--light").arg(&light).arg("-o").arg(&exr).arg(&mesh));
    assert_eq!(ylm_io::read_image(&exr).unwrap().width, 16);
    // irradiance is not what transfer takes
    let irr = d.join("irr.json");
    write(&irr, &format!("{{\"l_max\": 0, \"coefficients\": [[{l00}]], \"conventions\": {{\"quantity\": \"irradiance\"}}}}"));
    let e = run_err(ylm().args(["render", "--transfer"]).arg(&t).arg("--light").arg(&irr).arg("-o").arg(d.join("x.png")).arg(&mesh));
    assert!(e.contains("radiance"), "{e}");
    // another mesh than the one baked
    let other = d.join("other.obj");
    write(&other, &scene_obj(3, false));
    let e = run_err(ylm().args(["render", "--transfer"]).arg(&t).arg("--light").arg(&light).arg("-o").arg(d.join("x.png")).arg(&other));
    assert!(e.contains("not the mesh"), "{e}");
    let e = run_err(ylm().args(["render", "--size", "10", "--transfer"]).arg(&t).arg("--light").arg(&light).arg("-o").arg(d.join("x.png")).arg(&mesh));
    assert!(e.contains("WIDTHxHEIGHT"), "{e}");
    assert!(!d.join("x.png").exists());
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn a_coloured_albedo_bakes_channels_that_each_equal_a_scalar_bake_and_renders_them() {
    let d = dir("colour");
    let mesh = d.join("scene.obj");
    write(&mesh, &scene_obj(8, true));
    let args = ["prt", "--mode", "interreflected", "--bounces", "1", "--rays", "64", "--l-max", "2", "--up", "z", "--no-progress", "-o"];
    let rgb = [0.8, 0.5, 0.25];
    let t = d.join("rgb.npz");
    let o = run_ok(ylm().args(args).arg(&t).args(["--albedo", "0.8, 0.5,0.25"]).arg(&mesh));
    assert!(o.contains("3 channels"), "{o}");
    let npz = ylm_io::npz::read(&t).unwrap();
    let (nv, n) = (npz.get("vertices").unwrap().shape[0], 9);
    assert_eq!(npz.get("transfer").unwrap().shape, [nv, n, 3]);
    assert_eq!(npz.get("albedo").unwrap().shape, [nv, 3]);
    assert_eq!(f64s(npz.get("albedo").unwrap())[..6], [0.8, 0.5, 0.25, 0.8, 0.5, 0.25]);
    let NpyData::Str(conv) = &npz.get("conventions").unwrap().data else { panic!("conventions is not a string") };
    let conv: serde_json::Value = serde_json::from_str(&conv[0]).unwrap();
    assert_eq!((conv["channels"].clone(), conv["albedo"].clone()), (serde_json::json!(3), serde_json::json!(rgb)));
    let colour = f64s(npz.get("transfer").unwrap());
    // The oracle: a scalar bake per channel, the same bits.
    for (c, rho) in rgb.iter().enumerate() {
        let one = d.join(format!("c{c}.npz"));
        run_ok(ylm().args(args).arg(&one).args(["--albedo", &rho.to_string()]).arg(&mesh));
        let scalar = f64s(ylm_io::npz::read(&one).unwrap().get("transfer").unwrap());
        let got: Vec<f64> = colour.iter().skip(c).step_by(3).copied().collect();
        assert!(got.iter().zip(&scalar).all(|(a, b)| a.to_bits() == b.to_bits()), "channel {c}");
    }
    // Rendered under a constant white light the lit pixels are (ρ_r, ρ_g, ρ_b)-coloured:
    // r : g : b = 0.8 : 0.5 : 0.25 wherever no bounce light arrives (one channel's ratio to
    // another differs only by the bounce, which is ρ² there), so every lit pixel keeps r > g > b.
    let light = d.join("light.json");
    let l00 = (4.0 * PI).sqrt();
    write(&light, &format!("{{\"l_max\": 0, \"channels\": [\"Y\"], \"coefficients\": [[{l00}]], \"conventions\": {{\"cs_phase\": true, \"up\": \"+Z\", \"quantity\": \"radiance\"}}}}"));
    let img = d.join("frame.pfm");
    let o = ylm().args(["render", "--size", "40x30", "--background", "black", "--elevation", "50", "--transfer"]).arg(&t).arg("--light").arg(&light).arg("-o").arg(&img).arg(&mesh).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("one-channel light"));
    let im = ylm_io::pfm::read(&img).unwrap();
    let lit: Vec<&[f32]> = im.data.chunks_exact(3).filter(|p| p[0] > 0.0).collect();
    assert!(lit.len() > 200, "{} lit pixels", lit.len());
    assert!(lit.iter().all(|p| p[0] > p[1] && p[1] > p[2] && p[2] > 0.0), "not coloured as the albedo");
    // a two-channel light cannot light a three-channel transfer
    let two = d.join("two.json");
    write(&two, &format!("{{\"l_max\": 0, \"channels\": [\"A\",\"B\"], \"coefficients\": [[{l00}, {l00}]], \"conventions\": {{\"quantity\": \"radiance\"}}}}"));
    let e = run_err(ylm().args(["render", "--transfer"]).arg(&t).arg("--light").arg(&two).arg("-o").arg(d.join("x.png")).arg(&mesh));
    assert!(e.contains("2 channels") && e.contains("3"), "{e}");
    // bad --albedo values are refused by name
    for bad in ["1,2,3,4,5", "-0.5", "0.5,x", "nan"] {
        let e = run_err(ylm().args(args).arg(d.join("x.npz")).arg(format!("--albedo={bad}")).arg(&mesh));
        assert!(e.contains("--albedo") && e.contains("expected"), "{bad}: {e}");
    }
    assert!(!d.join("x.png").exists() && !d.join("x.npz").exists());
    std::fs::remove_dir_all(d).unwrap();
}

/// An open box as OBJ text + its MTL: a floor [0, 1]² at z = 0 (material `white`, Kd 0.75)
/// between a red wall at x = 0 (Kd 0.8 0.1 0.1, facing +x) and a green wall at x = 1
/// (Kd 0.1 0.8 0.1, facing −x), each a `cells`² grid; the walls' bottom rows repeat the
/// floor's edge positions (separate `v` lines, so the reader welds them).
fn coloured_box_obj(cells: usize) -> (String, String) {
    let mut s = String::from("mtllib box.mtl\n");
    let mut base = 1;
    let mut grid = |s: &mut String, mat: &str, o: [f64; 3], a: [f64; 3], b: [f64; 3]| {
        *s += &format!("usemtl {mat}\n");
        let k = cells + 1;
        for j in 0..k {
            for i in 0..k {
                let (u, v) = (i as f64 / cells as f64, j as f64 / cells as f64);
                let p: Vec<String> = (0..3).map(|c| (o[c] + u * a[c] + v * b[c]).to_string()).collect();
                *s += &format!("v {}\n", p.join(" "));
            }
        }
        for j in 0..cells {
            for i in 0..cells {
                let q = base + j * k + i;
                *s += &format!("f {} {} {} {}\n", q, q + 1, q + k + 1, q + k);
            }
        }
        base += k * k;
    };
    grid(&mut s, "white", [0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    grid(&mut s, "red", [0.0; 3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    grid(&mut s, "green", [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
    let mtl = "newmtl white\nKd 0.75 0.75 0.75\nnewmtl red\nKd 0.8 0.1 0.1\nnewmtl green\nKd 0.1 0.8 0.1\n".to_string();
    (s, mtl)
}

#[test]
fn albedo_mesh_bakes_the_material_colours_and_the_walls_bleed_onto_the_floor() {
    let d = dir("mesh-albedo");
    let (obj, mtl) = coloured_box_obj(6);
    let mesh = d.join("box.obj");
    write(&mesh, &obj);
    write(&d.join("box.mtl"), &mtl);
    let args = ["prt", "--rays", "256", "--l-max", "2", "--up", "z", "--no-progress"];
    // Unshadowed: linear in the albedo, so channel c is ρ_{v,c} times the albedo-1 bake.
    let (t, one) = (d.join("u.npz"), d.join("u1.npz"));
    run_ok(ylm().args(args).args(["--mode", "unshadowed", "--albedo", "mesh", "-o"]).arg(&t).arg(&mesh));
    let e = ylm().args(args).args(["--mode", "unshadowed", "-o"]).arg(&one).arg(&mesh).output().unwrap();
    assert!(String::from_utf8_lossy(&e.stderr).contains("--albedo mesh"), "the default names --albedo mesh when the mesh has colours");
    let npz = ylm_io::npz::read(&t).unwrap();
    let (nv, n) = (npz.get("vertices").unwrap().shape[0], 9);
    assert_eq!(nv, 3 * 49 - 2 * 7, "the walls' bottom rows weld to the floor's edges");
    assert_eq!(npz.get("transfer").unwrap().shape, [nv, n, 3]);
    assert_eq!(npz.get("albedo").unwrap().shape, [nv, 3]);
    let NpyData::Str(conv) = &npz.get("conventions").unwrap().data else { panic!("conventions is not a string") };
    let conv: serde_json::Value = serde_json::from_str(&conv[0]).unwrap();
    assert_eq!((conv["channels"].clone(), conv["albedo"].clone()), (serde_json::json!(3), serde_json::json!("mesh")));
    let pos = f64s(npz.get("vertices").unwrap());
    let albedo = f64s(npz.get("albedo").unwrap());
    // The albedo: each surface's Kd inside, the mean of the two at a seam (each side weighs
    // an angle of π, or π/2 at a corner: equal either way).
    let (white, red, green) = ([0.75; 3], [0.8, 0.1, 0.1], [0.1, 0.8, 0.1]);
    for v in 0..nv {
        let p = &pos[3 * v..3 * v + 3];
        let mean = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|c| (a[c] + b[c]) / 2.0);
        let want = match (p[0], p[2]) {
            (x, 0.0) if x == 0.0 => mean(white, red),
            (x, 0.0) if x == 1.0 => mean(white, green),
            (_, 0.0) => white,
            (x, _) if x == 0.0 => red,
            _ => green,
        };
        for c in 0..3 {
            assert!((albedo[3 * v + c] - want[c]).abs() < 1e-15, "vertex {v} at {p:?}: albedo {:?}, expected {want:?}", &albedo[3 * v..3 * v + 3]);
        }
    }
    let (colour, scalar) = (f64s(npz.get("transfer").unwrap()), f64s(ylm_io::npz::read(&one).unwrap().get("transfer").unwrap()));
    for v in 0..nv {
        for i in 0..n {
            for c in 0..3 {
                let (got, want) = (colour[(v * n + i) * 3 + c], albedo[3 * v + c] * scalar[v * n + i]);
                assert!((got - want).abs() <= 1e-15 * want.abs().max(1e-3), "vertex {v} coefficient {i} channel {c}: {got} against {want}");
            }
        }
    }
    // One bounce: the white floor's red minus green is bounce light only (its direct part is
    // grey), red near the red wall and green near the green one.
    let t = d.join("b.npz");
    run_ok(ylm().args(args).args(["--mode", "interreflected", "--bounces", "1", "--albedo", "mesh", "-o"]).arg(&t).arg(&mesh));
    let tr = f64s(ylm_io::npz::read(&t).unwrap().get("transfer").unwrap());
    let mut checked = 0;
    for v in 0..nv {
        let (x, z) = (pos[3 * v], pos[3 * v + 2]);
        if z != 0.0 || x == 0.0 || x == 1.0 || (x - 0.5).abs() < 0.1 {
            continue;
        }
        let (r, g, b) = (tr[v * n * 3], tr[v * n * 3 + 1], tr[v * n * 3 + 2]);
        assert!(if x < 0.5 { r > g } else { g > r }, "floor vertex at x = {x}: DC (r, g) = ({r}, {g})");
        assert!(b < r.max(g), "floor vertex at x = {x}: blue {b} is not the weakest");
        checked += 1;
    }
    assert_eq!(checked, 4 * 7, "floor vertices of the 4 columns 0 < x < 1, x != 1/2, 7 rows each");
    // A mesh without colours: --albedo mesh is refused by name, nothing is written.
    let plain = d.join("plain.obj");
    write(&plain, &scene_obj(2, false));
    let e = run_err(ylm().args(args).args(["--albedo", "mesh", "-o"]).arg(d.join("x.npz")).arg(&plain));
    assert!(e.contains("--albedo mesh") && e.contains("has no colours") && e.contains("plain.obj"), "{e}");
    assert!(!d.join("x.npz").exists());
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn glossy_matrices_bake_resume_and_render_on_top_of_the_diffuse_transfer() {
    let d = dir("glossy");
    let mesh = d.join("scene.obj");
    write(&mesh, &scene_obj(24, true));
    let args = ["prt", "--mode", "interreflected", "--bounces", "1", "--rays", "64", "--l-max", "2", "--albedo", "0.5", "--up", "z", "--no-progress", "--checkpoint-every", "-1"];
    let diffuse_only = d.join("diffuse.npz");
    run_ok(ylm().args(args).args(["--threads", "1", "-o"]).arg(&diffuse_only).arg(&mesh));
    let reference = d.join("reference.npz");
    let o = run_ok(ylm().args(args).args(["--glossy", "--threads", "1", "-o"]).arg(&reference).arg(&mesh));
    assert!(o.contains("glossy transfer matrices"), "{o}");
    // interrupted inside the glossy pass (the third: 633 vertices per pass), then resumed
    let out = d.join("t.npz");
    let e = run_err(ylm().args(args).args(["--glossy", "--threads", "2", "--interrupt-after", "1400", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("interrupted"), "{e}");
    assert!(!out.exists());
    // a checkpoint without --glossy is another bake
    let e = run_err(ylm().args(args).args(["-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("another bake"), "{e}");
    run_ok(ylm().args(args).args(["--glossy", "--threads", "2", "-o"]).arg(&out).arg(&mesh));
    let (a, b, c) = (ylm_io::npz::read(&out).unwrap(), ylm_io::npz::read(&reference).unwrap(), ylm_io::npz::read(&diffuse_only).unwrap());
    assert_eq!(f64s(a.get("glossy").unwrap()), f64s(b.get("glossy").unwrap()), "resumed glossy bits");
    // no hit cache, or one that holds a few vertices (the rest cast again): the same bits
    for gib in ["0", "0.00001"] {
        let t = d.join(format!("cache{gib}.npz"));
        run_ok(ylm().args(args).args(["--glossy", "--threads", "2", "--hit-cache", gib, "-o"]).arg(&t).arg(&mesh));
        let t = ylm_io::npz::read(&t).unwrap();
        for k in ["transfer", "glossy"] {
            assert_eq!(f64s(t.get(k).unwrap()), f64s(b.get(k).unwrap()), "--hit-cache {gib}: {k}");
        }
    }
    for bad in ["-1", "nan", "lots"] {
        let e = run_err(ylm().args(args).args(["--hit-cache", bad, "-o"]).arg(d.join("bad.npz")).arg(&mesh));
        assert!(e.contains("--hit-cache") && e.contains("GiB"), "{e}");
        assert!(!d.join("bad.npz").exists());
    }
    assert_eq!(f64s(b.get("transfer").unwrap()), f64s(c.get("transfer").unwrap()), "--glossy leaves the diffuse transfer as it is");
    assert!(c.get("glossy").is_none());
    let g = b.get("glossy").unwrap();
    assert_eq!(g.shape, [633, 9, 9]);
    let NpyData::Str(conv) = &b.get("conventions").unwrap().data else { panic!() };
    assert!(conv[0].contains("\"glossy\":true"), "{}", conv[0]);
    // a far corner of the ground sees the open sky and the cube's walls: its matrix is
    // M^S + M^B, with M^S_00 = (1/(4π)) · (4π/N) · (unoccluded samples above it) ≤ 1/2
    let m = f64s(g);
    let m00 = m[0];
    assert!(m00 > 0.3 && m00 <= 0.5 + 1e-12, "M_00 at the corner = {m00}");

    // rendering: --specular 0 is the diffuse image; the glossy part adds what a normalised
    // lobe over light of radiance ≤ 1 can (≤ k_s, with a little SH ringing)
    let light = d.join("light.json");
    let l00 = (4.0 * PI).sqrt();
    write(&light, &format!("{{\"l_max\": 0, \"coefficients\": [[{l00}]], \"conventions\": {{\"cs_phase\": true, \"up\": \"+Z\", \"quantity\": \"radiance\"}}}}"));
    let render = |t: &Path, extra: &[&str], name: &str| -> Vec<f32> {
        let img = d.join(name);
        run_ok(ylm().args(["render", "--size", "40x30", "--supersample", "1", "--background", "black", "--elevation", "35"]).args(extra).arg("--transfer").arg(t).arg("--light").arg(&light).arg("-o").arg(&img).arg(&mesh));
        ylm_io::pfm::read(&img).unwrap().data
    };
    let plain = render(&diffuse_only, &[], "plain.pfm");
    assert_eq!(render(&reference, &["--specular", "0"], "off.pfm"), plain);
    let shiny = render(&reference, &["--specular", "0.4", "--shininess", "4"], "shiny.pfm");
    let lit: Vec<(f32, f32)> = plain.iter().zip(&shiny).filter(|(p, _)| **p > 0.0).map(|(p, s)| (*p, *s)).collect();
    assert!(lit.len() > 300, "{} lit pixels", lit.len());
    // Unoccluded, the l = 0 light gives B = 1/2 + (3/4) ĝ_1 (n·e) with ĝ_1 = 5/6 for p = 4
    // (the closed form of the render crate's test): at most 1.125 (band-limited ringing
    // above 1), at least 1/2; shadows and the dimmer walls (radiance ≤ 1/2) only lower it.
    for (p, s) in &lit {
        assert!(s - p > -0.01 && s - p < 0.4 * 1.125 + 1e-5, "diffuse {p}, with gloss {s}");
    }
    let mean = lit.iter().map(|(p, s)| s - p).sum::<f32>() / lit.len() as f32;
    assert!(mean > 0.4 * 0.4 && mean < 0.4 * 1.125, "mean glossy part {mean}");
    let e = run_err(ylm().args(["render", "--specular", "0.4", "--transfer"]).arg(&diffuse_only).arg("--light").arg(&light).arg("-o").arg(d.join("x.png")).arg(&mesh));
    assert!(e.contains("--glossy"), "{e}");
    let e = run_err(ylm().args(["render", "--shininess", "-3", "--transfer"]).arg(&reference).arg("--light").arg(&light).arg("-o").arg(d.join("x.png")).arg(&mesh));
    assert!(e.contains("--shininess"), "{e}");
    assert!(!d.join("x.png").exists());
    std::fs::remove_dir_all(d).unwrap();
}

/// A ground square [-1, 1]² (z = 0, up) mapped to u ∈ [0, ¾] of its UV layout, under a
/// square occluder at z = ½ facing down, mapped to u ∈ [0.8, 1]; 4 × 4 cells each.
fn textured_scene_obj() -> String {
    let k = 4;
    let mut s = String::new();
    let mut vt = String::new();
    let mut f = String::new();
    let mut base = 1;
    for (z, h, u0, u1, down) in [(0.0, 1.0, 0.0, 0.75, false), (0.5, 0.25, 0.8, 1.0, true)] {
        for j in 0..=k {
            for i in 0..=k {
                let (a, b) = (i as f64 / k as f64, j as f64 / k as f64);
                s += &format!("v {} {} {z}\n", -h + 2.0 * h * a, -h + 2.0 * h * b);
                vt += &format!("vt {} {}\n", u0 + (u1 - u0) * a, b);
            }
        }
        for j in 0..k {
            for i in 0..k {
                let id = |i: usize, j: usize| base + j * (k + 1) + i;
                let q = if down { [id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j)] } else { [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)] };
                f += &format!("f {}\n", q.iter().map(|v| format!("{v}/{v}")).collect::<Vec<_>>().join(" "));
            }
        }
        base += (k + 1) * (k + 1);
    }
    s + &vt + &f
}

/// `--texels`: the atlas's layout in the npz (shape, coverage of each chart), the shadow of
/// the occluder in the texels under it, a bake interrupted in the texels' bounce pass that
/// resumes to the same bits, rendering from the texels, and a mesh without UVs refused.
#[test]
fn texel_transfer_bakes_resumes_and_renders() {
    let d = dir("texels");
    let mesh = d.join("scene.obj");
    write(&mesh, &textured_scene_obj());
    let args = ["prt", "--mode", "interreflected", "--bounces", "1", "--rays", "128", "--l-max", "2", "--albedo", "0.5", "--up", "z", "--texels", "16x8", "--no-progress", "--checkpoint-every", "-1"];
    let reference = d.join("reference.npz");
    let o = run_ok(ylm().args(args).args(["--threads", "1", "-o"]).arg(&reference).arg(&mesh));
    assert!(o.contains("per-texel transfer (16×8 atlas"), "{o}");
    // 50 vertices: passes of 50, 50, then the texels' shadowed and bounce passes
    let out = d.join("t.npz");
    let e = run_err(ylm().args(args).args(["--threads", "2", "--interrupt-after", "170", "-o"]).arg(&out).arg(&mesh));
    assert!(e.contains("interrupted"), "{e}");
    run_ok(ylm().args(args).args(["--threads", "2", "-o"]).arg(&out).arg(&mesh));
    let (a, b) = (ylm_io::npz::read(&out).unwrap(), ylm_io::npz::read(&reference).unwrap());
    let (ta, tb) = (a.get("texel_transfer").unwrap(), b.get("texel_transfer").unwrap());
    assert_eq!(tb.shape, [8, 16, 9]);
    let NpyData::F32(tv) = &tb.data else { panic!("texel_transfer is not f32") };
    let NpyData::F32(tva) = &ta.data else { panic!() };
    assert!(tv.iter().zip(tva).all(|(x, y)| x.to_bits() == y.to_bits()), "resumed texel bits");
    let NpyData::I64(cov) = &b.get("texel_coverage").unwrap().data else { panic!() };
    // columns 0..=11 inside the ground's chart (centres below u = ¾), 12 gutter, 13..=15 the occluder's
    for y in 0..8 {
        for x in 0..16 {
            let want = if x == 12 { 1 } else { 2 };
            assert_eq!(cov[y * 16 + x], want, "texel ({x}, {y})");
        }
    }
    // Open to the whole hemisphere, T_00 = ρ/√(4π). Under the occluder's middle the square
    // (side ½, height ½) takes the form factor F = 4 · (1/2π) · 2 A/√(1+A²) · atan(A/√(1+A²)),
    // A = ½ (four corner rectangles), = 0.2394 of the cos-weighted sky: T_00 ≈ ρ(1 − F)/√(4π)
    // at texel (5, 3) (0.1 from the middle), plus a little light bounced off the occluder's
    // underside; 128 rays per point sample it to about a percent.
    let t00 = |x: usize, y: usize| tv[(y * 16 + x) * 9] as f64;
    let open = 0.5 / (4.0 * PI).sqrt();
    let a = 0.5f64;
    let f = 4.0 / (2.0 * PI) * 2.0 * a / (1.0 + a * a).sqrt() * (a / (1.0 + a * a).sqrt()).atan();
    assert!((f - 0.2394).abs() < 1e-4, "{f}");
    assert!((t00(5, 3) - open * (1.0 - f)).abs() < 0.15 * open, "{} vs {}", t00(5, 3), open * (1.0 - f));
    assert!(t00(0, 0) > 0.8 * open && t00(0, 0) < 1.1 * open, "{} vs {open}", t00(0, 0));
    let NpyData::Str(conv) = &b.get("conventions").unwrap().data else { panic!() };
    assert!(conv[0].contains("\"texels\":{"), "{}", conv[0]);
    // render from the texels (and, --per-vertex, from the vertices)
    let light = d.join("light.json");
    write(&light, &format!("{{\"l_max\": 0, \"coefficients\": [[{}]], \"conventions\": {{\"cs_phase\": true, \"up\": \"+Z\", \"quantity\": \"radiance\"}}}}", (4.0 * PI).sqrt()));
    for extra in [&[][..], &["--per-vertex"][..]] {
        let img = d.join("r.exr");
        let o = run_ok(ylm().args(["render", "--size", "40x30", "--elevation", "40"]).args(extra).arg("--transfer").arg(&reference).arg("--light").arg(&light).arg("-o").arg(&img).arg(&mesh));
        assert!(img.exists(), "{o}");
    }
    // no UVs: a clear error, nothing written
    let bare = d.join("bare.obj");
    write(&bare, &scene_obj(4, false));
    let nothing = d.join("nothing.npz");
    let e = run_err(ylm().args(["prt", "--texels", "32", "--no-progress", "-o"]).arg(&nothing).arg(&bare));
    assert!(e.contains("texture coordinates"), "{e}");
    assert!(!nothing.exists());
    let e = run_err(ylm().args(["prt", "--texels", "0x4", "-o"]).arg(&nothing).arg(&mesh));
    assert!(e.contains("1..=16384"), "{e}");
}
