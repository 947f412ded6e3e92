//! `ylm prt`: bake per-vertex (and, with `--texels`, per-texel) radiance transfer into
//! `transfer.npz`, with a progress bar, Ctrl-C cancellation and checkpoints that let an
//! interrupted bake resume.
//!
//! # `transfer.npz` (NumPy archive, `np.load`)
//! | member | shape, dtype | |
//! |---|---|---|
//! | `transfer` | (V, n) or (V, n, C) `f64` | $T_{v,i}$: exit radiance $B_v = \sum_i T_{v,i} L_i$ for light $L$ (radiance, same frame and phase) |
//! | `vertices` | (V, 3) `f64` | positions, the mesh's own frame |
//! | `normals` | (V, 3) `f64` | unit vertex normals used (zero for unused vertices) |
//! | `triangles` | (F, 3) `i64` | the triangles baked (degenerate ones removed) |
//! | `glossy` | (V, n, n) or (V, n, n, C) `f64`, with `--glossy` only | $M_{v,ij}$: transferred incident radiance $L'_v = M_v L$ (row i of $L'$, column j of $L$), for glossy shading; no albedo (`ylm_render::transfer`, "Glossy transfer matrices") |
//! | `texel_transfer` | (H, W, n) or (H, W, n, C) `f32`, with `--texels` only | the same transfer per texel of a W × H atlas over the mesh's UV layout (row 0 at v = 1; `ylm_render::texels`), zeros at empty texels |
//! | `texel_coverage` | (H, W) `i64`, with `--texels` only | 0 empty, 1 gutter (baked at the chart's closest point), 2 inside a triangle |
//! | `albedo` | (V,) or (V, C) `f64` | diffuse albedo per vertex (and channel) |
//! | `l_max` | () `i64` | |
//! | `conventions` | () str | JSON, the `coefficients.json` "conventions" keys plus the bake's settings |
//!
//! # Checkpoints
//! While baking, `OUTPUT.checkpoint` holds the finished passes and the finished vertex
//! prefix of the current pass (written atomically at most every `--checkpoint-every`
//! seconds, and on Ctrl-C). Running the same command again resumes from it; a checkpoint
//! from other settings or another mesh is refused (`--restart` discards it). The output
//! file appears only when the bake is complete; the checkpoint is then removed.

use crate::output::write_atomic;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use ylm_core::Threads;
use ylm_render::transfer::sum_passes;
use ylm_render::{Albedo, BakeControl, Pass, TransferOptions, TransferPlan};

/// Transfer modes of the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Closed form, no rays: clamped cosine turned to the normal.
    Unshadowed,
    /// Visibility × clamped cosine, sampled.
    Shadowed,
    /// Shadowed plus `--bounces` interreflection passes.
    Interreflected,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Unshadowed => "unshadowed",
            Mode::Shadowed => "shadowed",
            Mode::Interreflected => "interreflected",
        }
    }
}

/// Frame label of the mesh (recorded; no axes are converted).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum UpArg {
    /// +Y up (glTF, most OBJ/PLY exports).
    Y,
    /// +Z up (ylm's frame, CAD, many STL files).
    Z,
}

impl UpArg {
    pub fn label(self) -> &'static str {
        match self {
            UpArg::Y => "+Y",
            UpArg::Z => "+Z",
        }
    }
}

/// `--albedo`: one value, one per colour channel, or the mesh's own colours.
#[derive(Debug, Clone, PartialEq)]
pub enum AlbedoArg {
    /// The same albedo at every vertex: 1 value, or 1 per colour channel.
    Values(Vec<f64>),
    /// `mesh`: the mesh file's per-vertex linear RGB colours (`ylm_io::mesh`, "Colours").
    Mesh,
}

/// The albedo of a bake, resolved against the mesh.
enum AlbedoRows {
    /// (C,): every vertex the same.
    Uniform(Vec<f64>),
    /// (V, 3): the mesh's colours.
    Mesh(Vec<[f64; 3]>),
}

