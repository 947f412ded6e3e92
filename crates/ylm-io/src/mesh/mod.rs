//! Triangle meshes: OBJ, PLY (ASCII, binary, gzipped), STL (ASCII, binary), glTF 2.0.
//!
//! Every reader produces one [`Mesh`]: a single vertex index space, triangles only,
//! positions in `f64` in the file's own frame and units (no axis conversion, no scaling).
//! [`read_mesh`] picks the reader, validates the result, removes what cannot be used
//! (degenerate triangles) and computes per-vertex normals where the file has none; what it
//! changed comes back as [`MeshWarnings`], never printed.
//!
//! | Format | Reader | Notes |
//! |--------|--------|-------|
//! | OBJ (`.obj`) | `tobj` | polygons fan-triangulated; objects and groups merged into one index space (see [`obj`]); vertices no face uses are dropped by `tobj` |
//! | PLY (`.ply`, `.ply.gz`) | `ply-rs-bw` | ASCII, binary little and big endian; `vertex` (`x y z`, optional `nx ny nz`) and `face` (`vertex_indices` or `vertex_index`); polygons fan-triangulated |
//! | STL (`.stl`) | `stl_io` | ASCII and binary (also binary files whose header starts with `solid`); equal corners welded |
//! | glTF 2.0 (`.gltf`, `.glb`) | `gltf` | all triangle primitives of the scene, node transforms applied (see [`gltf`]) |
//!
//! # Colours ([`Mesh::colours`])
//!
//! Where the file carries a diffuse colour, the mesh gets one **linear RGB** colour per
//! vertex, (V, 3) `f64`, each component finite and ≥ 0: what a renderer uses as the
//! diffuse albedo ρ (ylm-render's `Albedo::PerVertexChannels`).
//!
//! | Format | Source | Encoding |
//! |--------|--------|----------|
//! | OBJ | `Kd` of each face's `usemtl` material (from the `mtllib` files, relative to the OBJ); or `v x y z r g b` vertex colours, which take precedence | `Kd` linear (as Blender reads and writes it); vertex colours sRGB, decoded |
//! | PLY | vertex `red green blue` (or `diffuse_red …`), any numeric type | sRGB, decoded: integers scaled by their type's maximum (255, 65535), floats taken in [0, 1] |
//! | glTF | material `baseColorFactor` × `COLOR_0` (VEC3/VEC4; float, normalised u8/u16) | linear (the glTF spec) |
//! | STL | – | – |
//!
//! Files that break their format's usual encoding (a PLY written with linear colours, an
//! OBJ whose `Kd` were typed as display colours) are read with [`ReadOptions::colours`]:
//! [`ColourEncoding::Srgb`] decodes every colour value the file holds (`Kd`, vertex
//! colours, `baseColorFactor`, `COLOR_0`) from sRGB, [`ColourEncoding::Linear`] takes them
//! as they are, and [`ColourEncoding::Auto`] (the default) follows the table.
//!
//! A colour given per face (an OBJ material) becomes per vertex by the same angle weighting
//! as the normals: a vertex shared by faces of several materials takes
//! $\sum_f \alpha_f(v)\,\mathbf k_f / \sum_f \alpha_f(v)$ over its non-degenerate faces,
//! so the colour is independent of how a polygon was triangulated. Alpha channels and
//! textures (`map_Kd`, `baseColorTexture`) are not read; a note says so.
//!
//! # Texture coordinates ([`Mesh::uvs`])
//!
//! | Format | Source |
//! |--------|--------|
//! | OBJ | `vt u v` lines, indexed per face corner (`f v/vt`); seams keep one vertex |
//! | PLY | vertex `u v`, `s t`, `texture_u texture_v` or `texture_s texture_t` |
//! | glTF | `TEXCOORD_0` (float, normalised u8/u16), read as (u, 1 − v) |
//! | STL | – |
//!
//! A file whose faces do not all carry coordinates (OBJ faces without `vt`, glTF
//! primitives without `TEXCOORD_0`) gets none, with a note. The convention is [`UvLayer`]'s.
//!
//! # Normals (Thürmer–Wüthrich)
//!
//! Where the file has no usable normals, the normal at vertex $v$ is the angle-weighted
//! sum of the unit normals of the non-degenerate triangles around it \[1\]:
//!
//! $$ \mathbf n_v = \frac{\sum_{f \ni v} \alpha_f(v)\,\hat{\mathbf n}_f}
//!    {\left|\sum_{f \ni v} \alpha_f(v)\,\hat{\mathbf n}_f\right|}, \qquad
//!    \alpha_f(v) = \operatorname{atan2}(|\mathbf e_1\times\mathbf e_2|,\ \mathbf e_1\cdot\mathbf e_2), $$
//!
//! with $\mathbf e_1, \mathbf e_2$ the two edges of $f$ leaving $v$ and
//! $\hat{\mathbf n}_f = (\mathbf p_1-\mathbf p_0)\times(\mathbf p_2-\mathbf p_0)$ normalised, so
//! counter-clockwise triangles (seen from outside) give outward normals. Unlike area
//! weighting, the result does not depend on how the fan around $v$ is triangulated.
//!
//! # Cleaning ([`Mesh::clean`])
//!
//! - A triangle is **degenerate** when two of its indices are equal or when
//!   $|\mathbf e_1\times\mathbf e_2| \le 4\varepsilon\,\ell_{max}^2$ ($\ell_{max}$ its longest
//!   edge, $\varepsilon$ = `f64::EPSILON`): its normal would be rounding noise. Degenerate
//!   triangles are removed (the rest keep their order) and counted.
//! - **Duplicate** triangles (the same three vertices, same orientation) and **opposite**
//!   ones (the same vertices, reversed) are kept and counted.
//! - Where the angle-weighted sum cancels — $|\sum\alpha\hat{\mathbf n}| \le 10^{-6}\sum\alpha$,
//!   e.g. a vertex used only by a face and its reversed twin — the vertex takes the unit
//!   normal of its adjacent non-degenerate triangle of largest area (lowest index on ties).
//! - A vertex no non-degenerate triangle uses gets the zero normal `[0, 0, 0]` (counted);
//!   consumers must treat it as "no surface here" (ylm-render gives it zero transfer).
//! - Normals read from the file are normalised; any that are zero or not finite are
//!   replaced by the computed normal (counted).
//!
//! No step ever produces NaN: every normal is either unit length or exactly zero.
//!
//! # References
//! 1. G. Thürmer, C. A. Wüthrich, "Computing vertex normals from polygonal facets",
//!    Journal of Graphics Tools 3(1) (1998) 43–46.

