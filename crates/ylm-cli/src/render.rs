//! `ylm render`: a mesh with baked transfer, lit by an environment map or SH coefficients,
//! ray cast to PNG / PFM / HDR images; the light (not the transfer) is rotated.
//!
//! A transfer baked with `ylm prt --glossy` also shades a glossy lobe: for each camera
//! position the glossy matrices become that view's transfer vectors
//! (`ylm_render::shading::glossy_view_transfer`, a normalised Phong lobe of exponent
//! `--shininess` about the mirrored view direction), which are added × `--specular` to the
//! diffuse transfer before the image is traced; every light rotation is then still one dot
//! product per pixel. The glossy part is shaded per vertex and interpolated across each
//! triangle (as Sloan et al. 2002 did), so highlights need a finely tessellated mesh.

use crate::coefficients::CoefficientsFile;
use crate::preview;
use std::path::{Path, PathBuf};
use std::time::Instant;
use ylm_core::rotation::Rotation;
use ylm_core::Threads;
use ylm_io::npy::NpyData;
use ylm_render::shading::{self, Background, TraceOptions, TransferImage};
use ylm_render::transfer::MAX_CHANNELS;
use ylm_render::{Bvh, Camera};

/// ylm (x, y, z) = engine (x, −z, y): the y-up frame is ylm's turned by this matrix
/// (as `ylm light --up y`).
pub const Z_TO_Y: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]];

/// A transfer.npz, read and checked.
pub struct Transfer {
    pub l_max: usize,
    pub n: usize,
    /// C: 1 for a (V, n) transfer (one for all light channels), else (V, n, C) (a coloured
    /// albedo)
    pub channels: usize,
    /// (V, n) or (V, n, C)
    pub transfer: Vec<f64>,
    /// `glossy` (V, n, n) or (V, n, n, C), when baked with `ylm prt --glossy`
    pub glossy: Option<Vec<f64>>,
    /// `texel_transfer` (H, W, n[, C]), when baked with `ylm prt --texels`
    pub texels: Option<ylm_render::TexelTransfer>,
    /// (V, 3): the normals the bake used (for the reflected view direction)
    pub normals: Vec<[f64; 3]>,
    /// (V, 3)
    pub vertices: Vec<[f64; 3]>,
    /// (F, 3)
    pub triangles: Vec<[u32; 3]>,
    pub cs_phase: bool,
    /// "+Y" or "+Z"
    pub up: String,
}

fn f64s(a: &ylm_io::npy::NpyArray, what: &str) -> Result<Vec<f64>, String> {
    match &a.data {
        NpyData::F64(v) => Ok(v.clone()),
        NpyData::F32(v) => Ok(v.iter().map(|&x| x as f64).collect()),
        _ => Err(format!("{what}: expected a float array")),
    }
}