impl AlbedoRows {
    fn channels(&self) -> usize {
        match self {
            AlbedoRows::Uniform(a) => a.len(),
            AlbedoRows::Mesh(_) => 3,
        }
    }

    /// The render crate's form.
    fn albedo(&self) -> Albedo {
        match self {
            AlbedoRows::Uniform(a) if a.len() == 1 => Albedo::Uniform(a[0]),
            AlbedoRows::Uniform(a) => Albedo::UniformChannels(a.clone()),
            AlbedoRows::Mesh(c) => Albedo::PerVertexChannels { channels: 3, values: c.iter().flatten().copied().collect() },
        }
    }

    /// (V, C) row-major.
    fn per_vertex(&self, nv: usize) -> Vec<f64> {
        match self {
            AlbedoRows::Uniform(a) => a.repeat(nv),
            AlbedoRows::Mesh(c) => c.iter().flatten().copied().collect(),
        }
    }

    /// For the checkpoint key: the values, or a fingerprint of the mesh's colours.
    fn key(&self) -> String {
        match self {
            AlbedoRows::Uniform(a) => a.iter().map(|a| format!("{a:e}")).collect::<Vec<_>>().join(","),
            AlbedoRows::Mesh(c) => format!("mesh {:016x}", fingerprint(&[&f64_bytes(c)])),
        }
    }

    /// The `albedo` entry of the conventions: a number, a list, or "mesh".
    fn convention(&self) -> Value {
        match self {
            AlbedoRows::Uniform(a) if a.len() == 1 => json!(a[0]),
            AlbedoRows::Uniform(a) => json!(a),
            AlbedoRows::Mesh(_) => json!("mesh"),
        }
    }
}

/// Parse `--albedo`: `mesh`, or 1 to 4 comma-separated values, each finite and >= 0.
pub fn parse_albedo(s: &str) -> Result<AlbedoArg, String> {
    if s.trim() == "mesh" {
        return Ok(AlbedoArg::Mesh);
    }
    let v: Vec<f64> = s
        .split(',')
        .map(|a| a.trim().parse::<f64>().ok().filter(|a| a.is_finite() && *a >= 0.0))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("{s:?}: expected `mesh` or 1 to 4 comma-separated values, each finite and >= 0 (e.g. 0.8 or 0.8,0.5,0.3)"))?;
    if v.len() > ylm_render::transfer::MAX_CHANNELS {
        return Err(format!("{s:?}: {} values; expected 1 to {} (one per colour channel)", v.len(), ylm_render::transfer::MAX_CHANNELS));
    }
    Ok(AlbedoArg::Values(v))
}

/// Parse `--texels`: `N` (an N × N atlas) or `WxH`, each in 1..=16384.
pub fn parse_texels(s: &str) -> Result<(usize, usize), String> {
    let p = |v: &str| v.trim().parse::<usize>().ok().filter(|&v| (1..=16384).contains(&v));
    let (w, h) = match s.split_once(['x', 'X']) {
        Some((w, h)) => (p(w), p(h)),
        None => (p(s), p(s)),
    };
    match (w, h) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("{s:?}: expected N or WIDTHxHEIGHT texels, each in 1..=16384 (e.g. 512 or 1024x512)")),
    }
}

/// `--hit-cache`: a size in GiB (≥ 0, finite) as bytes.
pub fn parse_gib(s: &str) -> Result<usize, String> {
    match s.trim().parse::<f64>() {
        Ok(g) if g.is_finite() && g >= 0.0 => Ok((g * (1u64 << 30) as f64).min(usize::MAX as f64) as usize),
        _ => Err(format!("{s:?}; expected a size in GiB, a number >= 0 (0 keeps no hits)")),
    }
}