pub mod gltf;
pub mod obj;
pub mod ply;
pub mod stl;

use crate::error::IoError;
use std::path::Path;

/// The largest file (after gzip decompression) a mesh reader accepts: 4 GiB.
pub const MAX_MESH_BYTES: u64 = 1 << 32;

/// A triangle mesh with one vertex index space.
///
/// # Shapes
/// - `positions`: (V, 3) `f64`, the vertex positions in the file's frame and units;
/// - `triangles`: (F, 3) `u32`, zero-based indices into `positions`; counter-clockwise
///   seen from the side the normals point to (the OBJ/PLY/STL/glTF convention);
/// - `normals`: optional (V, 3) `f64`, one per vertex; after [`Mesh::clean`] (which
///   [`read_mesh`] runs) each is unit length, or exactly zero for a vertex no triangle uses;
/// - `colours`: optional (V, 3) `f64`, linear RGB diffuse colour per vertex, each component
///   finite and ≥ 0 (module docs, "Colours");
/// - `uvs`: optional texture coordinates indexed per triangle corner ([`UvLayer`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// (V, 3): vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// (F, 3): vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
    /// (V, 3): per-vertex normals, if known.
    pub normals: Option<Vec<[f64; 3]>>,
    /// (V, 3): per-vertex linear RGB diffuse colour, if the file has one.
    pub colours: Option<Vec<[f64; 3]>>,
    /// Texture coordinates, if the file has them for every triangle corner.
    pub uvs: Option<UvLayer>,
}