impl Transfer {
    pub fn read(path: &Path) -> Result<Transfer, String> {
        let npz = ylm_io::npz::read(path).map_err(|e| e.to_string())?;
        let at = |name: &str| npz.require(name).map_err(|e| format!("{}: {e}", path.display()));
        let conv = match &at("conventions")?.data {
            NpyData::Str(s) if s.len() == 1 => serde_json::from_str::<serde_json::Value>(&s[0]).map_err(|e| format!("{}: conventions: {e}", path.display()))?,
            _ => return Err(format!("{}: conventions: expected a JSON string", path.display())),
        };
        let l_max = match &at("l_max")?.data {
            NpyData::I64(v) if v.len() == 1 && v[0] >= 0 && (v[0] as usize) <= ylm_core::MAX_L_MAX => v[0] as usize,
            d => return Err(format!("{}: l_max: expected one integer in 0..={}, got {d:?}", path.display(), ylm_core::MAX_L_MAX)),
        };
        let n = (l_max + 1) * (l_max + 1);
        let t = at("transfer")?;
        let channels = match t.shape[..] {
            [_, k] if k == n => 1,
            [_, k, c] if k == n && (1..=MAX_CHANNELS).contains(&c) => c,
            _ => return Err(format!("{}: transfer has shape {:?}; expected (V, {n}) or (V, {n}, C) with C in 1..={MAX_CHANNELS} for l_max = {l_max}", path.display(), t.shape)),
        };
        let nv = t.shape[0];
        let transfer = f64s(t, "transfer")?;
        let v = at("vertices")?;
        if v.shape != [nv, 3] {
            return Err(format!("{}: vertices has shape {:?}; expected ({nv}, 3)", path.display(), v.shape));
        }
        let vertices = f64s(v, "vertices")?.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let nr = at("normals")?;
        if nr.shape != [nv, 3] {
            return Err(format!("{}: normals has shape {:?}; expected ({nv}, 3)", path.display(), nr.shape));
        }
        let normals = f64s(nr, "normals")?.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let glossy = match npz.get("glossy") {
            None => None,
            Some(g) => {
                let want: Vec<usize> = if channels == 1 { vec![nv, n, n] } else { vec![nv, n, n, channels] };
                if g.shape != want {
                    return Err(format!("{}: glossy has shape {:?}; expected {want:?} for this transfer", path.display(), g.shape));
                }
                Some(f64s(g, "glossy")?)
            }
        };
        let texels = match npz.get("texel_transfer") {
            None => None,
            Some(a) => {
                let ok = match a.shape[..] {
                    [_, _, k] => k == n && channels == 1,
                    [_, _, k, c] => k == n && c == channels && channels > 1,
                    _ => false,
                };
                if !ok || a.shape[0] == 0 || a.shape[1] == 0 {
                    let want = if channels == 1 { format!("(H, W, {n})") } else { format!("(H, W, {n}, {channels})") };
                    return Err(format!("{}: texel_transfer has shape {:?}; expected {want} for this transfer", path.display(), a.shape));
                }
                let v: Vec<f32> = match &a.data {
                    NpyData::F32(v) => v.clone(),
                    NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
                    _ => return Err(format!("{}: texel_transfer: expected a float array", path.display())),
                };
                Some(ylm_render::TexelTransfer::new(a.shape[1], a.shape[0], n, channels, v).map_err(|e| format!("{}: texel_transfer: {e}", path.display()))?)
            }
        };
        let tr = at("triangles")?;
        let triangles: Vec<[u32; 3]> = match &tr.data {
            NpyData::I64(ix) if tr.shape.len() == 2 && tr.shape[1] == 3 => {
                if let Some(bad) = ix.iter().find(|&&i| i < 0 || i as usize >= nv) {
                    return Err(format!("{}: triangles: index {bad} outside 0..{nv}", path.display()));
                }
                ix.chunks_exact(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect()
            }
            _ => return Err(format!("{}: triangles: expected an (F, 3) int64 array", path.display())),
        };
        let cs_phase = conv.get("cs_phase").and_then(|v| v.as_bool()).unwrap_or(true);
        let up = conv.get("up").and_then(|v| v.as_str()).unwrap_or("+Z").to_string();
        if up != "+Y" && up != "+Z" {
            return Err(format!("{}: conventions.up is {up:?}; expected \"+Y\" or \"+Z\"", path.display()));
        }
        Ok(Transfer { l_max, n, channels, transfer, glossy, texels, normals, vertices, triangles, cs_phase, up })
    }
}

/// Flip coefficients between the two Condon–Shortley conventions: (−1)^m on every m ≠ 0.
pub fn flip_cs_phase(c: &mut [f64], l_max: usize, channels: usize) {
    for l in 0..=l_max {
        for m in -(l as i64)..=l as i64 {
            if m.rem_euclid(2) == 1 {
                let i = (l * (l + 1)) as i64 + m;
                let i = i as usize;
                c[i * channels..(i + 1) * channels].iter_mut().for_each(|v| *v = -*v);
            }
        }
    }
}

/// The light for a transfer: an image (projected here) or a coefficients.json (checked and
/// converted to the transfer's degree, phase and frame). Returns (n, C) and C.
pub fn load_light(path: &Path, t: &Transfer, notes: &mut Vec<String>) -> Result<(Vec<f64>, usize), String> {
    let is_json = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let (mut coeffs, l_in, c, cs_in, up_in) = if is_json {
        let f = CoefficientsFile::read(path)?;
        let quantity = f.conventions.get("quantity").and_then(|q| q.as_str()).unwrap_or("radiance");
        if quantity != "radiance" {
            return Err(format!(
                "{}: conventions.quantity is {quantity:?}; transfer turns radiance into exit radiance, so expected \"radiance\" (run ylm light without --irradiance)",
                path.display()
            ));
        }
        let cs = f.cs_phase(notes)?;
        let up = f.conventions.get("up").and_then(|u| u.as_str()).unwrap_or("+Z").to_string();
        if up != "+Y" && up != "+Z" {
            return Err(format!("{}: conventions.up is {up:?}; expected \"+Y\" or \"+Z\"", path.display()));
        }
        let c = f.n_channels();
        (f.coefficients, f.l_max, c, cs, up)
    } else {
        let (img, layout) = crate::light::read_environment(path, crate::light::LayoutArg::Auto)?;
        let c = ylm_core::envmap::project(&img.data, img.width, img.height, img.channels, layout, t.l_max, t.cs_phase, ylm_core::envmap::NanPolicy::Error, Threads::All)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        (c, t.l_max, img.channels, t.cs_phase, "+Z".to_string())
    };
    if c > 4 {
        return Err(format!("{}: {c} channels; expected at most 4", path.display()));
    }
    // degree: truncate or pad with zeros
    let n_in = (l_in + 1) * (l_in + 1);
    if l_in != t.l_max {
        notes.push(format!("light l_max = {l_in}, transfer l_max = {}: {}", t.l_max, if l_in > t.l_max { "higher bands dropped" } else { "missing bands taken as 0" }));
        let mut out = vec![0.0; t.n * c];
        let k = n_in.min(t.n) * c;
        out[..k].copy_from_slice(&coeffs[..k]);
        coeffs = out;
    }
    if cs_in != t.cs_phase {
        flip_cs_phase(&mut coeffs, t.l_max, c);
        notes.push("light converted to the transfer's Condon–Shortley convention".into());
    }
    if up_in != t.up {
        let m = if t.up == "+Y" { Z_TO_Y } else { transpose(Z_TO_Y) };
        coeffs = Rotation::from_matrix(m, t.l_max, t.cs_phase).and_then(|r| r.apply(&coeffs, c, Threads::All)).map_err(|e| e.to_string())?;
        notes.push(format!("light turned from {up_in} up to the mesh's {} up", t.up));
    }
    Ok((coeffs, c))
}

fn transpose(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[j][i]))
}

