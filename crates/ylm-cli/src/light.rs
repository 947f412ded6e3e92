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
    /// Six faces side by side (6:1), OpenGL order +x −x +y −y +z −z.
    Hstrip,
    /// Six faces stacked (1:6), OpenGL order; also a directory of six face files.
    Vstrip,
    /// A photographed mirror ball (square; never auto-detected).
    Mirrorball,
}

impl LayoutArg {
    fn layout(self) -> Option<Layout> {
        Some(match self {
            LayoutArg::Auto => return None,
            LayoutArg::Latlong => Layout::LatLong,
            LayoutArg::Angular => Layout::Angular,
            LayoutArg::Vcross => Layout::VerticalCross,
            LayoutArg::Hcross => Layout::HorizontalCross,
            LayoutArg::Hstrip => Layout::HorizontalStrip,
            LayoutArg::Vstrip => Layout::VerticalStrip,
            LayoutArg::Mirrorball => Layout::MirrorBall,
        })
    }
}

/// Read an environment map: an image file (layout from `--layout` or the aspect ratio) or
/// a directory of six cube faces (stacked into a vertical strip, `ylm_io::cubemap`). RGBA
/// keeps its RGB.
pub fn read_environment(input: &Path, layout: LayoutArg) -> Result<(ylm_io::Image, Layout), String> {
    let (mut img, layout) = if input.is_dir() {
        if !matches!(layout, LayoutArg::Auto | LayoutArg::Vstrip) {
            return Err(format!("{} is a directory of cube faces; --layout {:?} applies to single images (leave it out)", input.display(), layout));
        }
        (ylm_io::cubemap::read_faces(input).map_err(|e| e.to_string())?, Layout::VerticalStrip)
    } else {
        let img = ylm_io::read_image(input).map_err(|e| e.to_string())?;
        let l = match layout.layout() {
            Some(l) => l,
            None => Layout::detect(img.width, img.height).map_err(|e| format!("{}: {e}", input.display()))?,
        };
        (img, l)
    };
    layout.check(img.width, img.height).map_err(|e| format!("{}: {e}", input.display()))?;
    if img.channels == 4 {
        img.data = img.data.chunks_exact(4).flat_map(|p| p[..3].to_vec()).collect();
        img.channels = 3;
    }
    Ok((img, layout))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum HandednessArg {
    /// The map as documented for its layout (docs/CONVENTIONS.md, "Environment maps").
    Right,
    /// A map made for a left-handed frame: mirrored (ylm's y → −y, φ → −φ) on reading.
    Left,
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
    pub handedness: HandednessArg,
    pub up: UpArg,
    pub irradiance: bool,
    pub nan: NanArg,
    pub clamp_negative: bool,
    pub no_cs_phase: bool,
    pub preview: bool,
    /// engine targets of `ylm_io::export` (`all` = every one)
    pub export: Vec<String>,
}

/// The export targets named by `--export` (comma-separated; `all`), checked before any work.
pub fn parse_exports(s: Option<&str>) -> Result<Vec<String>, String> {
    let Some(s) = s else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for t in s.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        if t == "all" {
            out.extend(ylm_io::export::TARGETS.iter().map(|t| t.to_string()));
        } else {
            ylm_io::export::file_name(t).map_err(|e| format!("--export: {e}"))?;
            out.push(t.to_string());
        }
    }
    out.dedup();
    Ok(out)
}

/// Write each engine export of the coefficients as written (frame, phase, quantity).
/// The fixed-size targets (three.js, glTF, Unity, Filament) hold l ≤ 2: higher bands are
/// dropped for them, with a note.
fn write_exports(out_dir: &Path, file: &CoefficientsFile, quantity: &str, up: &str, cs: bool, targets: &[String]) -> Result<Vec<String>, String> {
    use ylm_io::export::{self, Quantity, ShCoefficients, Up};
    let q = match quantity {
        "irradiance" => Quantity::Irradiance,
        "exit_radiance" => Quantity::ExitRadiance,
        _ => Quantity::Radiance,
    };
    let c = file.channels.len();
    let mut written = Vec::new();
    for t in targets {
        let fixed = matches!(t.as_str(), "threejs" | "gltf" | "unity" | "filament");
        let l = if fixed { file.l_max.min(2) } else { file.l_max };
        if fixed && file.l_max > 2 {
            println!("  note: {t} holds l <= 2; bands 3..{} are left out of its export", file.l_max);
        }
        let coeffs = &file.coefficients[..(l + 1) * (l + 1) * c];
        let sh = ShCoefficients {
            cs_phase: cs,
            up: if up == "+Y" { Up::Y } else { Up::Z },
            quantity: q,
            ..ShCoefficients::new(coeffs, l, &file.channels)
        };
        let text = export::export(t, &sh).map_err(|e| e.to_string())?;
        let name = export::file_name(t).map_err(|e| e.to_string())?;
        crate::output::write_atomic(&out_dir.join(name), text.as_bytes())?;
        written.push(name.to_string());
    }
    Ok(written)
}