/// Texture coordinates ("UV"), indexed per **triangle corner**, so that a vertex on a seam
/// of the UV layout keeps one position and normal (one transfer row) while the faces on
/// either side of the seam give it different coordinates.
///
/// # Shapes and convention
/// - `coords`: (U, 2) `f64`, finite; (u, v) with (0, 0) the **lower-left** corner of the
///   texture, u to the right and v up: the OBJ / OpenGL convention. glTF's `TEXCOORD_0`,
///   whose origin is the upper-left corner, is read as (u, 1 − v). Values outside [0, 1]
///   are kept as they are.
/// - `triangles`: (F, 3) `u32`: for triangle f of [`Mesh::triangles`] (same order), the
///   indices into `coords` of its three corners, in the same corner order.
///
/// Texel (column x, row y) of a W × H texture, row 0 at the top as images are stored,
/// covers u ∈ [x/W, (x+1)/W] and v ∈ [1 − (y+1)/H, 1 − y/H].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UvLayer {
    /// (U, 2): the coordinates.
    pub coords: Vec<[f64; 2]>,
    /// (F, 3): per triangle, its corners' indices into `coords`.
    pub triangles: Vec<[u32; 3]>,
}

impl UvLayer {
    /// The (u, v) of the three corners of triangle `f`. Indices must be valid
    /// ([`Mesh::validate`]).
    pub fn corners(&self, f: usize) -> [[f64; 2]; 3] {
        self.triangles[f].map(|i| self.coords[i as usize])
    }

    /// A layer with one coordinate per vertex, (V, 2), used by every corner of that vertex
    /// (PLY and glTF store them so).
    pub fn per_vertex(coords: Vec<[f64; 2]>, triangles: &[[u32; 3]]) -> UvLayer {
        UvLayer { coords, triangles: triangles.to_vec() }
    }
}

/// What [`read_mesh`] or [`Mesh::clean`] changed or noticed. Nothing is printed; a caller
/// shows [`MeshWarnings::messages`] as it sees fit.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MeshWarnings {
    /// Degenerate triangles removed (see the module docs for the test), including faces of
    /// fewer than three vertices in the file.
    pub degenerate_triangles: usize,
    /// Triangles kept that repeat an earlier triangle with the same orientation.
    pub duplicate_triangles: usize,
    /// Triangles kept that repeat an earlier triangle with the opposite orientation.
    pub opposite_triangles: usize,
    /// Vertices whose angle-weighted normals cancelled and which took the normal of an
    /// adjacent triangle instead.
    pub cancelled_normals: usize,
    /// Vertices used by no non-degenerate triangle (given a zero normal).
    pub unreferenced_vertices: usize,
    /// Normals from the file that were zero or not finite and were recomputed.
    pub replaced_file_normals: usize,
    /// Reader-specific notes (e.g. "OBJ normals differ per corner; recomputed").
    pub notes: Vec<String>,
}

impl MeshWarnings {
    /// True when nothing was changed or noticed.
    pub fn is_empty(&self) -> bool {
        self.messages().is_empty()
    }

    /// One human-readable line per non-zero count and per note.
    pub fn messages(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut count = |n: usize, what: &str| {
            if n > 0 {
                out.push(format!("{n} {what}"));
            }
        };
        count(self.degenerate_triangles, "degenerate (zero-area) triangles removed");
        count(self.duplicate_triangles, "duplicate triangles (kept)");
        count(self.opposite_triangles, "triangles duplicating another with opposite winding (kept)");
        count(
            self.cancelled_normals,
            "vertices whose face normals cancel took the normal of an adjacent triangle",
        );
        count(self.unreferenced_vertices, "vertices used by no triangle (zero normal)");
        count(self.replaced_file_normals, "zero or non-finite normals from the file recomputed");
        out.extend(self.notes.iter().cloned());
        out
    }
}

/// A mesh file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY (ASCII or binary; gzip is detected separately).
    Ply,
    /// STL (ASCII or binary).
    Stl,
    /// glTF 2.0, JSON (`.gltf`) or binary (`.glb`).
    Gltf,
}

impl MeshFormat {
    /// The short name used in error messages.
    pub fn name(self) -> &'static str {
        match self {
            MeshFormat::Obj => "OBJ",
            MeshFormat::Ply => "PLY",
            MeshFormat::Stl => "STL",
            MeshFormat::Gltf => "glTF",
        }
    }

    /// The format named by a file extension (case-insensitive, without the dot), if any.
    pub fn from_extension(ext: &str) -> Option<MeshFormat> {
        match ext.to_ascii_lowercase().as_str() {
            "obj" => Some(MeshFormat::Obj),
            "ply" => Some(MeshFormat::Ply),
            "stl" => Some(MeshFormat::Stl),
            "gltf" | "glb" => Some(MeshFormat::Gltf),
            _ => None,
        }
    }

    /// The format recognised from the first bytes alone, for the formats that have a magic:
    /// PLY (`ply` + newline), GLB (`glTF`). Text formats without a magic give `None`.
    pub fn from_magic(bytes: &[u8]) -> Option<MeshFormat> {
        if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
            Some(MeshFormat::Ply)
        } else if bytes.starts_with(b"glTF") {
            Some(MeshFormat::Gltf)
        } else {
            None
        }
    }
}