/// The rotation by `deg` degrees about the frame's up axis (active, counter-clockwise seen
/// from above).
pub fn about_up(up: &str, deg: f64) -> [[f64; 3]; 3] {
    let a = deg.to_radians();
    if up == "+Y" {
        ylm_core::rotation::ry(a)
    } else {
        ylm_core::rotation::rz(a)
    }
}

pub struct Options {
    pub transfer: PathBuf,
    pub light: PathBuf,
    pub rotate: Vec<f64>,
    pub turntable: usize,
    pub azimuth: f64,
    pub elevation: f64,
    pub fov: f64,
    pub size: (usize, usize),
    pub supersample: usize,
    pub exposure: Option<f64>,
    pub background: Background,
    /// Specular reflectance $k_s$ of a glossy transfer (None: 0.5 when it has one).
    pub specular: Option<f64>,
    /// Phong exponent p of the normalised glossy lobe.
    pub shininess: f64,
    /// Shade the vertex transfer even where the npz has per-texel transfer.
    pub per_vertex: bool,
}

/// The glossy part of a view: $k_s$ and the normalised Phong lobe's factors $\hat g_l$.
struct Gloss<'a> {
    matrices: &'a [f64],
    ks: f64,
    lobe: Vec<f64>,
}

pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("--size {s:?}: expected WIDTHxHEIGHT, e.g. 960x540"))?;
    let p = |v: &str| v.trim().parse::<usize>().ok().filter(|&v| (1..=16384).contains(&v));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("--size {s:?}: expected two integers in 1..=16384, e.g. 960x540")),
    }
}

pub fn parse_angles(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|a| a.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("--rotate {s:?}: expected comma-separated degrees, e.g. 0,90,180")))
        .collect()
}

/// Automatic exposure from the pixels that show the mesh (coverage ≥ ½), or from all
/// pixels when the mesh covers too few (< 1 %).
pub fn mesh_exposure(rgb: &[f32], coverage: &[f32], c: usize) -> f64 {
    let on: Vec<f32> = rgb.chunks_exact(c).zip(coverage).filter(|(_, &a)| a >= 0.5).flat_map(|(p, _)| p.to_vec()).collect();
    if on.len() / c * 100 >= coverage.len() {
        preview::auto_exposure(&on, c)
    } else {
        preview::auto_exposure(rgb, c)
    }
}

/// `image.png` → `image_003.png` for frame 3 of a sequence.
fn frame_path(out: &Path, k: usize, frames: usize) -> PathBuf {
    if frames <= 1 {
        return out.to_path_buf();
    }
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = out.extension().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    out.with_file_name(format!("{stem}_{k:03}.{ext}"))
}

