//! Wavefront OBJ through the `tobj` crate.
//!
//! - Faces are fan-triangulated by `tobj`; points and lines are ignored.
//! - Colours (see [`super`], "Colours"): `v x y z r g b` vertex colours where every vertex
//!   has one (sRGB, decoded); otherwise the `Kd` of each face's material, from the `mtllib`
//!   files looked up relative to the OBJ's directory. Faces without a material or without
//!   `Kd` then take [`DEFAULT_KD`], counted in a note. A material file that cannot be read
//!   is a note, not an error (the mesh is still usable), and leaves the mesh without colours.
//! - `tobj` gives each object/group (`o`, `g`, `usemtl`) its own vertex array. They are put
//!   back into **one index space**: a vertex of a later group whose position is bit-for-bit
//!   that of a vertex of an earlier group (which is what a `v` line shared by two groups
//!   becomes) is the same vertex. Within one group, distinct `v` lines stay distinct.
//!   Vertices no face refers to are dropped (by `tobj`).
//! - Texture coordinates (`vt`) are indexed per face corner in OBJ and stay so
//!   ([`super::UvLayer`]): a vertex on a UV seam stays one vertex. If some faces have
//!   none, the mesh gets none (a note says so).
//! - Normals (`vn`) are indexed per face corner in OBJ. They are kept as per-vertex normals
//!   when every corner of a vertex carries the same normal; otherwise (hard edges, or faces
//!   without normals) they are dropped with a note and recomputed.

use super::Mesh;
use crate::error::IoError;
use std::collections::HashMap;
use std::path::Path;

const FORMAT: &str = "OBJ";

/// The diffuse colour of a face with no material or no `Kd` in a file whose other faces
/// have one: 0.8 grey, the default base colour Blender gives such faces.
pub const DEFAULT_KD: [f64; 3] = [0.8; 3];

/// Read a material library named by `mtllib`, relative to `base_dir`; why it failed goes
/// into `failed`.
fn load_mtl(base_dir: Option<&Path>, name: &Path, failed: &std::cell::RefCell<Vec<String>>) -> tobj::MTLLoadResult {
    let fail = |why: String| {
        failed.borrow_mut().push(format!("{}: {why}", name.display()));
        tobj::LoadError::OpenFileFailed
    };
    let dir = base_dir.ok_or_else(|| fail("no directory to look in (the OBJ was not read from a file)".to_string()))?;
    let bytes = crate::read_file(&dir.join(name)).map_err(|e| fail(e.to_string()))?;
    tobj::load_mtl_buf(&mut std::io::Cursor::new(bytes)).map_err(|e| fail(format!("tobj: {e}")))
}

