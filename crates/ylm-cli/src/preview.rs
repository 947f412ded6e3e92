//! Preview images of lighting: tone-mapped PNGs of an HDR map and of SH reconstructions, and
//! the small HTML page that shows them with the report's numbers.

use crate::output::{png_rgb, write_atomic};
use std::path::Path;
use ylm_core::envmap::report::Report;
use ylm_core::grid::RingGrid;
use ylm_core::sht::ShtPlan;
use ylm_core::Threads;

/// Width and height of the lat-long previews of reconstructions.
pub const PREVIEW_SIZE: (usize, usize) = (512, 256);

/// Reinhard's key-0.18 exposure from the log-average luminance of RGB (or grey) pixels.
pub fn auto_exposure(pixels: &[f32], channels: usize) -> f64 {
    let mut acc = 0.0;
    let mut n = 0usize;
    for p in pixels.chunks_exact(channels) {
        let lum = if channels >= 3 { 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64 } else { p[0] as f64 };
        if lum.is_finite() {
            acc += (lum.max(0.0) + 1e-4).ln();
            n += 1;
        }
    }
    if n == 0 {
        return 1.0;
    }
    0.18 / (acc / n as f64).exp()
}

/// Linear → sRGB-encoded 8-bit, after exposure and Reinhard's x/(1+x); negative values
/// (ringing) are shown as 0. One channel becomes grey; more than 3 keep the first 3.
pub fn tonemap(values: &[f64], channels: usize, exposure: f64) -> Vec<u8> {
    let enc = |v: f64| {
        let x = (v * exposure).max(0.0);
        let t = x / (1.0 + x);
        let s = if t <= 0.003_130_8 { 12.92 * t } else { 1.055 * t.powf(1.0 / 2.4) - 0.055 };
        (s * 255.0 + 0.5).clamp(0.0, 255.0) as u8
    };
    let mut out = Vec::with_capacity(values.len() / channels * 3);
    for p in values.chunks_exact(channels) {
        if channels >= 3 {
            out.extend([enc(p[0]), enc(p[1]), enc(p[2])]);
        } else {
            let g = enc(p[0]);
            out.extend([g, g, g]);
        }
    }
    out
}

/// Σ c y on the (H, W) lat-long grid of the previews: (H, W, C) f64.
pub fn reconstruct(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool, size: (usize, usize)) -> Result<Vec<f64>, String> {
    let (w, h) = size;
    let plan = ShtPlan::one_shot(RingGrid::equirect(h, w).map_err(|e| e.to_string())?, l_max, cs_phase).map_err(|e| e.to_string())?;
    let mut out = vec![0.0; w * h * channels];
    plan.synthesis(coeffs, &mut out, channels, Threads::All).map_err(|e| e.to_string())?;
    Ok(out)
}

/// Write `name` as a tone-mapped PNG of (H, W, C) values.
pub fn write_png(dir: &Path, name: &str, values: &[f64], size: (usize, usize), channels: usize, exposure: f64) -> Result<(), String> {
    let rgb = tonemap(values, channels, exposure);
    write_atomic(&dir.join(name), &png_rgb(size.0 as u32, size.1 as u32, &rgb)?)
}

/// Linear OpenEXR (f32, ZIP) of (H, W, C) values: 1 channel becomes grey RGB, more than 3
/// keep the first 3.
pub fn write_exr(dir: &Path, name: &str, values: &[f64], size: (usize, usize), channels: usize) -> Result<(), String> {
    let rgb: Vec<f32> = values
        .chunks_exact(channels)
        .flat_map(|p| if channels >= 3 { [p[0], p[1], p[2]] } else { [p[0]; 3] })
        .map(|v| v as f32)
        .collect();
    let img = ylm_io::Image::from_data(size.0, size.1, 3, rgb).map_err(|e| e.to_string())?;
    let bytes = ylm_io::exr::encode(&img, ylm_io::exr::Compression::Zip).map_err(|e| e.to_string())?;
    write_atomic(&dir.join(name), &bytes)
}

/// The report as an HTML table (rows: degree; columns: energy and relative error per channel).
pub fn report_table(r: &Report, names: &[String]) -> String {
    let c = r.channels;
    let mut s = String::from("<table><tr><th>l</th>");
    for n in names {
        s += &format!("<th>energy {n}</th>");
    }
    for n in names {
        s += &format!("<th>rel. L2 error {n} (up to l)</th>");
    }
    s += "</tr>\n";
    for l in 0..=r.l_max {
        s += &format!("<tr><td>{l}</td>");
        for ch in 0..c {
            s += &format!("<td>{:.4e}</td>", r.band_energy[l * c + ch]);
        }
        for ch in 0..c {
            s += &format!("<td>{:.4}</td>", r.relative_error[l * c + ch]);
        }
        s += "</tr>\n";
    }
    s += "</table>\n";
    let ext = |name: &str, e: &ylm_core::envmap::report::Extremes| {
        let f = |v: &[f64]| v.iter().map(|x| format!("{x:.4e}")).collect::<Vec<_>>().join(", ");
        let flag = if e.has_negative_lobes() {
            format!(" <b>negative lobes</b> on {} of the sphere", e.negative_area.iter().map(|a| format!("{:.1} %", 100.0 * a)).collect::<Vec<_>>().join(", "))
        } else {
            " (non-negative everywhere)".to_string()
        };
        format!("<p>{name}: min [{}], max [{}]{flag}</p>\n", f(&e.min), f(&e.max))
    };
    s += &ext("Reconstructed radiance", &r.radiance);
    s += &ext("Reconstructed irradiance", &r.irradiance);
    s
}