pub fn run(input: &Path, opts: &Options, out_dir: &Path) -> Result<(), String> {
    let (mut img, layout) = read_environment(input, opts.layout)?;
    let (w, h) = (img.width, img.height);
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
    if opts.handedness == HandednessArg::Left {
        mirror_y(&mut coeffs, opts.l_max, c);
    }
    let projection = coeffs.clone();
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
    let energy = ylm_core::envmap::report::image_energy(&img.data, w, h, c, layout).map_err(|e| e.to_string())?;
    let report = ylm_core::envmap::report::report(&projection, &coeffs, &energy, l, cs).map_err(|e| e.to_string())?;
    let radiance = coeffs.clone();
    let mut quantity = "radiance";
    if opts.irradiance {
        ZonalKernel::clamped_cosine(opts.l_max).apply(&mut coeffs, opts.l_max, c).map_err(|e| e.to_string())?;
        quantity = "irradiance";
    }
    let up = match opts.up {
        UpArg::Z => "+Z",
        UpArg::Y => {
            // ylm (x, y, z) = engine (x, −z, y): the engine frame is ylm's turned by M
            coeffs = Rotation::from_matrix(crate::render::Z_TO_Y, opts.l_max, cs).and_then(|r| r.apply(&coeffs, c, Threads::All)).map_err(|e| e.to_string())?;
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
    if opts.handedness == HandednessArg::Left {
        conv.insert("input_handedness".into(), json!("left (mirrored y -> -y on reading)"));
    }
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
    crate::output::write_atomic(&out_dir.join("report.json"), report_json(&report, &file.channels).as_bytes())?;
    print_report(&report, &file.channels);
    let exported = write_exports(out_dir, &file, quantity, up, cs, &opts.export)?;
    if opts.preview {
        write_previews(out_dir, &img, layout, &radiance, &report, &file.channels, cs)?;
    }
    println!(
        "wrote {}, coefficients.npy, report.json{}{}",
        out_dir.join("coefficients.json").display(),
        if opts.preview { ", preview/*.png, index.html" } else { "" },
        exported.iter().map(|n| format!(", {n}")).collect::<String>()
    );
    Ok(())
}

/// Mirror coefficients in ylm's y (φ → −φ): $y_l^m(x, -y, z) = \pm y_l^m(x, y, z)$ with −
/// for the sin terms (m < 0), so those change sign.
pub fn mirror_y(coeffs: &mut [f64], l_max: usize, c: usize) {
    for l in 0..=l_max as i64 {
        for m in -l..0 {
            let i = (l * (l + 1) + m) as usize;
            coeffs[i * c..(i + 1) * c].iter_mut().for_each(|v| *v = -*v);
        }
    }
}

/// `report.json`: the image's energy, per-degree energy and truncation error, and the
/// extremes of the reconstructed radiance and irradiance (ylm_core::envmap::report).
fn report_json(r: &ylm_core::envmap::report::Report, names: &[String]) -> String {
    let c = r.channels;
    let bands: Vec<Value> = (0..=r.l_max)
        .map(|l| json!({"l": l, "energy": &r.band_energy[l * c..(l + 1) * c], "relative_error": &r.relative_error[l * c..(l + 1) * c]}))
        .collect();
    let ext = |e: &ylm_core::envmap::report::Extremes| {
        json!({"min": e.min, "max": e.max, "negative_area_fraction": e.negative_area, "negative_lobes": e.has_negative_lobes()})
    };
    let v = json!({
        "channels": names,
        "l_max": r.l_max,
        "image_energy": r.image_energy,
        "bands": bands,
        "radiance": ext(&r.radiance),
        "irradiance": ext(&r.irradiance),
        "notes": "image_energy = Σ Ω v² per channel; bands[l].relative_error = ‖image − Σ_{l' ≤ l} c y‖ / ‖image‖ \
                  for the written (windowed) radiance coefficients, exact for lat-long maps (pixel-exact projection); \
                  extremes on a Gauss–Legendre grid of spacing ≤ π/(8 l_max + 8); irradiance = clamped-cosine \
                  convolution of the radiance, in radiance units × sr"
    });
    serde_json::to_string_pretty(&v).expect("JSON of numbers") + "\n"
}

fn print_report(r: &ylm_core::envmap::report::Report, names: &[String]) {
    let c = r.channels;
    println!("  relative L2 error of the reconstruction (per channel {}):", names.join(", "));
    for l in 0..=r.l_max {
        let e: Vec<String> = (0..c).map(|ch| format!("{:.4}", r.relative_error[l * c + ch])).collect();
        println!("    up to l = {l}: {}", e.join("  "));
    }
    for (name, e, hint) in [
        ("radiance", &r.radiance, "ringing of a truncated series; a stronger window reduces it"),
        ("irradiance", &r.irradiance, "--window auto removes it"),
    ] {
        if e.has_negative_lobes() {
            let area: Vec<String> = e.negative_area.iter().map(|a| format!("{:.1}%", 100.0 * a)).collect();
            let min: Vec<String> = e.min.iter().map(|v| format!("{v:.4e}")).collect();
            eprintln!("ylm: warning: the reconstructed {name} is negative on {} of the sphere (min {}): {hint}", area.join(", "), min.join(", "));
        }
    }
}

/// preview/original.png, reconstruction.png, irradiance.png (exit radiance of a white
/// Lambertian surface, E/π, same exposure), error.png (lat-long inputs) and index.html.
fn write_previews(
    out_dir: &Path,
    img: &ylm_io::Image,
    layout: Layout,
    radiance: &[f64],
    report: &ylm_core::envmap::report::Report,
    names: &[String],
    cs: bool,
) -> Result<(), String> {
    use crate::preview;
    let (c, l) = (img.channels, report.l_max);
    let dir = out_dir.join("preview");
    let exposure = preview::auto_exposure(&img.data, c);
    // the original, box-downsampled to at most 1024 wide
    let f = img.width.div_ceil(1024).max(1);
    let (ow, oh) = (img.width / f, img.height / f);
    let mut orig = vec![0.0f64; ow * oh * c];
    for y in 0..oh * f {
        for x in 0..ow * f {
            for ch in 0..c {
                let v = img.get(x, y, ch) as f64;
                orig[((y / f) * ow + x / f) * c + ch] += if v.is_finite() { v / (f * f) as f64 } else { 0.0 };
            }
        }
    }
    preview::write_png(&dir, "original.png", &orig, (ow, oh), c, exposure)?;
    preview::write_exr(&dir, "original.exr", &orig, (ow, oh), c)?;
    let size = preview::PREVIEW_SIZE;
    let rec = preview::reconstruct(radiance, l, c, cs, size)?;
    preview::write_png(&dir, "reconstruction.png", &rec, size, c, exposure)?;
    preview::write_exr(&dir, "reconstruction.exr", &rec, size, c)?;
    let mut irr = ZonalKernel::clamped_cosine(l).apply_to(radiance, l, c).map_err(|e| e.to_string())?;
    irr.iter_mut().for_each(|v| *v /= std::f64::consts::PI);
    let irr_img = preview::reconstruct(&irr, l, c, cs, size)?;
    preview::write_png(&dir, "irradiance.png", &irr_img, size, c, exposure)?;
    preview::write_exr(&dir, "irradiance.exr", &irr_img, size, c)?;
    let mut error_html = String::new();
    if layout == Layout::LatLong {
        let rec_o = preview::reconstruct(radiance, l, c, cs, (ow, oh))?;
        let err: Vec<f64> = orig.iter().zip(&rec_o).map(|(a, b)| (a - b).abs()).collect();
        preview::write_png(&dir, "error.png", &err, (ow, oh), c, exposure)?;
        preview::write_exr(&dir, "error.exr", &err, (ow, oh), c)?;
        error_html = "<figure><img src=\"preview/error.png\"><figcaption>|original − reconstruction|</figcaption></figure>".into();
    }
    let html = format!(
        r#"<!doctype html>
<html><head><meta charset="utf-8"><title>ylm light</title>
<style>body{{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}}img{{max-width:100%}}figure{{display:inline-block;width:48%;margin:.5%}}td,th{{padding:.1em .6em;text-align:right}}</style></head>
<body><h1>SH lighting, l_max = {l}</h1>
<p>Tone-mapped previews (exposure {exposure:.3e}, Reinhard, sRGB; the linear values are beside them as preview/*.exr); reconstructions on a {w}×{h} lat-long grid in ylm's frame (+z up at the top row).</p>
<figure><img src="preview/original.png"><figcaption>original ({layout})</figcaption></figure>
<figure><img src="preview/reconstruction.png"><figcaption>radiance Σ c y</figcaption></figure>
<figure><img src="preview/irradiance.png"><figcaption>irradiance / π (white Lambertian exit radiance)</figcaption></figure>
{error_html}
<h2>Report</h2>
{table}
</body></html>
"#,
        w = size.0,
        h = size.1,
        layout = layout.name(),
        table = preview::report_table(report, names),
    );
    crate::output::write_atomic(&out_dir.join("index.html"), html.as_bytes())
}