/// The gzip magic.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Read a mesh file, choosing the reader from its magic bytes or extension, then validate
/// and [`Mesh::clean`] it.
///
/// The reader is chosen by, in order: gzip magic (decompressed, then chosen again from the
/// inner bytes and the name without `.gz`); the PLY or GLB magic; the extension
/// (`.obj`, `.ply`, `.stl`, `.gltf`, `.glb`, case-insensitive); and last the content
/// (`solid` or a binary-STL size, `{` for glTF JSON, `v ` lines for OBJ). External glTF
/// buffers and OBJ material libraries are looked up relative to the file's directory.
///
/// # Errors
/// [`IoError::File`] if the file cannot be read; otherwise, wrapped in
/// [`IoError::InFile`] naming `path`: [`IoError::UnknownMeshFormat`],
/// [`IoError::IndexOutOfRange`], [`IoError::NonFinitePosition`], [`IoError::EmptyMesh`],
/// and the readers' parse errors ([`IoError::Corrupt`], [`IoError::Truncated`],
/// [`IoError::InvalidHeader`], [`IoError::Unsupported`]).
///
/// # Example
/// ```
/// let dir = std::env::temp_dir().join(format!("ylm-io-doc-mesh-{}", std::process::id()));
/// let path = dir.join("tri.obj");
/// ylm_io::write_atomic(&path, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
/// let (mesh, warnings) = ylm_io::mesh::read_mesh(&path).unwrap();
/// assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
/// assert_eq!(mesh.normals.unwrap()[0], [0.0, 0.0, 1.0]);
/// assert!(warnings.is_empty());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn read_mesh(path: impl AsRef<Path>) -> Result<(Mesh, MeshWarnings), IoError> {
    read_mesh_with(path, &ReadOptions::default())
}

/// How the colour values of a mesh file are encoded ("Colours" in the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColourEncoding {
    /// Each source's usual encoding, as the table says.
    #[default]
    Auto,
    /// Every colour value is sRGB-encoded: decoded to linear.
    Srgb,
    /// Every colour value is linear: taken as it is.
    Linear,
}

impl ColourEncoding {
    /// The linear value of a colour component `v` (scaled to [0, 1]) from a source whose
    /// usual encoding is sRGB when `srgb_by_default`.
    pub(crate) fn to_linear(self, v: f64, srgb_by_default: bool) -> f64 {
        let srgb = match self {
            ColourEncoding::Auto => srgb_by_default,
            ColourEncoding::Srgb => true,
            ColourEncoding::Linear => false,
        };
        if srgb {
            crate::png_io::srgb_to_linear(v)
        } else {
            v
        }
    }

    /// `"auto"`, `"srgb"` or `"linear"`.
    pub fn name(self) -> &'static str {
        match self {
            ColourEncoding::Auto => "auto",
            ColourEncoding::Srgb => "srgb",
            ColourEncoding::Linear => "linear",
        }
    }
}

impl std::str::FromStr for ColourEncoding {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(ColourEncoding::Auto),
            "srgb" => Ok(ColourEncoding::Srgb),
            "linear" => Ok(ColourEncoding::Linear),
            _ => Err(format!("{s:?}; expected \"auto\", \"srgb\" or \"linear\"")),
        }
    }
}

/// Settings of [`read_mesh_with`] and [`decode_mesh_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReadOptions {
    /// How the file's colour values are encoded (default: each format's usual encoding).
    pub colours: ColourEncoding,
}

/// [`read_mesh`] with [`ReadOptions`].
///
/// # Errors
/// As [`read_mesh`].
pub fn read_mesh_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<(Mesh, MeshWarnings), IoError> {
    let path = path.as_ref();
    let bytes = crate::read_file(path)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    decode_mesh_named_with(&bytes, &name, path.parent(), opts).map_err(|e| e.in_file(path))
}