/// Write (H, W, C) linear radiance: PNG tone-mapped with `exposure`, EXR / PFM / HDR linear.
pub fn write_image(path: &Path, rgb: &[f32], w: usize, h: usize, c: usize, exposure: f64) -> Result<(), String> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let three: Vec<f32> = match c {
        3 => rgb.to_vec(),
        1 => rgb.iter().flat_map(|&v| [v, v, v]).collect(),
        _ => rgb.chunks_exact(c).flat_map(|p| p[..3].to_vec()).collect(),
    };
    match ext.as_str() {
        "png" => {
            let v: Vec<f64> = three.iter().map(|&x| x as f64).collect();
            let bytes = crate::output::png_rgb(w as u32, h as u32, &preview::tonemap(&v, 3, exposure))?;
            crate::output::write_atomic(path, &bytes)
        }
        "pfm" | "hdr" | "exr" => {
            // Radiance HDR cannot hold negative values (SH ringing): they become 0 there only.
            let data = if ext == "hdr" { three.iter().map(|&x| x.max(0.0)).collect() } else { three };
            let img = ylm_io::Image::from_data(w, h, 3, data).map_err(|e| e.to_string())?;
            let bytes = match ext.as_str() {
                "pfm" => ylm_io::pfm::encode(&img),
                "hdr" => ylm_io::hdr::encode(&img),
                _ => ylm_io::exr::encode(&img, ylm_io::exr::Compression::Zip),
            }
            .map_err(|e| e.to_string())?;
            crate::output::write_atomic(path, &bytes)
        }
        _ => Err(format!("output {}: expected a .png, .exr, .pfm or .hdr file name", path.display())),
    }
}