/// Settings of one bake.
pub struct Options {
    pub l_max: usize,
    pub mode: Mode,
    /// Also bake the glossy transfer matrices of the same mode (one more pass).
    pub glossy: bool,
    /// How the mesh file's colour values are encoded (for `--albedo mesh`).
    pub mesh_colours: ylm_io::mesh::ColourEncoding,
    pub bounces: usize,
    pub rays: usize,
    /// One value (a (V, n) transfer), one per colour channel C (a (V, n, C) transfer), or
    /// the mesh's colours (C = 3). `None`: 1, with a note when the mesh has colours.
    pub albedo: Option<AlbedoArg>,
    pub offset: f64,
    pub cs_phase: bool,
    pub up: UpArg,
    pub threads: Threads,
    pub progress: bool,
    pub restart: bool,
    pub checkpoint_every: f64,
    /// Bytes kept of the occluded rays' hits between passes (`ylm_render::HitCache`).
    pub hit_cache_bytes: usize,
    /// Also bake per-texel transfer on a (W, H) atlas over the mesh's UV layout.
    pub texels: Option<(usize, usize)>,
    /// Gutter of the atlas, in texels.
    pub texel_padding: usize,
    /// Testing hook: behave as if Ctrl-C arrived once this many vertex rows are done.
    pub interrupt_after: Option<usize>,
}

/// Set by the Ctrl-C handler.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn install_ctrlc() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                // a second Ctrl-C: stop now (the last checkpoint stays)
                std::process::exit(130);
            }
            eprintln!("\nylm: interrupted; saving a checkpoint (Ctrl-C again to quit at once)");
        });
    });
}

