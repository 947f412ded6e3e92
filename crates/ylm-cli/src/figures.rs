//! Figures: the real SH basis gallery, and the demo report that collects them.
//! Only drawing lives here; every value comes from `ylm_core::sh`.

use crate::output::{png_rgb, write_atomic};
use std::path::Path;
use ylm_core::{count, index, ShEval, Threads};

/// Viewing frame: the camera looks at the origin from a direction tilted 20° above the
/// x-y plane and 30° round from +x, with +z up on screen (the maths frame of CONVENTIONS.md).
fn camera() -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (el, az) = (20f64.to_radians(), 30f64.to_radians());
    let fwd = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()]; // towards the viewer
    let right = [-az.sin(), az.cos(), 0.0];
    let up = [
        fwd[1] * right[2] - fwd[2] * right[1],
        fwd[2] * right[0] - fwd[0] * right[2],
        fwd[0] * right[1] - fwd[1] * right[0],
    ];
    (fwd, right, up)
}

const POS: [f64; 3] = [0.90, 0.35, 0.15];
const NEG: [f64; 3] = [0.15, 0.45, 0.90];

/// Render the basis for l = 0..=l_max into an RGB8 image; returns (width, height, pixels).
pub fn basis_image(l_max: usize, cell: u32, radius: bool, cs_phase: bool) -> Result<(u32, u32, Vec<u8>), String> {
    if l_max > 12 {
        return Err(format!("--l-max {l_max} is too large for a gallery; use at most 12"));
    }
    if !(16..=1024).contains(&cell) {
        return Err(format!("--cell {cell} must be between 16 and 1024 pixels"));
    }
    let cols = 2 * l_max + 1;
    let (w, h) = (cell * cols as u32, cell * (l_max as u32 + 1));
    let mut img = vec![255u8; (w * h * 3) as usize];
    let (fwd, right, up) = camera();
    let c = cell as usize;
    let n = count(l_max);
    let plan = ShEval::<f64>::new(l_max, cs_phase, false).map_err(|e| e.to_string())?;
    let light = {
        let v = [0.5 * fwd[0] + 0.6 * up[0] - 0.3 * right[0], 0.5 * fwd[1] + 0.6 * up[1] - 0.3 * right[1], 0.5 * fwd[2] + 0.6 * up[2] - 0.3 * right[2]];
        let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / r, v[1] / r, v[2] / r]
    };
    if !radius {
        // Colour on the unit sphere: the same visible directions serve every cell.
        let mut dirs = Vec::new();
        let mut pix = Vec::new();
        for py in 0..c {
            for px in 0..c {
                let u = (px as f64 + 0.5) / c as f64 * 2.2 - 1.1;
                let v = 1.1 - (py as f64 + 0.5) / c as f64 * 2.2;
                let r2 = u * u + v * v;
                if r2 >= 1.0 {
                    continue;
                }
                let d = (1.0 - r2).sqrt();
                dirs.extend((0..3).map(|k| u * right[k] + v * up[k] + d * fwd[k]));
                pix.push((px, py));
            }
        }
        let mut vals = vec![0.0; pix.len() * n];
        plan.eval_xyz_into(&dirs, &mut vals, None, Threads::All).map_err(|e| e.to_string())?;
        for l in 0..=l_max {
            let peak = ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI)).sqrt();
            for m in -(l as i64)..=(l as i64) {
                let i = index(l as i64, m).map_err(|e| e.to_string())?;
                let (cx, cy) = ((m + l_max as i64) as usize * c, l * c);
                for (k, &(px, py)) in pix.iter().enumerate() {
                    let y = vals[k * n + i];
                    let t = (y.abs() / peak).min(1.0).powf(0.7);
                    let base = if y >= 0.0 { POS } else { NEG };
                    let nd = &dirs[3 * k..3 * k + 3];
                    let shade = 0.55 + 0.45 * (nd[0] * light[0] + nd[1] * light[1] + nd[2] * light[2]).max(0.0);
                    let o = (((cy + py) * w as usize) + cx + px) * 3;
                    for ch in 0..3 {
                        let col = (0.92 * (1.0 - t) + base[ch] * t) * shade;
                        img[o + ch] = (col.clamp(0.0, 1.0) * 255.0).round() as u8;
                    }
                }
            }
        }
    } else {
        // |y| as radius: ray-march each pixel against the surface r = |y(d)| / peak.
        for l in 0..=l_max {
            let peak = ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI)).sqrt();
            for m in -(l as i64)..=(l as i64) {
                let i = index(l as i64, m).map_err(|e| e.to_string())?;
                let (cx, cy) = ((m + l_max as i64) as usize * c, l * c);
                // sample a direction grid, splat points front to back by depth
                let steps = 4 * c;
                let mut depth = vec![f64::NEG_INFINITY; c * c];
                let mut dirs = Vec::with_capacity(3 * steps * steps / 2);
                for a in 0..steps / 2 {
                    let th = std::f64::consts::PI * (a as f64 + 0.5) / (steps / 2) as f64;
                    for b in 0..steps {
                        let ph = 2.0 * std::f64::consts::PI * b as f64 / steps as f64;
                        dirs.extend([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
                    }
                }
                let vals = ylm_core::eval_xyz(&dirs, l, cs_phase, Threads::All).map_err(|e| e.to_string())?;
                let nl = count(l);
                for k in 0..dirs.len() / 3 {
                    let y = vals[k * nl + i];
                    let r = y.abs() / peak;
                    let d = &dirs[3 * k..3 * k + 3];
                    let p: Vec<f64> = d.iter().map(|v| v * r).collect();
                    let (u, v, z) = (
                        p[0] * right[0] + p[1] * right[1] + p[2] * right[2],
                        p[0] * up[0] + p[1] * up[1] + p[2] * up[2],
                        p[0] * fwd[0] + p[1] * fwd[1] + p[2] * fwd[2],
                    );
                    let px = ((u + 1.1) / 2.2 * c as f64) as isize;
                    let py = ((1.1 - v) / 2.2 * c as f64) as isize;
                    if px < 0 || py < 0 || px >= c as isize || py >= c as isize {
                        continue;
                    }
                    let q = py as usize * c + px as usize;
                    if z > depth[q] {
                        depth[q] = z;
                        let base = if y >= 0.0 { POS } else { NEG };
                        let shade = 0.45 + 0.55 * (0.5 + 0.5 * z.clamp(-1.0, 1.0));
                        let o = (((cy + py as usize) * w as usize) + cx + px as usize) * 3;
                        for ch in 0..3 {
                            img[o + ch] = ((base[ch] * shade).clamp(0.0, 1.0) * 255.0).round() as u8;
                        }
                    }
                }
            }
        }
    }
    Ok((w, h, img))
}