pub fn run(mesh_path: &Path, opts: &Options, output: &Path) -> Result<(), String> {
    let ext = output.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    if !["png", "exr", "pfm", "hdr"].contains(&ext.as_str()) {
        return Err(format!("output {}: expected a .png, .exr, .pfm or .hdr file name", output.display()));
    }
    if !(opts.fov > 0.0 && opts.fov < 180.0) {
        return Err(format!("--fov {}: expected degrees in (0, 180)", opts.fov));
    }
    let t = Transfer::read(&opts.transfer)?;
    let (mesh, _) = ylm_io::mesh::read_mesh(mesh_path).map_err(|e| e.to_string())?;
    if mesh.positions != t.vertices {
        return Err(format!(
            "{} ({} vertices) is not the mesh {} was baked for ({} vertices); bake it with ylm prt first",
            mesh_path.display(),
            mesh.n_vertices(),
            opts.transfer.display(),
            t.vertices.len()
        ));
    }
    let mut notes = Vec::new();
    if !(opts.shininess.is_finite() && opts.shininess >= 0.0) {
        return Err(format!("--shininess {}: expected a finite Phong exponent >= 0", opts.shininess));
    }
    let gloss = match (&t.glossy, opts.specular) {
        (None, Some(ks)) if ks != 0.0 => {
            return Err(format!("--specular {ks}: {} has no glossy transfer; bake it with ylm prt --glossy", opts.transfer.display()))
        }
        (Some(_), Some(ks)) if !(ks.is_finite() && ks >= 0.0) => return Err(format!("--specular {ks}: expected a finite reflectance >= 0")),
        (Some(m), ks) if ks != Some(0.0) => {
            let ks = ks.unwrap_or(0.5);
            notes.push(format!("glossy transfer: specular {ks}, Phong exponent {} (--specular 0 for diffuse only)", opts.shininess));
            let lobe = ylm_core::convolution::ZonalKernel::phong(opts.shininess, t.l_max, true).map_err(|e| e.to_string())?.a_hat().to_vec();
            Some(Gloss { matrices: m, ks, lobe })
        }
        _ => None,
    };
    let (mut light, mut c) = load_light(&opts.light, &t, &mut notes)?;
    if t.channels > 1 && c != t.channels {
        if c != 1 {
            return Err(format!(
                "{}: the light has {c} channels and the transfer {} (a coloured albedo); expected a light of {} channels or of 1",
                opts.light.display(),
                t.channels,
                t.channels
            ));
        }
        light = light.iter().flat_map(|&v| std::iter::repeat_n(v, t.channels)).collect();
        c = t.channels;
        notes.push(format!("a one-channel light lights each of the transfer's {c} channels"));
    }
    // per-texel transfer, unless --per-vertex: the mesh's texture coordinates look it up
    let texels = match (&t.texels, opts.per_vertex) {
        (Some(tx), false) => {
            let uvs = mesh.uvs.as_ref().ok_or_else(|| format!("{}: has texel_transfer but {} has no texture coordinates", opts.transfer.display(), mesh_path.display()))?;
            if uvs.triangles.len() != t.triangles.len() {
                return Err(format!("{}: {} triangles of texture coordinates; the transfer has {}", mesh_path.display(), uvs.triangles.len(), t.triangles.len()));
            }
            notes.push(format!("per-texel transfer ({}×{} atlas; --per-vertex shades the vertex transfer)", tx.width, tx.height));
            Some((uvs, tx))
        }
        _ => None,
    };
    for n in &notes {
        eprintln!("ylm: note: {n}");
    }
    let t0 = Instant::now();
    let bvh = Bvh::new(&t.vertices, &t.triangles).map_err(|e| e.to_string())?;
    let bounds = mesh.bounds().ok_or("empty mesh")?;
    let up = if t.up == "+Y" { [0.0, 1.0, 0.0] } else { [0.0, 0.0, 1.0] };
    let (w, h) = opts.size;
    let trace_opts = TraceOptions { width: w, height: h, supersample: opts.supersample, background: opts.background, cs_phase: t.cs_phase, threads: Threads::All };
    let views: Vec<f64> = if opts.turntable > 1 { (0..opts.turntable).map(|k| opts.azimuth + 360.0 * k as f64 / opts.turntable as f64).collect() } else { vec![opts.azimuth] };
    let rotations = if opts.rotate.is_empty() { vec![0.0] } else { opts.rotate.clone() };
    let frames = views.len() * rotations.len();
    let mut exposure = opts.exposure;
    let mut k = 0;
    let mut t_trace = 0.0;
    let mut t_shade = 0.0;
    for az in &views {
        let cam = Camera::orbit(bounds, up, *az, opts.elevation, opts.fov).map_err(|e| e.to_string())?;
        let tt = Instant::now();
        // A glossy surface seen from this eye: k_s × its view-dependent transfer (V, n·C),
        // added to the diffuse one, so every light rotation is still one dot product per pixel.
        let spec: Option<Vec<f64>> = match &gloss {
            None => None,
            Some(g) => {
                let v = shading::glossy_view_transfer(g.matrices, t.channels, &t.vertices, &t.normals, cam.eye, &g.lobe, t.cs_phase, Threads::All).map_err(|e| e.to_string())?;
                Some(v.iter().map(|s| g.ks * s).collect())
            }
        };
        let image: TransferImage = match (&texels, &spec) {
            // per texel: the diffuse transfer from the atlas, plus the glossy part of the
            // vertices (interpolated) when there is one
            (Some(tx), s) => shading::trace_texels(&bvh, tx.0, tx.1, s.as_deref().map(|s| (&t.triangles[..], s)), &cam, &trace_opts),
            (None, None) => shading::trace_channels(&bvh, &t.triangles, &t.transfer, t.n, t.channels, &cam, &trace_opts),
            (None, Some(s)) => {
                let view: Vec<f64> = t.transfer.iter().zip(s).map(|(d, s)| d + s).collect();
                shading::trace_channels(&bvh, &t.triangles, &view, t.n, t.channels, &cam, &trace_opts)
            }
        }
        .map_err(|e| e.to_string())?;
        t_trace += tt.elapsed().as_secs_f64();
        for deg in &rotations {
            let ts = Instant::now();
            let rot = Rotation::from_matrix(about_up(&t.up, *deg), t.l_max, t.cs_phase).map_err(|e| e.to_string())?;
            let l = rot.apply(&light, c, Threads::All).map_err(|e| e.to_string())?;
            let l32: Vec<f32> = l.iter().map(|&v| v as f32).collect();
            let rgb = shading::shade(&image, &l32, c, Threads::All).map_err(|e| e.to_string())?;
            t_shade += ts.elapsed().as_secs_f64();
            let e = *exposure.get_or_insert_with(|| mesh_exposure(&rgb, &image.coverage, c));
            let p = frame_path(output, k, frames);
            write_image(&p, &rgb, w, h, c, e)?;
            println!("wrote {}", p.display());
            k += 1;
        }
    }
    println!(
        "{frames} frame(s) of {w}×{h} ({}×{} samples per pixel): trace {t_trace:.3} s, shade {:.1} ms per frame, total {:.2} s",
        opts.supersample,
        opts.supersample,
        1e3 * t_shade / frames as f64,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