/// Decode an OBJ file: the mesh (unvalidated), notes, and the count of skipped faces.
/// `base_dir` is where `mtllib` files are looked up (`None`: materials are not read).
/// `enc`: how the colour values are encoded (`Kd` linear and `v` colours sRGB by default).
pub(crate) fn decode(bytes: &[u8], base_dir: Option<&Path>, enc: super::ColourEncoding) -> Result<(Mesh, Vec<String>, usize), IoError> {
    // `..Default::default()` fills the fields of tobj's optional features, if enabled.
    #[allow(clippy::needless_update)]
    let opts = tobj::LoadOptions {
        single_index: false,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let failed = std::cell::RefCell::new(Vec::new());
    let (models, materials) = super::guard(FORMAT, || {
        let mut reader = std::io::Cursor::new(bytes);
        match tobj::load_obj_buf(&mut reader, &opts, |p| load_mtl(base_dir, p, &failed)) {
            Ok(r) => Ok(r),
            Err(tobj::LoadError::FaceVertexOutOfBounds) => Err(locate_bad_index(bytes)),
            Err(e) => Err(IoError::Corrupt {
                format: FORMAT,
                location: "file".to_string(),
                message: format!("tobj: {e}"),
            }),
        }
    })?;

    // tobj gives a corner without `vt` (or `vn`) the previous corner's index: look for them
    let (all_vt, all_vn) = corners_have_vt_vn(bytes);
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // Per global vertex: its `v x y z r g b` colour (sRGB), if every vertex has one.
    let mut vertex_colour: Vec<[f64; 3]> = Vec::new();
    let all_vertex_colours = !models.is_empty() && models.iter().all(|m| m.mesh.vertex_color.len() == m.mesh.positions.len());
    // Per triangle: the Kd of its material, if it has one.
    let mut face_kd: Vec<Option<[f64; 3]>> = Vec::new();
    let mut notes: Vec<String> = failed
        .into_inner()
        .into_iter()
        .map(|f| format!("OBJ material library {f}; its materials have no colour"))
        .collect();
    let materials = materials.unwrap_or_default();
    // Per global vertex: the normal of its first corner, and whether every corner agreed.
    let mut corner_normal: Vec<Option<[f64; 3]>> = Vec::new();
    let mut normals_ok = all_vn;
    let mut earlier: HashMap<[u64; 3], u32> = HashMap::new();
    // texture coordinates (all models' `vt`, in one array) and per triangle its corners'
    let (mut uv_coords, mut uv_triangles): (Vec<[f64; 2]>, Vec<[u32; 3]>) = (Vec::new(), Vec::new());
    let mut uvs_ok = all_vt;
    for model in &models {
        let m = &model.mesh;
        let first_new = positions.len();
        let local: Vec<u32> = m
            .positions
            .chunks_exact(3)
            .enumerate()
            .map(|(j, p)| {
                let p = [p[0], p[1], p[2]];
                let key = p.map(canonical_bits);
                earlier.get(&key).copied().unwrap_or_else(|| {
                    positions.push(p);
                    corner_normal.push(None);
                    if all_vertex_colours {
                        let c = m.vertex_color.get(3 * j..3 * j + 3).unwrap_or(&[0.0; 3]);
                        vertex_colour.push([c[0], c[1], c[2]]);
                    }
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        let kd = m.material_id.and_then(|i| materials.get(i)).and_then(|mat| mat.diffuse);
        for (i, p) in positions.iter().enumerate().skip(first_new) {
            earlier.entry(p.map(canonical_bits)).or_insert(i as u32);
        }
        let has_normals = !m.normals.is_empty() && m.normal_indices.len() == m.indices.len();
        normals_ok &= has_normals;
        let has_uvs = !m.texcoords.is_empty() && m.texcoord_indices.len() == m.indices.len();
        uvs_ok &= has_uvs;
        let uv_base = uv_coords.len() as u32;
        if has_uvs {
            uv_coords.extend(m.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]));
        }
        for (k, tri) in m.indices.chunks_exact(3).enumerate() {
            // tobj checked the indices against its own arrays; `get` keeps this panic-free.
            let mut t = [0u32; 3];
            for c in 0..3 {
                let g = *local.get(tri[c] as usize).ok_or_else(|| internal(k))?;
                t[c] = g;
                if has_normals {
                    let ni = m.normal_indices[3 * k + c] as usize;
                    let n = m.normals.get(3 * ni..3 * ni + 3).ok_or_else(|| internal(k))?;
                    let n = [n[0], n[1], n[2]];
                    match corner_normal[g as usize] {
                        None => corner_normal[g as usize] = Some(n),
                        Some(prev) if prev == n => {}
                        Some(_) => normals_ok = false,
                    }
                }
            }
            if has_uvs {
                let mut u = [0u32; 3];
                for (c, uc) in u.iter_mut().enumerate() {
                    let ti = m.texcoord_indices[3 * k + c];
                    if ti as usize >= m.texcoords.len() / 2 {
                        return Err(internal(k));
                    }
                    *uc = uv_base + ti;
                }
                uv_triangles.push(u);
            }
            triangles.push(t);
            face_kd.push(kd);
        }
    }
    let any_normals = models.iter().any(|m| !m.mesh.normals.is_empty());
    let normals = if any_normals && normals_ok && corner_normal.iter().all(Option::is_some) {
        Some(corner_normal.into_iter().map(|n| n.unwrap_or([0.0; 3])).collect())
    } else {
        if any_normals {
            notes.push(
                "OBJ normals are not one per vertex (they differ between the corners of a vertex, \
                 or some faces have none); recomputed angle-weighted vertex normals"
                    .to_string(),
            );
        }
        None
    };
    let colours = if all_vertex_colours {
        Some(vertex_colour.iter().map(|c| c.map(|v| enc.to_linear(v, true))).collect())
    } else if face_kd.iter().any(Option::is_some) {
        let missing = face_kd.iter().filter(|k| k.is_none()).count();
        if missing > 0 {
            notes.push(format!(
                "{missing} OBJ triangles have no material colour (Kd); they take {} (ylm_io::mesh::obj::DEFAULT_KD)",
                DEFAULT_KD[0]
            ));
        }
        // decoded per face, before the angle-weighted mean (a mean of linear values)
        let kd: Vec<[f64; 3]> = face_kd.iter().map(|k| k.unwrap_or(DEFAULT_KD).map(|v| enc.to_linear(v, false))).collect();
        Some(super::face_to_vertex_values(&positions, &triangles, &kd))
    } else {
        None
    };
    let any_uvs = models.iter().any(|m| !m.mesh.texcoords.is_empty());
    let uvs = if any_uvs && uvs_ok {
        Some(super::UvLayer { coords: uv_coords, triangles: uv_triangles })
    } else {
        if any_uvs {
            notes.push("OBJ texture coordinates (vt) are missing on some faces; the mesh has none".to_string());
        }
        None
    };
    if materials.iter().any(|m| m.diffuse_texture.is_some()) {
        notes.push("OBJ materials have diffuse textures (map_Kd); textures are not read, Kd is used".to_string());
    }
    Ok((Mesh { positions, triangles, normals, colours, uvs }, notes, 0))
}

/// Whether every corner of every `f` line names a texture coordinate (`v/vt`, `v/vt/vn`)
/// and whether every one names a normal (`v//vn`, `v/vt/vn`).
fn corners_have_vt_vn(bytes: &[u8]) -> (bool, bool) {
    let (mut vt, mut vn) = (true, true);
    for line in bytes.split(|&b| b == b'\n') {
        let mut tokens = line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty());
        if tokens.next() != Some(b"f") {
            continue;
        }
        for corner in tokens {
            let mut parts = corner.split(|&b| b == b'/').skip(1);
            vt &= parts.next().is_some_and(|p| !p.is_empty());
            vn &= parts.next().is_some_and(|p| !p.is_empty());
        }
    }
    (vt, vn)
}

/// Bits of a coordinate with -0.0 folded into +0.0, for welding equal positions.
pub(crate) fn canonical_bits(x: f64) -> u64 {
    if x == 0.0 {
        0
    } else {
        x.to_bits()
    }
}

fn internal(k: usize) -> IoError {
    IoError::Corrupt {
        format: FORMAT,
        location: format!("triangle {k}"),
        message: "tobj returned an index outside its own arrays".to_string(),
    }
}

/// `tobj` reports only that some face index is out of bounds; find which, so the error
/// names the face (zero-based `f` line number) and the index (zero-based, as resolved).
fn locate_bad_index(bytes: &[u8]) -> IoError {
    let text = String::from_utf8_lossy(bytes);
    let is = |l: &str, k: &str| l.split_whitespace().next() == Some(k);
    let n_total = text.lines().filter(|l| is(l, "v")).count();
    let mut n_so_far = 0i64;
    let mut face = 0usize;
    for line in text.lines() {
        if is(line, "v") {
            n_so_far += 1;
        } else if is(line, "f") {
            for tok in line.split_whitespace().skip(1) {
                let Some(Ok(i)) = tok.split('/').next().map(str::parse::<i64>) else { continue };
                // OBJ: positive = 1-based, negative = relative to the vertices read so far.
                let zero_based = if i > 0 { i - 1 } else { n_so_far + i };
                if i == 0 || zero_based < 0 || zero_based >= n_total as i64 {
                    return IoError::IndexOutOfRange {
                        format: FORMAT,
                        face,
                        index: zero_based,
                        n_vertices: n_total,
                    };
                }
            }
            face += 1;
        }
    }
    IoError::Corrupt {
        format: FORMAT,
        location: "faces".to_string(),
        message: "a face refers to a vertex that does not exist".to_string(),
    }
}
