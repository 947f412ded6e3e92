//! `ylm light`: an environment map to SH lighting coefficients, with their conventions.
//!
//! Reads `.hdr`, `.pfm` or `.png` (by magic bytes), takes the layout from the aspect ratio
//! unless `--layout` names it, weights every texel by its exact solid angle, projects onto
//! real SH (docs/CONVENTIONS.md, "Environment maps"), optionally convolves with the clamped
//! cosine (irradiance) and writes `coefficients.json` and `coefficients.npy` (n, C) into the
//! output directory, each file whole or not at all.

use crate::coefficients::{CoefficientsFile, INDEX};
use serde_json::{json, Map, Value};
use std::path::Path;
use ylm_core::convolution::ZonalKernel;
use ylm_core::envmap::{self, Layout, NanPolicy};
use ylm_core::rotation::Rotation;
use ylm_core::window::{self, Window};
use ylm_core::Threads;

/// Parse `--window`: none | hanning | lanczos | gaussian:SIGMA | sloan:LAMBDA | auto.
fn parse_window(s: &str) -> Result<Option<Window>, String> {
    let num = |v: &str| v.parse::<f64>().map_err(|_| format!("--window {s}: expected a number after ':'"));
    Ok(Some(match s.split_once(':') {
        None if s == "auto" => return Ok(None),
        None if s == "none" => Window::None,
        None if s == "hanning" => Window::Hanning,
        None if s == "lanczos" => Window::Lanczos,
        Some(("gaussian", v)) => Window::Gaussian(num(v)?),
        Some(("sloan", v)) => Window::Sloan(num(v)?),
        _ => return Err(format!("--window: expected none, hanning, lanczos, gaussian:SIGMA, sloan:LAMBDA or auto, got {s:?}")),
    }))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LayoutArg {
    Auto,
    Latlong,
    Angular,
    Vcross,
    Hcross,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum UpArg {
    /// ylm's maths frame, +z up (the default).
    Z,
    /// The y-up frame of engines: coefficients for y_lm evaluated at (x, y, z) with +y up.
    Y,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NanArg {
    Error,
    Zero,
}

pub struct Options {
    pub l_max: usize,
    pub window: String,
    pub layout: LayoutArg,
    pub up: UpArg,
    pub irradiance: bool,
    pub nan: NanArg,
    pub clamp_negative: bool,
    pub no_cs_phase: bool,
}

pub fn run(input: &Path, opts: &Options, out_dir: &Path) -> Result<(), String> {
    let mut img = ylm_io::read_image(input).map_err(|e| e.to_string())?;
    let (w, h) = (img.width, img.height);
    let layout = match opts.layout {
        LayoutArg::Auto => Layout::detect(w, h).map_err(|e| e.to_string())?,
        LayoutArg::Latlong => Layout::LatLong,
        LayoutArg::Angular => Layout::Angular,
        LayoutArg::Vcross => Layout::VerticalCross,
        LayoutArg::Hcross => Layout::HorizontalCross,
    };
    // keep RGB of RGBA
    if img.channels == 4 {
        img.data = img.data.chunks_exact(4).flat_map(|p| p[..3].to_vec()).collect();
        img.channels = 3;
    }
    let c = img.channels;
    let (mut n_neg, mut min_neg) = (0usize, 0.0f32);
    for v in img.data.iter_mut() {
        if *v < 0.0 {
            n_neg += 1;
            min_neg = min_neg.min(*v);
            if opts.clamp_negative {
                *v = 0.0;
            }
        }
    }
    if n_neg > 0 {
        let what = if opts.clamp_negative { "set to 0 (--clamp-negative)" } else { "kept (use --clamp-negative to zero them)" };
        eprintln!("ylm: warning: {n_neg} negative pixel values (minimum {min_neg}) {what}");
    }
    let cs = !opts.no_cs_phase;
    let nan = match opts.nan {
        NanArg::Error => NanPolicy::Error,
        NanArg::Zero => NanPolicy::Zero,
    };
    let mut coeffs = envmap::project(&img.data, w, h, c, layout, opts.l_max, cs, nan, Threads::All).map_err(|e| match e {
        ylm_core::CoreError::NonFinite { row, .. } => {
            format!("pixel (x = {}, y = {}) is not finite (NaN or infinity); use --nan zero to treat such pixels as 0", row % w, row / w)
        }
        e => e.to_string(),
    })?;
    // window: auto = the smallest Sloan λ that keeps the irradiance ≥ 0 (windows and the
    // clamped cosine are both per-degree factors, so they commute)
    let l = opts.l_max;
    let (win, win_note) = match parse_window(&opts.window)? {
        Some(w) => (w, String::new()),
        None => {
            let mut e = coeffs.clone();
            ZonalKernel::clamped_cosine(l).apply(&mut e, l, c).map_err(|e| e.to_string())?;
            let lambda = window::deringing_lambda(&e, l, c, cs).map_err(|e| e.to_string())?;
            (Window::Sloan(lambda), " (auto: smallest λ with irradiance >= 0)".to_string())
        }
    };
    win.apply(&mut coeffs, l, c).map_err(|e| e.to_string())?;
    let mut quantity = "radiance";
    if opts.irradiance {
        ZonalKernel::clamped_cosine(opts.l_max).apply(&mut coeffs, opts.l_max, c).map_err(|e| e.to_string())?;
        quantity = "irradiance";
    }
    let up = match opts.up {
        UpArg::Z => "+Z",
        UpArg::Y => {
            // ylm (x, y, z) = engine (x, −z, y): the engine frame is ylm's turned by M
            let m = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]];
            coeffs = Rotation::from_matrix(m, opts.l_max, cs).and_then(|r| r.apply(&coeffs, c, Threads::All)).map_err(|e| e.to_string())?;
            "+Y"
        }
    };
    let channels: Vec<String> = match c {
        1 => vec!["Y".into()],
        3 => vec!["R".into(), "G".into(), "B".into()],
        _ => (0..c).map(|i| format!("c{i}")).collect(),
    };
    let mut conv = Map::new();
    conv.insert("normalisation".into(), json!("orthonormal"));
    conv.insert("cs_phase".into(), json!(cs));
    conv.insert("index".into(), json!(INDEX));
    conv.insert("up".into(), json!(up));
    conv.insert("handedness".into(), json!("right"));
    conv.insert("quantity".into(), json!(quantity));
    conv.insert("units".into(), json!(if quantity == "radiance" { "the input's pixel units" } else { "the input's pixel units × sr" }));
    conv.insert("window".into(), json!(format!("{}{win_note}", win.describe())));
    conv.insert("layout".into(), json!(layout.name()));
    let mut extra = Map::new();
    extra.insert("source".into(), Value::from(input.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()));
    let file = CoefficientsFile { l_max: opts.l_max, channels, coefficients: coeffs.clone(), conventions: conv, extra };
    std::fs::create_dir_all(out_dir).map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let npy = ylm_io::npy::encode(&[(opts.l_max + 1) * (opts.l_max + 1), c], &coeffs).map_err(|e| e.to_string())?;
    crate::output::write_atomic(&out_dir.join("coefficients.npy"), &npy)?;
    crate::output::write_atomic(&out_dir.join("coefficients.json"), file.to_json().as_bytes())?;
    println!("{w} × {h} {} map, {c} channel(s) → l_max = {} {quantity} coefficients (up {up})", layout.name(), opts.l_max);
    for (i, row) in coeffs.chunks_exact(c).enumerate().take(9) {
        let (l, m) = ylm_core::lm(i);
        let vals: Vec<String> = row.iter().map(|v| format!("{v:+.6e}")).collect();
        println!("  l={l} m={m:+}  {}", vals.join("  "));
    }
    println!("wrote {} and coefficients.npy", out_dir.join("coefficients.json").display());
    Ok(())
}