/// Decode an in-memory mesh file whose name (for the extension) is `name`, as
/// [`read_mesh`] does. `base_dir` is where external glTF buffers and OBJ material
/// libraries are looked up (`None`: external glTF buffers are an error, OBJ materials are
/// not read).
///
/// # Errors
/// As [`read_mesh`], unwrapped.
pub fn decode_mesh_named(
    bytes: &[u8],
    name: &str,
    base_dir: Option<&Path>,
) -> Result<(Mesh, MeshWarnings), IoError> {
    decode_mesh_named_with(bytes, name, base_dir, &ReadOptions::default())
}

/// [`decode_mesh_named`] with [`ReadOptions`].
///
/// # Errors
/// As [`read_mesh`], unwrapped.
pub fn decode_mesh_named_with(
    bytes: &[u8],
    name: &str,
    base_dir: Option<&Path>,
    opts: &ReadOptions,
) -> Result<(Mesh, MeshWarnings), IoError> {
    let lower = name.to_ascii_lowercase();
    if bytes.starts_with(&GZIP_MAGIC) {
        let inner = gunzip(bytes)?;
        let inner_name = lower.strip_suffix(".gz").unwrap_or(&lower);
        if inner.starts_with(&GZIP_MAGIC) {
            return Err(IoError::Unsupported {
                format: "gzip",
                what: "a gzip file inside a gzip file".to_string(),
            });
        }
        return decode_mesh_named_with(&inner, inner_name, base_dir, opts);
    }
    let ext = Path::new(&lower).extension().and_then(|e| e.to_str()).unwrap_or("");
    let format = MeshFormat::from_magic(bytes)
        .or_else(|| MeshFormat::from_extension(ext))
        .or_else(|| sniff_text(bytes))
        .ok_or_else(|| IoError::UnknownMeshFormat {
            found: format!(
                "extension {:?} and first bytes {}",
                ext,
                crate::error::hex_prefix(bytes, 8)
            ),
        })?;
    decode_mesh_with(bytes, format, base_dir, opts)
}

/// Decode an in-memory mesh file in a known format, validate it and [`Mesh::clean`] it.
///
/// # Errors
/// As [`read_mesh`], unwrapped.
pub fn decode_mesh(
    bytes: &[u8],
    format: MeshFormat,
    base_dir: Option<&Path>,
) -> Result<(Mesh, MeshWarnings), IoError> {
    decode_mesh_with(bytes, format, base_dir, &ReadOptions::default())
}

/// [`decode_mesh`] with [`ReadOptions`].
///
/// # Errors
/// As [`read_mesh`], unwrapped.
pub fn decode_mesh_with(
    bytes: &[u8],
    format: MeshFormat,
    base_dir: Option<&Path>,
    opts: &ReadOptions,
) -> Result<(Mesh, MeshWarnings), IoError> {
    let enc = opts.colours;
    let (mut mesh, notes, skipped) = match format {
        MeshFormat::Obj => obj::decode(bytes, base_dir, enc)?,
        MeshFormat::Ply => ply::decode(bytes, enc)?,
        MeshFormat::Stl => stl::decode(bytes)?,
        MeshFormat::Gltf => gltf::decode(bytes, base_dir, enc)?,
    };
    mesh.validate_as(format.name())?;
    let mut warnings = mesh.clean_as(format.name())?;
    warnings.degenerate_triangles += skipped;
    warnings.notes.extend(notes);
    Ok((mesh, warnings))
}

/// Guess a text format without magic from its first bytes.
fn sniff_text(bytes: &[u8]) -> Option<MeshFormat> {
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    let head = &bytes[start..];
    if stl::looks_binary(bytes) || head.starts_with(b"solid") {
        Some(MeshFormat::Stl)
    } else if head.starts_with(b"{") {
        Some(MeshFormat::Gltf)
    } else if head.starts_with(b"v ") || head.starts_with(b"#") || head.starts_with(b"o ") || head.starts_with(b"mtllib") {
        Some(MeshFormat::Obj)
    } else {
        None
    }
}

/// Decompress a gzip stream (all members), refusing more than [`MAX_MESH_BYTES`].
fn gunzip(bytes: &[u8]) -> Result<Vec<u8>, IoError> {
    use std::io::Read;
    let mut out = Vec::new();
    let mut dec = flate2::read::MultiGzDecoder::new(bytes).take(MAX_MESH_BYTES + 1);
    dec.read_to_end(&mut out).map_err(|e| IoError::Corrupt {
        format: "gzip",
        location: "compressed data".to_string(),
        message: e.to_string(),
    })?;
    if out.len() as u64 > MAX_MESH_BYTES {
        return Err(IoError::Unsupported {
            format: "gzip",
            what: format!("a mesh that decompresses to more than {MAX_MESH_BYTES} bytes (ylm_io::mesh::MAX_MESH_BYTES)"),
        });
    }
    Ok(out)
}