pub fn basis_png(l_max: usize, cell: u32, radius: bool, cs_phase: bool, out: &Path) -> Result<(), String> {
    let (w, h, img) = basis_image(l_max, cell, radius, cs_phase)?;
    write_atomic(out, &png_rgb(w, h, &img)?)
}

/// The demo: what ylm can do today, as files and an HTML page that shows them.
pub fn demo(dir: &Path) -> Result<(), String> {
    let l_max = 4;
    basis_png(l_max, 120, false, true, &dir.join("basis.png"))?;
    basis_png(l_max, 120, true, true, &dir.join("basis_radius.png"))?;
    // A numerical check the report prints: orthonormality of the basis under
    // Gauss–Legendre × uniform-φ quadrature, exact for this degree.
    let lq = 16;
    let (x, wq) = ylm_core::quadrature::gauss_legendre(lq + 1);
    let nphi = 2 * lq + 1;
    let mut dirs = Vec::new();
    let mut wts = Vec::new();
    for (xi, wi) in x.iter().zip(&wq) {
        for k in 0..nphi {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / nphi as f64;
            let r = (1.0 - xi * xi).sqrt();
            dirs.extend([r * phi.cos(), r * phi.sin(), *xi]);
            wts.push(wi * 2.0 * std::f64::consts::PI / nphi as f64);
        }
    }
    let n = count(lq);
    let y = ylm_core::eval_xyz(&dirs, lq, true, Threads::All).map_err(|e| e.to_string())?;
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in i..n {
            let g: f64 = y.chunks(n).zip(&wts).map(|(r, w)| w * r[i] * r[j]).sum();
            worst = worst.max((g - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    let approx_html = approximation_section(dir)?;
    let lighting_html = lighting_section(dir)?;
    let prt_html = prt_section(dir)?;
    let texel_html = texel_section(dir)?;
    let html = format!(
        r#"<!doctype html>
<html><head><meta charset="utf-8"><title>ylm demo</title>
<style>body{{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}}img{{max-width:100%}}code{{background:#eee;padding:0 .2em}}</style></head>
<body>
<h1>ylm {version} — demo</h1>
<p>ylm turns functions on the sphere into a few spherical-harmonic coefficients and back.
This report shows what exists today: the real spherical harmonics y<sub>l</sub><sup>m</sup> of any degree
(orthonormal, Condon–Shortley phase on, index <code>i = l(l+1)+m</code>; see docs/CONVENTIONS.md).
The sections below project an embedded HDR sky onto SH lighting, then light a scene with it through
precomputed radiance transfer (shading as a dot product per pixel).</p>
<h2>The real SH basis, l = 0..{l_max}</h2>
<p>One row per degree l, one sphere per order m = −l..l (left to right). Warm: positive, cool: negative;
colour strength is |y| relative to its largest value √((2l+1)/4π).</p>
<img src="basis.png" alt="real SH basis on spheres">
<h2>The same basis as |y| radius plots</h2>
<img src="basis_radius.png" alt="real SH basis as polar plots">
<h2>Orthonormality, checked now</h2>
<p>Gram matrix of all {n} harmonics up to l = {lq} under Gauss–Legendre × uniform-φ quadrature
({nq} directions, exact at this degree): max |G − I| = {worst:.2e}.</p>
{lighting_html}
{prt_html}
{texel_html}
{approx_html}
</body></html>
"#,
        version = env!("CARGO_PKG_VERSION"),
        nq = wts.len(),
    );
    write_atomic(&dir.join("index.html"), html.as_bytes())?;
    println!("wrote {}", dir.join("index.html").display());
    println!("orthonormality to l = {lq}: max |G - I| = {worst:.2e}");
    Ok(())
}

/// The demo's function-approximation section: G(x) = sin(3x)·e^(−x) on [0, 2] in each 1D
/// basis (figures as SVG files), and a table and plot of the L2 error against n.
fn approximation_section(dir: &Path) -> Result<String, String> {
    use crate::approx::{approximate, figure, make_space, write_figure, BasisKind};
    use crate::chart::{palette, Figure, Panel, Series};
    let src = "sin(3*x)*exp(-x)";
    let expr = crate::expr::Expr::parse(src, &["x"]).map_err(|e| e.to_string())?;
    let kinds = [BasisKind::Box, BasisKind::Tent, BasisKind::Bspline, BasisKind::Legendre, BasisKind::Chebyshev];
    let mut figs = String::new();
    for kind in kinds {
        let ap = approximate(make_space(kind, 8, 0.0, 2.0, 0)?, &expr)?;
        let name = format!("approx_{}.svg", format!("{kind:?}").to_lowercase());
        let title = format!("{} basis, n = 8: L2 error {:.3e}", kind.label(), ap.absolute);
        write_figure(&figure(&ap, &expr, src, &title, 760, 480)?, &dir.join(&name))?;
        figs.push_str(&format!("<figure><img src=\"{name}\" alt=\"{} approximation\"></figure>\n", kind.label()));
    }
    let ns = [4i64, 6, 8, 12, 16, 24, 32];
    let mut rows = String::new();
    let mut series = Vec::new();
    for (k, kind) in kinds.into_iter().enumerate() {
        let mut errs = Vec::new();
        for &n in &ns {
            errs.push(approximate(make_space(kind, n, 0.0, 2.0, 0)?, &expr)?.relative);
        }
        rows.push_str(&format!(
            "<tr><td>{}</td>{}</tr>\n",
            kind.label(),
            errs.iter().map(|e| format!("<td>{e:.2e}</td>")).collect::<String>()
        ));
        series.push(Series {
            label: kind.label().into(),
            x: ns.iter().map(|&n| n as f64).collect(),
            y: errs.iter().map(|e| e.max(1e-17).log10()).collect(),
            color: palette(k),
            width: 1.8,
            dashed: false,
        });
    }
    let conv = Figure {
        width: 760,
        height: 420,
        title: "relative L2 error against n (log10)".into(),
        panels: vec![Panel { title: String::new(), x_label: "n".into(), y_label: "log10 relative error".into(), series, y_range: None, height_weight: 1.0 }],
    };
    write_figure(&conv, &dir.join("approx_convergence.svg"))?;
    let header: String = ns.iter().map(|n| format!("<th>n = {n}</th>")).collect();
    Ok(format!(
        r#"<h2>Function approximation in a basis</h2>
<p>G(x) = sin(3x)·e<sup>−x</sup> on [0, 2] approximated as Σ c<sub>i</sub>B<sub>i</sub>(x): the coefficients minimise
the L2 error by solving the Gram system B c = b with B<sub>ij</sub> = ⟨B<sub>i</sub>|B<sub>j</sub>⟩ and b<sub>i</sub> = ⟨G|B<sub>i</sub>⟩
(for the orthonormal Legendre basis, c = b). Grey: the scaled basis functions c<sub>i</sub>B<sub>i</sub>, which sum to the
dashed approximation; the panel below is the error. Reproduce with
<code>ylm approx --basis tent --n 8 --function "{src}" --domain 0,2 -o approx.png</code>.</p>
{figs}<h3>Relative L2 error against the number of basis functions</h3>
<table border="1" cellpadding="4" style="border-collapse:collapse"><tr><th>basis</th>{header}</tr>
{rows}</table>
<img src="approx_convergence.svg" alt="convergence">
<p>Piecewise bases converge algebraically (box ~ n<sup>−1</sup>, tent ~ n<sup>−2</sup>, cubic B-spline ~ n<sup>−4</sup>);
the polynomial bases converge faster than any power of n for this smooth G, until rounding (~10<sup>−15</sup>).</p>
"#
    ))
}

/// The demo's lighting section: the embedded procedural sky (`ylm_core::envmap::sky`),
/// projected at several l_max with the report's errors, its reconstructions and its
/// irradiance, and the time each step took.
fn lighting_section(dir: &Path) -> Result<String, String> {
    use crate::preview;
    use std::time::Instant;
    use ylm_core::envmap::{self, report, sky::Sky, Layout, NanPolicy};
    let (w, h) = (512usize, 256usize);
    let sky = Sky::default();
    let t0 = Instant::now();
    let img = sky.latlong(w, h);
    let t_render = t0.elapsed().as_secs_f64();
    let image = ylm_io::Image::from_data(w, h, 3, img.clone()).map_err(|e| e.to_string())?;
    let hdr = ylm_io::hdr::encode(&image).map_err(|e| e.to_string())?;
    write_atomic(&dir.join("sky.hdr"), &hdr)?;
    let exposure = preview::auto_exposure(&img, 3);
    let orig: Vec<f64> = img.iter().map(|&v| v as f64).collect();
    preview::write_png(dir, "sky.png", &orig, (w, h), 3, exposure)?;
    let energy = report::image_energy(&img, w, h, 3, Layout::LatLong).map_err(|e| e.to_string())?;
    let mut rows = String::new();
    let mut figs = String::new();
    for l_max in [2usize, 4, 8, 16] {
        let t = Instant::now();
        let c = envmap::project(&img, w, h, 3, Layout::LatLong, l_max, true, NanPolicy::Error, Threads::All).map_err(|e| e.to_string())?;
        let t_proj = t.elapsed().as_secs_f64();
        let r = report::report(&c, &c, &energy, l_max, true).map_err(|e| e.to_string())?;
        let rec = preview::reconstruct(&c, l_max, 3, true, (w, h))?;
        let name = format!("sky_l{l_max}.png");
        preview::write_png(dir, &name, &rec, (w, h), 3, exposure)?;
        // irradiance, de-ringed by the smallest Sloan window that keeps it ≥ 0 (--window auto)
        let kernel = ylm_core::convolution::ZonalKernel::clamped_cosine(l_max);
        let irr_raw = kernel.apply_to(&c, l_max, 3).map_err(|e| e.to_string())?;
        let lambda = ylm_core::window::deringing_lambda(&irr_raw, l_max, 3, true).map_err(|e| e.to_string())?;
        let mut irr = irr_raw.clone();
        ylm_core::window::Window::Sloan(lambda).apply(&mut irr, l_max, 3).map_err(|e| e.to_string())?;
        irr.iter_mut().for_each(|v| *v /= std::f64::consts::PI);
        let irr_img = preview::reconstruct(&irr, l_max, 3, true, (w, h))?;
        let irr_f32: Vec<f32> = irr_img.iter().map(|&v| v as f32).collect();
        let irr_name = format!("sky_irradiance_l{l_max}.png");
        preview::write_png(dir, &irr_name, &irr_img, (w, h), 3, preview::auto_exposure(&irr_f32, 3))?;
        let err = r.relative_error[l_max * 3 + 1];
        rows += &format!(
            "<tr><td>{l_max}</td><td>{}</td><td>{err:.4}</td><td>{:.3e}</td><td>{:.3e}</td><td>{lambda:.3e}</td><td>{:.2}</td></tr>\n",
            (l_max + 1) * (l_max + 1),
            r.radiance.min[1],
            r.irradiance.min[1],
            t_proj * 1e3
        );
        figs += &format!(
            "<figure><img src=\"{name}\"><figcaption>radiance, l_max = {l_max}</figcaption></figure>\
             <figure><img src=\"{irr_name}\"><figcaption>irradiance / π, l_max = {l_max}, Sloan window λ = {lambda:.2e} (own exposure)</figcaption></figure>\n"
        );
    }
    let sun = sky.sun_power();
    Ok(format!(
        r#"<h2>Environment lighting: the embedded sky</h2>
<p>A procedural HDR sky made by ylm (<code>ylm_core::envmap::sky</code>, written to <code>sky.hdr</code>, {w}×{h} lat-long,
rendered in {t_render:.2} s): a sun of radius {rs:.1}° {ratio:.0}× brighter than the zenith, a sky gradient and a ground.
Its projection is pixel-exact (each y<sub>l</sub><sup>m</sup> integrated over each pixel). Try <code>ylm light sky.hdr -o light --window auto</code>.</p>
<style>figure{{display:inline-block;width:48%;margin:.5%}}td,th{{padding:.1em .6em;text-align:right}}</style>
<figure><img src="sky.png"><figcaption>the sky (tone-mapped, exposure {exposure:.2e}); the sun's power {sun:.4e} (G)</figcaption></figure>
<table><tr><th>l_max</th><th>coefficients</th><th>rel. L2 error (G)</th><th>min radiance (G)</th><th>min irradiance (G)</th><th>auto de-ringing λ</th><th>projection (ms)</th></tr>
{rows}</table>
{figs}
<p>A sun this bright needs many bands: the radiance rings (negative lobes, the relative error stays near 1) at every
l_max shown. The irradiance is smooth — its coefficients fall like l<sup>−5/2</sup>, the point of Ramamoorthi &amp;
Hanrahan's 9 numbers — but the truncated clamped cosine itself dips below zero opposite a dominant light, so the raw
irradiance is slightly negative there; the smallest Sloan window that removes it (λ, as <code>--window auto</code>)
is applied to the irradiance maps shown.</p>
"#,
        rs = sky.sun_radius.to_degrees(),
        ratio = sky.sun_radiance[1] / sky.radiance([0.0, 0.0, 1.0])[1],
        sun = sun[1],
    ))
}

/// The embedded sky as an RGB light (n, 3) at `l_max`, projected from a `width` × width/2
/// lat-long image and Hanning-windowed against the sun's ringing (the demo's PRT light).
fn sky_light(l_max: usize, width: usize) -> Result<Vec<f64>, String> {
    use ylm_core::envmap::{self, sky::Sky, Layout, NanPolicy};
    let (w, h) = (width, width / 2);
    let sky = Sky::default().latlong(w, h);
    let mut light = envmap::project(&sky, w, h, 3, Layout::LatLong, l_max, true, NanPolicy::Error, Threads::All).map_err(|e| e.to_string())?;
    ylm_core::window::Window::Hanning.apply(&mut light, l_max, 3).map_err(|e| e.to_string())?;
    Ok(light)
}

/// A +z-up pinhole camera at distance `dist` from `target`, at azimuth `az` and elevation
/// `el` (radians), looking at it with a vertical field of view `fov` (degrees); and its eye.
fn orbit_camera(target: [f64; 3], az: f64, el: f64, dist: f64, fov: f64) -> Result<([f64; 3], ylm_render::Camera), String> {
    let eye = [target[0] + dist * el.cos() * az.cos(), target[1] + dist * el.cos() * az.sin(), target[2] + dist * el.sin()];
    Ok((eye, ylm_render::Camera::look_at(eye, target, [0.0, 0.0, 1.0], fov).map_err(|e| e.to_string())?))
}

/// The demo's per-texel section: a ball over a coarse ground
/// (`ylm_render::scene::texel_demo_scene`), baked interreflected per vertex and per texel of
/// a UV atlas, shaded side by side under the sky, so the contact shadow the ground's few
/// vertices cannot hold shows in the texels.
fn texel_section(dir: &Path) -> Result<String, String> {
    use crate::render::{mesh_exposure, write_image};
    use std::time::Instant;
    use ylm_render::shading::{self, Background, TraceOptions};
    use ylm_render::{Albedo, BakeControl, Bvh, TexelAtlas, TexelTransfer, TransferKind, TransferOptions, TransferPlan};
    let e = |e: ylm_render::RenderError| e.to_string();
    let (l_max, rays, bounces, size) = (6usize, 1024usize, 1usize, 192usize);
    let n = (l_max + 1) * (l_max + 1);
    let light: Vec<f32> = sky_light(l_max, 256)?.iter().map(|&v| v as f32).collect();
    let scene = ylm_render::scene::texel_demo_scene();
    let opts = TransferOptions { l_max, cs_phase: true, n_samples: rays, offset: 1e-4, albedo: Albedo::PerVertexChannels { channels: 3, values: scene.colour_flat() } };
    let plan = TransferPlan::new(&scene.mesh, &opts).map_err(e)?;
    let ctl = BakeControl::default();
    let kind = TransferKind::Interreflected { bounces };
    let t = Instant::now();
    let vertex = plan.bake(kind, &ctl).map_err(e)?;
    let t_vertex = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let atlas = TexelAtlas::new(&scene.mesh, size, size, 2).map_err(e)?;
    let texel_rows = plan.bake_points(atlas.points(), kind, &ctl).map_err(e)?;
    let values = atlas.image(&texel_rows, n * 3).map_err(e)?;
    let texels = TexelTransfer::new(size, size, n, 3, values).map_err(e)?;
    let t_texel = t.elapsed().as_secs_f64();
    let uvs = scene.mesh.uvs.as_ref().ok_or("the texel demo scene has texture coordinates")?;
    let (w, h) = (480usize, 300usize);
    let bvh = Bvh::new(&scene.mesh.positions, &scene.mesh.triangles).map_err(e)?;
    let (az, el, dist) = (-60f64.to_radians(), 28f64.to_radians(), 5.2);
    let target = [0.0, 0.0, 0.35];
    let (_, cam) = orbit_camera(target, az, el, dist, 45.0)?;
    let topts = TraceOptions { width: w, height: h, supersample: 2, background: Background::Light, cs_phase: true, threads: Threads::All };
    let per_vertex = shading::trace_channels(&bvh, &scene.mesh.triangles, &vertex, n, 3, &cam, &topts).map_err(e)?;
    let per_texel = shading::trace_texels(&bvh, uvs, &texels, None, &cam, &topts).map_err(e)?;
    let rgb_v = shading::shade(&per_vertex, &light, 3, Threads::All).map_err(e)?;
    let rgb_t = shading::shade(&per_texel, &light, 3, Threads::All).map_err(e)?;
    let x = mesh_exposure(&rgb_t, &per_texel.coverage, 3);
    write_image(&dir.join("texels_vertex.png"), &rgb_v, w, h, 3, x)?;
    write_image(&dir.join("texels_texel.png"), &rgb_t, w, h, 3, x)?;
    let nv = plan.n_vertices();
    Ok(format!(
        r#"<h2>Transfer per texel: shadows finer than the mesh</h2>
<p>Per-vertex transfer can only change from one vertex to the next. Here a red ball hovers over a ground of 4 × 4 cells
({nv} vertices in all, most of them the ball's): its contact shadow falls between the ground's vertices, which can
only smear it over the cells around them (left). Baking the same
transfer at the {p} texels of a {size}×{size} atlas over the mesh's texture coordinates (a light-map bake: each texel's point
and interpolated normal, {rays} directions, {bounces} bounce gathered from the vertex passes) keeps it (right); shading is the
same dot product per pixel, with the transfer looked up bilinearly at each hit's (u, v). Both under the sky at
l_max = {l_max}, Hanning window, one exposure.
Reproduce with <code>ylm prt MESH --texels 512 --mode interreflected -o transfer.npz</code> on a mesh with UVs and
<code>ylm render MESH --transfer transfer.npz --light sky.hdr -o frame.png</code> (<code>--per-vertex</code> for the left image).</p>
<style>.tx td img{{width:100%}}</style>
<table class="tx"><tr><th>per vertex ({nv} transfer vectors, {t_vertex:.2} s)</th><th>per texel ({p} transfer vectors, {t_texel:.2} s)</th></tr>
<tr><td><img src="texels_vertex.png" alt="per-vertex transfer: the contact shadow is smeared over the ground cells"></td><td><img src="texels_texel.png" alt="per-texel transfer: the contact shadow is kept"></td></tr></table>
"#,
        p = atlas.points().len(),
    ))
}

/// The demo's precomputed-radiance-transfer section: the procedural scene
/// (`ylm_render::scene::demo_scene`) baked unshadowed, shadowed and interreflected, ray cast
/// once per mode, and shaded under the sky at several rotations, with the time of each step.
fn prt_section(dir: &Path) -> Result<String, String> {
    use crate::render::{about_up, mesh_exposure, write_image};
    use std::time::Instant;
    use ylm_core::rotation::Rotation;
    use ylm_render::shading::{self, Background, TraceOptions};
    use ylm_render::{Albedo, BakeControl, Bvh, TransferKind, TransferOptions, TransferPlan};
    let e = |e: ylm_render::RenderError| e.to_string();
    let (l_max, rays, bounces) = (8usize, 256usize, 2usize);
    let n = (l_max + 1) * (l_max + 1);
    // the light: the embedded sky at l_max, Hanning-windowed against the sun's ringing
    let t = Instant::now();
    let light = sky_light(l_max, 512)?;
    let t_light = t.elapsed().as_secs_f64();
    // the scene and its transfer
    let t = Instant::now();
    let scene = ylm_render::scene::demo_scene();
    let opts = TransferOptions { l_max, cs_phase: true, n_samples: rays, offset: 1e-4, albedo: Albedo::PerVertexChannels { channels: 3, values: scene.colour_flat() } };
    let plan = TransferPlan::new(&scene.mesh, &opts).map_err(e)?;
    let t_plan = t.elapsed().as_secs_f64();
    let ctl = BakeControl::default();
    let t = Instant::now();
    let unshadowed = plan.bake(TransferKind::Unshadowed, &ctl).map_err(e)?;
    let t_unsh = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let passes = plan.bake_passes(TransferKind::Interreflected { bounces }, &ctl).map_err(e)?;
    let t_passes = t.elapsed().as_secs_f64();
    let shadowed = passes[0].clone();
    let inter = ylm_render::transfer::sum_passes(&passes);
    let nv = plan.n_vertices();
    // the views: trace once per mode, shade once per light rotation
    let (w, h) = (560usize, 360usize);
    let bvh = Bvh::new(&scene.mesh.positions, &scene.mesh.triangles).map_err(e)?;
    let (az, el, dist) = (35f64.to_radians(), 24f64.to_radians(), 7.0);
    let target = [0.0, 0.2, 0.45];
    let (eye, cam) = orbit_camera(target, az, el, dist, 40.0)?;
    let topts = TraceOptions { width: w, height: h, supersample: 2, background: Background::Light, cs_phase: true, threads: Threads::All };
    // glossy: shadowed transfer matrices at l_max 4 (one channel: shadowing has no colour),
    // turned into this camera's transfer vectors and added, × k_s, to the interreflected
    // diffuse transfer (the light's bands above 4 meet zeros there)
    let t = Instant::now();
    let (l_gloss, ks, shininess) = (4usize, 0.35, 6.0);
    let n_gloss = (l_gloss + 1) * (l_gloss + 1);
    let gplan = TransferPlan::new(&scene.mesh, &TransferOptions { l_max: l_gloss, albedo: Albedo::Uniform(1.0), ..opts.clone() }).map_err(e)?;
    let glossy = gplan.bake_glossy(TransferKind::Shadowed, &ctl).map_err(e)?;
    let lobe = ylm_core::convolution::ZonalKernel::phong(shininess, l_gloss, true).map_err(|e| e.to_string())?;
    let view = shading::glossy_view_transfer(&glossy, 1, &scene.mesh.positions, gplan.normals(), eye, lobe.a_hat(), true, Threads::All).map_err(e)?;
    let mut shiny = inter.clone();
    for v in 0..nv {
        for j in 0..n_gloss {
            shiny[(v * n + j) * 3..(v * n + j + 1) * 3].iter_mut().for_each(|s| *s += ks * view[v * n_gloss + j]);
        }
    }
    let t_glossy = t.elapsed().as_secs_f64();
    let rotations = [0.0f64, 90.0, 180.0, 270.0];
    let modes: [(&str, &str, &[f64]); 4] =
        [("unshadowed", "unshadowed", &unshadowed), ("shadowed", "shadowed", &shadowed), ("interreflected", "interreflected", &inter), ("interreflected + glossy", "glossy", &shiny)];
    let mut exposure = None;
    let mut grid = String::new();
    let (mut t_trace, mut t_shade) = (0.0, 0.0);
    for (name, slug, transfer) in modes {
        let t = Instant::now();
        let image = shading::trace_channels(&bvh, &scene.mesh.triangles, transfer, n, 3, &cam, &topts).map_err(e)?;
        t_trace += t.elapsed().as_secs_f64();
        grid += &format!("<tr><th>{name}</th>");
        for deg in rotations {
            let t = Instant::now();
            let rot = Rotation::from_matrix(about_up("+Z", deg), l_max, true).map_err(|e| e.to_string())?;
            let l: Vec<f32> = rot.apply(&light, 3, Threads::All).map_err(|e| e.to_string())?.iter().map(|&v| v as f32).collect();
            let rgb = shading::shade(&image, &l, 3, Threads::All).map_err(e)?;
            t_shade += t.elapsed().as_secs_f64();
            let x = *exposure.get_or_insert_with(|| mesh_exposure(&rgb, &image.coverage, 3));
            let file = format!("scene_{slug}_{:03}.png", deg as i64);
            write_image(&dir.join(&file), &rgb, w, h, 3, x)?;
            grid += &format!("<td><img src=\"{file}\" alt=\"{name}, light turned {deg}°\"></td>");
        }
        grid += "</tr>\n";
    }
    let frames = (modes.len() * rotations.len()) as f64;
    let traced = (modes.len() * w * h * 4) as f64;
    let head: String = rotations.iter().map(|d| format!("<th>light turned {d}°</th>")).collect();
    Ok(format!(
        r#"<h2>Precomputed radiance transfer: the reflection equation as a dot product</h2>
<p>A procedural scene ({nv} vertices, {nf} triangles: a red sphere, a blue torus and a white box on a grey ground)
lit by the sky above, projected to l_max = {l_max} ({n} coefficients) with a Hanning window against the sun's ringing.
Each vertex v stores a transfer vector T<sub>v</sub> (Sloan, Kautz &amp; Snyder 2002) and its exit radiance is
B<sub>v,c</sub> = Σ<sub>i</sub> T<sub>v,i,c</sub> L<sub>i,c</sub> for each colour channel c (the albedo is RGB, so T is too): <b>unshadowed</b> T is the clamped cosine turned to the normal
(closed form, no rays), <b>shadowed</b> T adds visibility ({rays} Fibonacci directions per vertex, BVH ray casts),
<b>interreflected</b> T adds {bounces} bounces of light between the surfaces, channel by channel, so light
reflected by the red sphere reddens the ground beside it (colour bleeding). Each image is ray cast once; turning the
light is a rotation of its {n} coefficients and one dot product per pixel, never a new bake. <b>Glossy</b> adds
k<sub>s</sub> = {ks} times a Phong lobe (exponent {shininess}) about the mirrored view direction, over the light that reaches
each vertex: a transfer <i>matrix</i> M<sub>v</sub> per vertex (l_max = {l_gloss}, shadowed) gives that light's coefficients
M<sub>v</sub>L (Sloan et al. 2002, §6); for a fixed camera it folds into one more transfer vector, so the highlights follow the light
as it turns and stay dark where the light is blocked (<code>ylm prt --glossy</code>, <code>ylm render --specular</code>).
Reproduce on any mesh with <code>ylm prt MESH --mode interreflected --albedo 0.8,0.5,0.3 -o transfer.npz</code> and
<code>ylm render MESH --transfer transfer.npz --light sky.hdr --rotate 0,90,180,270 -o frame.png</code>.</p>
<style>.prt td img{{width:100%}}.prt td,.prt th{{padding:2px}}</style>
<table class="prt"><tr><th></th>{head}</tr>
{grid}</table>
<table><tr><th>step</th><th>time</th></tr>
<tr><td>sky projected to l_max = {l_max}, Hanning window</td><td>{t_light:.3} s</td></tr>
<tr><td>transfer plan (BVH, {rays} directions, SH table)</td><td>{t_plan:.3} s</td></tr>
<tr><td>unshadowed transfer (closed form)</td><td>{t_unsh:.3} s</td></tr>
<tr><td>shadowed + {bounces} interreflection passes ({mrays:.2} M directions/s)</td><td>{t_passes:.2} s</td></tr>
<tr><td>glossy transfer matrices (V × {n_gloss} × {n_gloss}, shadowed) and this view's vectors</td><td>{t_glossy:.2} s</td></tr>
<tr><td>ray casting {traced_m:.1} M primary rays ({w}×{h}, 2×2 per pixel, {n_modes} modes)</td><td>{t_trace:.2} s</td></tr>
<tr><td>shading: rotate the light + dot product per pixel</td><td>{shade_ms:.1} ms per image</td></tr></table>
"#,
        nf = scene.mesh.n_triangles(),
        mrays = (nv * rays * (1 + bounces)) as f64 / t_passes.max(1e-9) / 1e6,
        traced_m = traced / 1e6,
        n_modes = modes.len(),
        shade_ms = 1e3 * t_shade / frames,
    ))
}