/// FNV-1a over the bytes of everything that determines the bake.
fn fingerprint(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in p.iter() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn f64_bytes<const K: usize>(v: &[[f64; K]]) -> Vec<u8> {
    v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect()
}

const MAGIC: &[u8; 10] = b"YLMPRTCK2\n";

/// A bake in progress: finished passes and the finished prefix of the current one.
struct Checkpoint {
    key: String,
    /// (V, row) each; the rows of a glossy pass are longer
    passes: Vec<Vec<f64>>,
    /// (done, row) rows of the current pass
    current: Vec<f64>,
}

impl Checkpoint {
    /// MAGIC, then u64 words: key length, pass count P, current length, P pass lengths;
    /// then the key and the f64 values.
    fn encode(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(64 + 8 * (self.passes.iter().map(Vec::len).sum::<usize>() + self.current.len()));
        b.extend_from_slice(MAGIC);
        for x in [self.key.len(), self.passes.len(), self.current.len()].into_iter().chain(self.passes.iter().map(Vec::len)) {
            b.extend_from_slice(&(x as u64).to_le_bytes());
        }
        b.extend_from_slice(self.key.as_bytes());
        for v in self.passes.iter().flatten().chain(&self.current) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// `None` if the bytes are not a whole checkpoint.
    fn decode(bytes: &[u8]) -> Option<Checkpoint> {
        let rest = bytes.strip_prefix(MAGIC)?;
        let word = |i: usize| -> Option<usize> { Some(u64::from_le_bytes(rest.get(8 * i..8 * i + 8)?.try_into().ok()?) as usize) };
        let (klen, np, clen) = (word(0)?, word(1)?, word(2)?);
        if np > 1024 {
            return None;
        }
        let lens: Vec<usize> = (0..np).map(|p| word(3 + p)).collect::<Option<_>>()?;
        let body = rest.get(8 * (3 + np)..)?;
        let nvals = lens.iter().try_fold(clen, |a, &l| a.checked_add(l))?;
        if body.len() != klen.checked_add(nvals.checked_mul(8)?)? {
            return None;
        }
        let key = String::from_utf8(body[..klen].to_vec()).ok()?;
        let vals: Vec<f64> = body[klen..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        let mut at = 0;
        let passes = lens
            .iter()
            .map(|&l| {
                at += l;
                vals[at - l..at].to_vec()
            })
            .collect();
        Some(Checkpoint { key, passes, current: vals[at..].to_vec() })
    }
}

pub fn checkpoint_path(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".checkpoint");
    PathBuf::from(s)
}

pub fn run(mesh_path: &Path, opts: &Options, output: &Path) -> Result<(), String> {
    if output.extension().and_then(|e| e.to_str()) != Some("npz") {
        return Err(format!("output {}: expected a .npz file name", output.display()));
    }
    if opts.mode == Mode::Interreflected && opts.bounces == 0 {
        return Err("--bounces 0 with --mode interreflected is the shadowed transfer; use --mode shadowed or --bounces >= 1".into());
    }
    if opts.bounces > 64 {
        return Err(format!("--bounces {}: expected at most 64", opts.bounces));
    }
    if opts.rays == 0 || opts.rays > ylm_render::transfer::MAX_SAMPLES {
        return Err(format!("--rays {}: expected 1..={} rays per vertex", opts.rays, ylm_render::transfer::MAX_SAMPLES));
    }
    let t0 = Instant::now();
    let (mesh, warnings) = ylm_io::mesh::read_mesh_with(mesh_path, &ylm_io::mesh::ReadOptions { colours: opts.mesh_colours }).map_err(|e| e.to_string())?;
    for w in warnings.messages() {
        eprintln!("ylm: warning: {w}");
    }
    let nv = mesh.n_vertices();
    let albedo = match (&opts.albedo, &mesh.colours) {
        (Some(AlbedoArg::Values(a)), _) => AlbedoRows::Uniform(a.clone()),
        (Some(AlbedoArg::Mesh), Some(c)) => AlbedoRows::Mesh(c.clone()),
        (Some(AlbedoArg::Mesh), None) => {
            return Err(format!(
                "--albedo mesh: {} has no colours; expected OBJ material Kd or vertex colours, PLY red/green/blue, or glTF baseColorFactor/COLOR_0 (or give --albedo a value)",
                mesh_path.display()
            ))
        }
        (None, colours) => {
            if colours.is_some() {
                eprintln!("ylm: note: the mesh has colours; baking albedo 1 (--albedo mesh bakes its colours)");
            }
            AlbedoRows::Uniform(vec![1.0])
        }
    };
    let channels = albedo.channels();
    let n_sh = (opts.l_max + 1) * (opts.l_max + 1);
    // values per vertex row: n coefficients × C channels
    let n = n_sh * channels;
    let n_diffuse = match opts.mode {
        Mode::Interreflected => 1 + opts.bounces,
        _ => 1,
    };
    let n_vertex_passes = n_diffuse + usize::from(opts.glossy);
    // the texel passes: shadowed (or unshadowed), and interreflected one bounce gathering the
    // vertex passes before the last
    let n_texel_passes = match (opts.texels, opts.mode) {
        (None, _) => 0,
        (Some(_), Mode::Interreflected) => 2,
        (Some(_), _) => 1,
    };
    let n_passes = n_vertex_passes + n_texel_passes;
    // values per row of pass k: the glossy pass holds (n_sh, n) matrices
    let row_of = |k: usize| if opts.glossy && k == n_diffuse { n_sh * n } else { n };
    // every pass is kept until the end (V, n each), plus the current one and the total (and
    // the glossy pass with its diffuse sum): checked before anything is allocated
    let glossy_vals = if opts.glossy { (n_sh as u128) * 2 + 1 } else { 0 };
    let bytes = (nv as u128) * (n as u128) * 8 * (n_diffuse as u128 + 2 + glossy_vals);
    if bytes > 64 << 30 {
        return Err(format!("{nv} vertices × {n} values × {n_passes} passes needs {:.1} GiB; expected at most 64 GiB (lower --l-max)", bytes as f64 / (1u64 << 30) as f64));
    }
    let atlas = match opts.texels {
        None => None,
        Some((w, h)) => {
            let a = ylm_render::TexelAtlas::new(&mesh, w, h, opts.texel_padding).map_err(|e| format!("--texels: {}: {e}", mesh_path.display()))?;
            if a.overlapping() > 0 {
                eprintln!("ylm: warning: {} texel centres lie inside more than one triangle (overlapping UV charts); the first triangle holds each", a.overlapping());
            }
            if a.degenerate_uv() > 0 {
                eprintln!("ylm: warning: {} triangles have no area in the UV layout and cover no texel", a.degenerate_uv());
            }
            let tb = (a.points().len() as u128) * (n as u128) * 8 * 4;
            if bytes + tb > 64 << 30 {
                return Err(format!("--texels {w}x{h}: {} texels × {n} values needs {:.1} GiB more; expected at most 64 GiB in all (fewer texels or a lower --l-max)", a.points().len(), tb as f64 / (1u64 << 30) as f64));
            }
            Some(a)
        }
    };
    let n_points = atlas.as_ref().map_or(0, |a| a.points().len());
    // rows of pass k: the vertices, or the texels' points
    let rows_of = |k: usize| if k < n_vertex_passes { nv } else { n_points };
    let topts = TransferOptions { l_max: opts.l_max, cs_phase: opts.cs_phase, n_samples: opts.rays, offset: opts.offset, albedo: albedo.albedo() };
    let plan = TransferPlan::new(&mesh, &topts).map_err(|e| e.to_string())?;
    let t_plan = t0.elapsed().as_secs_f64();
    let key = format!(
        "mesh {:016x} l_max {} cs {} mode {} bounces {} rays {} albedo {} offset {:e} glossy {} texels {:?} padding {}",
        fingerprint(&[&f64_bytes(&mesh.positions), &mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect::<Vec<u8>>(), &f64_bytes(plan.normals())]),
        opts.l_max,
        opts.cs_phase,
        opts.mode.name(),
        if opts.mode == Mode::Interreflected { opts.bounces } else { 0 },
        if opts.mode == Mode::Unshadowed { 0 } else { opts.rays },
        albedo.key(),
        opts.offset,
        opts.glossy,
        opts.texels,
        if opts.texels.is_some() { opts.texel_padding } else { 0 }
    );
    let ck_path = checkpoint_path(output);
    let mut ck = Checkpoint { key: key.clone(), passes: Vec::new(), current: Vec::new() };
    if ck_path.exists() {
        if opts.restart {
            std::fs::remove_file(&ck_path).map_err(|e| format!("cannot remove {}: {e}", ck_path.display()))?;
        } else {
            let bytes = std::fs::read(&ck_path).map_err(|e| format!("cannot read {}: {e}", ck_path.display()))?;
            let old = Checkpoint::decode(&bytes).ok_or_else(|| format!("{} is not a complete ylm checkpoint; remove it or pass --restart", ck_path.display()))?;
            if old.key != key {
                return Err(format!(
                    "{} is from another bake ({}); expected {key}. Run with the same settings to resume, or pass --restart",
                    ck_path.display(),
                    old.key
                ));
            }
            let k = old.passes.len();
            if k >= n_passes || old.passes.iter().enumerate().any(|(j, p)| p.len() != rows_of(j) * row_of(j)) || old.current.len() > rows_of(k) * row_of(k) || old.current.len() % row_of(k) != 0 {
                return Err(format!("{} does not fit this bake; remove it or pass --restart", ck_path.display()));
            }
            ck = old;
            eprintln!(
                "ylm: resuming from {}: {} of {n_passes} pass(es) done, {} of {} rows of the next",
                ck_path.display(),
                ck.passes.len(),
                ck.current.len() / row_of(ck.passes.len()),
                rows_of(ck.passes.len())
            );
        }
    }
    install_ctrlc();
    let total: usize = (0..n_passes).map(rows_of).sum();
    // rows of the passes before pass k
    let rows_before = |k: usize| (0..k).map(rows_of).sum::<usize>();
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg:>22} [{bar:40}] {pos}/{len} rows (vertices or texels × passes), {per_sec}, eta {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let done_rows = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let mut last_save = Instant::now();
    let save_every = Duration::from_secs_f64(opts.checkpoint_every.max(0.0));
    let t_bake = Instant::now();
    let segment = (ylm_render::transfer::CHUNK * opts.threads.resolve() * 8).max(nv / 100).max(1);
    // the occluded rays the later passes read back instead of casting them again: the
    // bounces and the interreflected glossy pass need their hits, the shadowed glossy pass
    // only which are occluded; the texels' bounce reads the texels' shadowed pass
    let vertex_record = match (opts.mode, opts.glossy) {
        (Mode::Interreflected, _) if n_vertex_passes > 1 => Some(ylm_render::HitRecord::Hits),
        (Mode::Shadowed, true) => Some(ylm_render::HitRecord::Occlusion),
        _ => None,
    };
    let vertex_hits = vertex_record.map(|r| ylm_render::HitCache::for_vertices(&plan, r, opts.hit_cache_bytes));
    let texel_hits = match (&atlas, n_texel_passes) {
        (Some(a), 2) => Some(ylm_render::HitCache::for_points(a.points(), ylm_render::HitRecord::Hits, opts.hit_cache_bytes)),
        _ => None,
    };
    // the diffuse total the glossy interreflected pass gathers, summed once it is needed
    let mut diffuse_total: Option<Vec<f64>> = None;
    // what the texels' bounce gathers: the vertex passes before the last, summed
    let mut texel_gather: Option<Vec<f64>> = None;
    while ck.passes.len() < n_passes {
        let k = ck.passes.len();
        let (n, rows) = (row_of(k), rows_of(k));
        let texel_pass = k >= n_vertex_passes;
        if let Some(b) = &bar {
            let what = if texel_pass { "texels" } else if opts.glossy && k == n_diffuse { "glossy" } else if k == 0 { opts.mode.name() } else { "bounce" };
            b.set_message(format!("pass {}/{n_passes} {what}", k + 1));
            b.set_position((rows_before(k) + ck.current.len() / n) as u64);
        }
        if opts.glossy && k == n_diffuse && opts.mode == Mode::Interreflected && diffuse_total.is_none() {
            diffuse_total = Some(sum_passes(&ck.passes[..n_diffuse]));
        }
        if texel_pass && k == n_vertex_passes + 1 && texel_gather.is_none() {
            texel_gather = Some(sum_passes(&ck.passes[..n_diffuse - 1]));
        }
        while ck.current.len() < rows * n {
            let start = ck.current.len() / n;
            let end = (start + segment).min(rows);
            let mut out = vec![0.0; (end - start) * n];
            let base = rows_before(k) + start;
            done_rows.store(base, Ordering::Relaxed);
            let progress = |d: usize, _t: usize| {
                let now = base + d;
                done_rows.fetch_max(now, Ordering::Relaxed);
                if let Some(b) = &bar {
                    b.set_position(done_rows.load(Ordering::Relaxed) as u64);
                }
                if opts.interrupt_after.is_some_and(|a| now >= a) {
                    INTERRUPTED.store(true, Ordering::SeqCst);
                }
                if INTERRUPTED.load(Ordering::Relaxed) {
                    cancel.store(true, Ordering::Relaxed);
                }
            };
            let pass = match (opts.mode, k) {
                (Mode::Unshadowed, k) if k >= n_vertex_passes => Pass::Unshadowed,
                (_, k) if k == n_vertex_passes => Pass::Shadowed,
                (_, k) if k > n_vertex_passes => Pass::Bounce { previous: texel_gather.as_deref().expect("summed above") },
                (Mode::Unshadowed, k) if k == n_diffuse => Pass::GlossyUnshadowed,
                (Mode::Shadowed, k) if k == n_diffuse => Pass::GlossyShadowed,
                (Mode::Interreflected, k) if k == n_diffuse => Pass::GlossyInterreflected { diffuse: diffuse_total.as_deref().expect("summed above") },
                (Mode::Unshadowed, _) => Pass::Unshadowed,
                (_, 0) => Pass::Shadowed,
                _ => Pass::Bounce { previous: &ck.passes[k - 1] },
            };
            let hits = if texel_pass { texel_hits.as_ref() } else { vertex_hits.as_ref() };
            let ctl = BakeControl { threads: opts.threads, progress: Some(&progress), cancel: Some(&cancel), hits };
            let r = if INTERRUPTED.load(Ordering::SeqCst) {
                Err(ylm_render::RenderError::Cancelled)
            } else if let (true, Some(a)) = (texel_pass, &atlas) {
                plan.bake_points_range(pass, a.points(), start..end, &mut out, &ctl)
            } else {
                plan.bake_range(pass, start..end, &mut out, &ctl)
            };
            match r {
                Ok(()) => ck.current.extend_from_slice(&out),
                Err(ylm_render::RenderError::Cancelled) => {
                    if let Some(b) = &bar {
                        b.abandon();
                    }
                    write_atomic(&ck_path, &ck.encode())?;
                    let done = rows_before(ck.passes.len()) + ck.current.len() / row_of(ck.passes.len());
                    return Err(format!(
                        "interrupted: {done} of {total} rows saved in {}; run the same command again to resume. {} was not written",
                        ck_path.display(),
                        output.display()
                    ));
                }
                Err(e) => return Err(e.to_string()),
            }
            if opts.checkpoint_every >= 0.0 && last_save.elapsed() >= save_every && ck.current.len() < rows * n {
                write_atomic(&ck_path, &ck.encode())?;
                last_save = Instant::now();
            }
        }
        let finished = std::mem::take(&mut ck.current);
        ck.passes.push(finished);
        if ck.passes.len() < n_passes && opts.checkpoint_every >= 0.0 && last_save.elapsed() >= save_every {
            write_atomic(&ck_path, &ck.encode())?;
            last_save = Instant::now();
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let t_bake = t_bake.elapsed().as_secs_f64();
    let texel_passes = ck.passes.split_off(n_vertex_passes);
    let glossy = if opts.glossy { ck.passes.pop() } else { None };
    // the diffuse total: already summed for an interreflected glossy pass
    let transfer = diffuse_total.take().unwrap_or_else(|| sum_passes(&ck.passes));
    let conv = conventions(opts, &plan, &albedo);
    let mut npz = ylm_io::npz::NpzWriter::new();
    let tris: Vec<i64> = mesh.triangles.iter().flatten().map(|&i| i as i64).collect();
    let e = |e: ylm_io::IoError| e.to_string();
    let (t_shape, a_shape) = if channels == 1 { (vec![nv, n_sh], vec![nv]) } else { (vec![nv, n_sh, channels], vec![nv, channels]) };
    npz.add("transfer", &t_shape, &transfer).map_err(e)?;
    if let Some(g) = &glossy {
        let g_shape = if channels == 1 { vec![nv, n_sh, n_sh] } else { vec![nv, n_sh, n_sh, channels] };
        npz.add("glossy", &g_shape, g).map_err(e)?;
    }
    if let Some(a) = &atlas {
        let (w, h) = (a.width(), a.height());
        let values = a.image(&sum_passes(&texel_passes), n).map_err(|e| e.to_string())?;
        let shape = if channels == 1 { vec![h, w, n_sh] } else { vec![h, w, n_sh, channels] };
        npz.add("texel_transfer", &shape, &values).map_err(e)?;
        npz.add("texel_coverage", &[h, w], &a.coverage().iter().map(|&c| c as i64).collect::<Vec<i64>>()).map_err(e)?;
    }
    npz.add("vertices", &[nv, 3], &mesh.positions.iter().flatten().copied().collect::<Vec<f64>>()).map_err(e)?;
    npz.add("normals", &[nv, 3], &plan.normals().iter().flatten().copied().collect::<Vec<f64>>()).map_err(e)?;
    npz.add("triangles", &[mesh.n_triangles(), 3], &tris).map_err(e)?;
    npz.add("albedo", &a_shape, &albedo.per_vertex(nv)).map_err(e)?;
    npz.add("l_max", &[], &[opts.l_max as i64]).map_err(e)?;
    npz.add_str("conventions", &serde_json::to_string(&Value::Object(conv)).expect("JSON")).map_err(e)?;
    npz.write(output).map_err(e)?;
    if ck_path.exists() {
        std::fs::remove_file(&ck_path).map_err(|e| format!("cannot remove {}: {e}", ck_path.display()))?;
    }
    let rays = if opts.mode == Mode::Unshadowed { 0 } else { total * opts.rays };
    println!(
        "{nv} vertices, {} triangles, l_max = {} ({n_sh} coefficients{}), {} transfer{}{}: plan {t_plan:.2} s, bake {t_bake:.2} s{}",
        mesh.n_triangles(),
        opts.l_max,
        if channels > 1 { format!(" × {channels} channels") } else { String::new() },
        opts.mode.name(),
        if opts.mode == Mode::Interreflected { format!(" ({} bounces)", opts.bounces) } else { String::new() },
        match (&atlas, opts.glossy) {
            (Some(a), g) => format!("{} and per-texel transfer ({}×{} atlas, {} texels baked)", if g { ", glossy transfer matrices" } else { "" }, a.width(), a.height(), a.points().len()),
            (None, true) => " and glossy transfer matrices".to_string(),
            (None, false) => String::new(),
        },
        if rays > 0 { format!(" ({:.2} M sample directions/s; those below the tangent plane, about half, cast no ray)", rays as f64 / t_bake.max(1e-9) / 1e6) } else { String::new() }
    );
    println!("wrote {}", output.display());
    Ok(())
}

/// The `conventions` JSON of `transfer.npz`.
fn conventions(opts: &Options, plan: &TransferPlan, albedo: &AlbedoRows) -> Map<String, Value> {
    let mut c = Map::new();
    c.insert("normalisation".into(), json!("orthonormal"));
    c.insert("cs_phase".into(), json!(opts.cs_phase));
    c.insert("index".into(), json!(crate::coefficients::INDEX));
    c.insert("up".into(), json!(opts.up.label()));
    c.insert("handedness".into(), json!("right"));
    c.insert("frame".into(), json!("the mesh's own coordinates (no axis conversion); light coefficients must be in this frame"));
    c.insert("quantity".into(), json!("transfer"));
    c.insert("light_quantity".into(), json!("radiance"));
    c.insert("output_quantity".into(), json!("exit_radiance"));
    c.insert("mode".into(), json!(opts.mode.name()));
    c.insert("bounces".into(), json!(if opts.mode == Mode::Interreflected { opts.bounces } else { 0 }));
    c.insert("rays".into(), json!(if opts.mode == Mode::Unshadowed { 0 } else { opts.rays }));
    c.insert("sampling".into(), json!("fibonacci sphere, equal weights 4π/N"));
    c.insert("offset".into(), json!(plan.epsilon()));
    // a number for one channel, a list for several, "mesh" for the mesh's colours (the
    // npz `albedo` array holds the values in every case)
    c.insert("albedo".into(), albedo.convention());
    // 1: transfer (V, n), the same for every light channel; C: (V, n, C), channel c of the
    // transfer for channel c of the light
    c.insert("channels".into(), json!(albedo.channels()));
    // `glossy` (V, n, n[, C]) maps the light to the transferred incident radiance (no albedo)
    c.insert("glossy".into(), json!(opts.glossy));
    if let Some((w, h)) = opts.texels {
        // `texel_transfer` (H, W, n[, C]): the atlas over the mesh's texture coordinates
        c.insert(
            "texels".into(),
            json!({"width": w, "height": h, "padding": opts.texel_padding, "uv": "(0, 0) the lower-left corner, v up; row 0 of texel_transfer at v = 1; texel (x, y) centred at u = (x + 0.5)/W, v = 1 - (y + 0.5)/H", "lookup": "bilinear, clamped to the edge"}),
        );
    }
    if matches!(albedo, AlbedoRows::Mesh(_)) {
        // how the file's colour values were read (`--mesh-colours`)
        c.insert("mesh_colours".into(), json!(opts.mesh_colours.name()));
    }
    c
}