/// Run a third-party parser, turning a panic inside it into [`IoError::Corrupt`]: the
/// crates are checked and their inputs pre-validated where they are known to panic, and this
/// is the backstop that keeps the "never panic on bad input" contract.
pub(crate) fn guard<T>(format: &'static str, f: impl FnOnce() -> Result<T, IoError>) -> Result<T, IoError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        Err(IoError::Corrupt {
            format,
            location: "file".to_string(),
            message: format!("the parser failed on malformed data ({what})"),
        })
    })
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The unnormalised normal $(\mathbf p_1-\mathbf p_0)\times(\mathbf p_2-\mathbf p_0)$ of a
/// triangle (twice its area in length), or `None` if the triangle is degenerate (module
/// docs). Indices must be in range.
pub fn triangle_normal(positions: &[[f64; 3]], t: [u32; 3]) -> Option<[f64; 3]> {
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return None;
    }
    let [a, b, c] = t.map(|i| positions[i as usize]);
    let (e0, e1, e2) = (sub(b, a), sub(c, a), sub(c, b));
    let n = cross(e0, e1);
    let l2 = dot(e0, e0).max(dot(e1, e1)).max(dot(e2, e2));
    // Written so that NaN (never present after validation) also counts as degenerate.
    let big_enough = norm(n) > 4.0 * f64::EPSILON * l2;
    if !big_enough {
        return None;
    }
    Some(n)
}

/// The angle at corner `k` of triangle `t` (the weight $\alpha_f(v)$ of the module docs).
fn corner_angle(positions: &[[f64; 3]], t: [u32; 3], k: usize) -> f64 {
    let p = positions[t[k] as usize];
    let e1 = sub(positions[t[(k + 1) % 3] as usize], p);
    let e2 = sub(positions[t[(k + 2) % 3] as usize], p);
    norm(cross(e1, e2)).atan2(dot(e1, e2))
}

/// Per-vertex values (V, 3) from per-face values (F, 3): at each vertex the mean of its
/// non-degenerate faces' values weighted by the face's angle there (module docs,
/// "Colours"). A vertex no non-degenerate face uses takes the value of its first face, or
/// zero if it has none. Indices must be in range.
pub(crate) fn face_to_vertex_values(positions: &[[f64; 3]], triangles: &[[u32; 3]], face_values: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let nv = positions.len();
    let mut sum = vec![[0.0f64; 3]; nv];
    let mut weight = vec![0.0f64; nv];
    let mut first: Vec<Option<[f64; 3]>> = vec![None; nv];
    for (&t, &k) in triangles.iter().zip(face_values) {
        let usable = triangle_normal(positions, t).is_some();
        for c in 0..3 {
            let v = t[c] as usize;
            first[v].get_or_insert(k);
            if usable {
                let a = corner_angle(positions, t, c);
                sum[v].iter_mut().zip(k).for_each(|(s, x)| *s += a * x);
                weight[v] += a;
            }
        }
    }
    (0..nv)
        .map(|v| if weight[v] > 0.0 { sum[v].map(|s| s / weight[v]) } else { first[v].unwrap_or([0.0; 3]) })
        .collect()
}

impl Mesh {
    /// A mesh from its arrays, validated (see [`Mesh::validate`]). Nothing is cleaned.
    ///
    /// # Errors
    /// As [`Mesh::validate`].
    pub fn new(
        positions: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
        normals: Option<Vec<[f64; 3]>>,
    ) -> Result<Mesh, IoError> {
        let m = Mesh { positions, triangles, normals, colours: None, uvs: None };
        m.validate()?;
        Ok(m)
    }

    /// This mesh with texture coordinates, validated.
    ///
    /// # Errors
    /// [`IoError::BadUv`] for a layer whose triangle count is not F, a corner index past
    /// the coordinates, or a non-finite coordinate.
    pub fn with_uvs(mut self, uvs: UvLayer) -> Result<Mesh, IoError> {
        self.uvs = Some(uvs);
        self.validate()?;
        Ok(self)
    }

    /// This mesh with per-vertex linear RGB colours (V, 3), validated.
    ///
    /// # Errors
    /// [`IoError::ShapeMismatch`] for a length other than V, [`IoError::BadColour`] for a
    /// component that is negative or not finite.
    pub fn with_colours(mut self, colours: Vec<[f64; 3]>) -> Result<Mesh, IoError> {
        self.colours = Some(colours);
        self.validate()?;
        Ok(self)
    }

    /// Number of vertices V.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles F.
    pub fn n_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Check the mesh: at least one vertex and one triangle, finite positions, indices in
    /// range, normals (if any) one per vertex.
    ///
    /// # Errors
    /// [`IoError::EmptyMesh`], [`IoError::NonFinitePosition`] naming the first bad vertex,
    /// [`IoError::IndexOutOfRange`] naming the first bad triangle and index,
    /// [`IoError::ShapeMismatch`] for a normals or colours array of the wrong length,
    /// [`IoError::BadColour`] naming the first colour that is negative or not finite.
    pub fn validate(&self) -> Result<(), IoError> {
        self.validate_as("mesh")
    }

    pub(crate) fn validate_as(&self, format: &'static str) -> Result<(), IoError> {
        if self.positions.is_empty() {
            return Err(IoError::EmptyMesh { format, what: "no vertices".to_string() });
        }
        if let Some(vertex) = self.positions.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(IoError::NonFinitePosition { format, vertex, position: self.positions[vertex] });
        }
        let nv = self.positions.len();
        for (face, t) in self.triangles.iter().enumerate() {
            if let Some(&i) = t.iter().find(|&&i| i as usize >= nv) {
                return Err(IoError::IndexOutOfRange { format, face, index: i as i64, n_vertices: nv });
            }
        }
        if self.triangles.is_empty() {
            return Err(IoError::EmptyMesh {
                format,
                what: format!("{nv} vertices but no triangles (a point cloud?)"),
            });
        }
        if let Some(n) = &self.normals {
            if n.len() != nv {
                return Err(IoError::ShapeMismatch {
                    what: "normals (V, 3)".to_string(),
                    expected: nv,
                    got: n.len(),
                });
            }
        }
        if let Some(c) = &self.colours {
            if c.len() != nv {
                return Err(IoError::ShapeMismatch { what: "colours (V, 3)".to_string(), expected: nv, got: c.len() });
            }
            if let Some(vertex) = c.iter().position(|k| !k.iter().all(|x| x.is_finite() && *x >= 0.0)) {
                return Err(IoError::BadColour { format, vertex, colour: c[vertex] });
            }
        }
        if let Some(uv) = &self.uvs {
            let bad = |message: String| Err(IoError::BadUv { format, message });
            if uv.triangles.len() != self.triangles.len() {
                return bad(format!(
                    "{} triangles of corner indices for a mesh of {} triangles; expected one per triangle",
                    uv.triangles.len(),
                    self.triangles.len()
                ));
            }
            if let Some(k) = uv.coords.iter().position(|c| !(c[0].is_finite() && c[1].is_finite())) {
                return bad(format!("coordinate {k} is ({}, {}); expected finite values", uv.coords[k][0], uv.coords[k][1]));
            }
            let nu = uv.coords.len();
            if let Some((face, t)) = uv.triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i as usize >= nu)) {
                return bad(format!("triangle {face} has corner indices {t:?}, but there are {nu} coordinates (valid indices 0..{nu})"));
            }
        }
        Ok(())
    }

    /// The axis-aligned bounding box `(min, max)` of the positions; `None` when empty.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        }))
    }

    /// The length of the bounding box's diagonal (0 for an empty mesh).
    pub fn diagonal(&self) -> f64 {
        self.bounds().map_or(0.0, |(lo, hi)| norm(sub(hi, lo)))
    }

    /// Angle-weighted vertex normals (module docs), (V, 3), with the fallback for cancelled
    /// sums; vertices used by no non-degenerate triangle get `[0, 0, 0]`. Also returns
    /// `(cancelled, unreferenced)` counts.
    ///
    /// # Panics
    /// If an index is out of range (call [`Mesh::validate`] first).
    pub fn angle_weighted_normals(&self) -> (Vec<[f64; 3]>, usize, usize) {
        let nv = self.positions.len();
        let mut sum = vec![[0.0f64; 3]; nv];
        let mut weight = vec![0.0f64; nv];
        // Largest adjacent non-degenerate triangle per vertex: (twice its area, its unit normal).
        let mut best: Vec<(f64, [f64; 3])> = vec![(0.0, [0.0; 3]); nv];
        for &t in &self.triangles {
            let Some(n) = triangle_normal(&self.positions, t) else { continue };
            let area2 = norm(n);
            let unit = scale(n, 1.0 / area2);
            for k in 0..3 {
                let v = t[k] as usize;
                let alpha = corner_angle(&self.positions, t, k);
                for c in 0..3 {
                    sum[v][c] += alpha * unit[c];
                }
                weight[v] += alpha;
                if area2 > best[v].0 {
                    best[v] = (area2, unit);
                }
            }
        }
        let (mut cancelled, mut unreferenced) = (0, 0);
        let normals = (0..nv)
            .map(|v| {
                let len = norm(sum[v]);
                if best[v].0 == 0.0 {
                    unreferenced += 1;
                    [0.0; 3]
                } else if len > 1e-6 * weight[v] {
                    scale(sum[v], 1.0 / len)
                } else {
                    cancelled += 1;
                    best[v].1
                }
            })
            .collect();
        (normals, cancelled, unreferenced)
    }

    /// Clean the mesh for rendering (module docs): remove degenerate triangles, count
    /// duplicate and opposite ones, and set unit per-vertex normals (from the file where
    /// usable, otherwise angle-weighted).
    ///
    /// # Errors
    /// [`IoError::EmptyMesh`] if no non-degenerate triangle remains; the errors of
    /// [`Mesh::validate`] (cleaning needs a valid mesh).
    pub fn clean(&mut self) -> Result<MeshWarnings, IoError> {
        self.validate()?;
        self.clean_as("mesh")
    }

    /// [`Mesh::clean`] on a mesh already validated.
    pub(crate) fn clean_as(&mut self, format: &'static str) -> Result<MeshWarnings, IoError> {
        let mut w = MeshWarnings::default();
        let before = self.triangles.len();
        let positions = &self.positions;
        let keep: Vec<bool> = self.triangles.iter().map(|&t| triangle_normal(positions, t).is_some()).collect();
        // (`retain` visits the elements in order)
        let mut it = keep.iter();
        self.triangles.retain(|_| it.next().copied().unwrap_or(false));
        if let Some(uv) = &mut self.uvs {
            // the corner indices follow their triangles
            let mut it = keep.iter();
            uv.triangles.retain(|_| it.next().copied().unwrap_or(false));
        }
        w.degenerate_triangles = before - self.triangles.len();
        if self.triangles.is_empty() {
            return Err(IoError::EmptyMesh {
                format,
                what: format!("no triangles left: all {before} are degenerate (zero area or repeated vertices)"),
            });
        }
        // Duplicates and opposites: canonical key = the cyclic rotation starting at the smallest
        // index, then the other two sorted; the orientation is whether they were in order.
        let mut seen: std::collections::HashMap<[u32; 3], bool> = std::collections::HashMap::new();
        for &t in &self.triangles {
            let r = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
            let (a, x, y) = (t[r], t[(r + 1) % 3], t[(r + 2) % 3]);
            let key = [a, x.min(y), x.max(y)];
            match seen.get(&key) {
                None => {
                    seen.insert(key, x < y);
                }
                Some(&o) if o == (x < y) => w.duplicate_triangles += 1,
                Some(_) => w.opposite_triangles += 1,
            }
        }
        let (computed, cancelled, unreferenced) = self.angle_weighted_normals();
        w.unreferenced_vertices = unreferenced;
        match &mut self.normals {
            None => {
                w.cancelled_normals = cancelled;
                self.normals = Some(computed);
            }
            Some(file) => {
                for (n, c) in file.iter_mut().zip(&computed) {
                    // Scale by the largest component first, so tiny (even subnormal) normals
                    // keep their direction instead of underflowing to a zero length.
                    let big = n[0].abs().max(n[1].abs()).max(n[2].abs());
                    if big.is_finite() && big > 0.0 && n.iter().all(|x| x.is_finite()) {
                        let m = n.map(|x| x / big);
                        *n = scale(m, 1.0 / norm(m));
                    } else {
                        *n = *c;
                        w.replaced_file_normals += 1;
                    }
                }
            }
        }
        Ok(w)
    }
}
