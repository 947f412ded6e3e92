//! glTF 2.0, JSON (`.gltf`) and binary (`.glb`), through the `gltf` crate.
//!
//! The `gltf` crate parses and validates the JSON (and the GLB container); this module
//! loads the buffers (the GLB `BIN` chunk, `data:` URIs in base64, or files relative to the
//! `.gltf`'s directory), checks every accessor it reads against its buffer view and buffer
//! (so a lying file is an error, not a panic), and reads the data itself.
//!
//! **Which triangles.** The node trees of the default scene (else the first scene; with no
//! scene, every node without a parent; with no node, every mesh untransformed) are walked;
//! every primitive of every mesh a node refers to is added with the node's world transform
//! $M = M_{root}\cdots M_{node}$ applied: positions $M\mathbf p$, normals
//! $M_{3\times3}^{-T}\mathbf n$ renormalised. Under a mirroring transform ($\det M < 0$) each
//! triangle's winding is reversed so it stays counter-clockwise seen from outside. Only
//! mode 4 (`TRIANGLES`) primitives are read; others are skipped with a note. Positions and
//! normals must be `VEC3` `FLOAT` (quantized and sparse accessors are [`IoError::Unsupported`]).
//! Vertices of different primitives are not welded. Normals are kept only if every
//! primitive read has them.
//!
//! **Colours** (linear, as the glTF spec defines them): a vertex's colour is its material's
//! `baseColorFactor` (RGB; alpha not read) times its `COLOR_0` (`VEC3` or `VEC4`; `FLOAT`,
//! or normalised `UNSIGNED_BYTE` / `UNSIGNED_SHORT`). A primitive without a material takes
//! the spec's default material (factor 1), one without `COLOR_0` the colour 1. The mesh has
//! colours when some primitive has a material or a `COLOR_0`. `baseColorTexture` is not
//! read (a note says so).

use super::Mesh;
use crate::error::IoError;
use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::buffer::Source;
use ::gltf::mesh::Mode;
use base64::Engine as _;
use std::path::Path;

const FORMAT: &str = "glTF";

fn corrupt(location: impl Into<String>, message: impl Into<String>) -> IoError {
    IoError::Corrupt { format: FORMAT, location: location.into(), message: message.into() }
}

/// Decode a glTF or GLB file: the mesh (unvalidated), notes, and skipped faces (0).
/// `enc`: how the colour values are encoded (linear by default, as the spec says).
pub(crate) fn decode(bytes: &[u8], base_dir: Option<&Path>, enc: super::ColourEncoding) -> Result<(Mesh, Vec<String>, usize), IoError> {
    super::guard(FORMAT, || decode_inner(bytes, base_dir, enc))
}

fn decode_inner(bytes: &[u8], base_dir: Option<&Path>, enc: super::ColourEncoding) -> Result<(Mesh, Vec<String>, usize), IoError> {
    let g = ::gltf::Gltf::from_slice_without_validation(bytes)
        .map_err(|e| corrupt("JSON / GLB container", e.to_string()))?;
    let root = g.document.into_json();
    // gltf-json 1.4.1's validation indexes `accessors[POSITION]` before checking the index
    // (it panics on a file whose POSITION names a missing accessor): check that first.
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            if let Some(a) = p.attributes.values().find(|a| a.value() >= root.accessors.len()) {
                return Err(corrupt(
                    format!("mesh {mi} primitive {pi}"),
                    format!("attribute accessor {} does not exist ({} accessors)", a.value(), root.accessors.len()),
                ));
            }
        }
    }
    let doc = &::gltf::Document::from_json(root).map_err(|e| corrupt("JSON", e.to_string()))?;
    let blob = g.blob;
    let buffers = load_buffers(doc, blob.as_deref(), base_dir)?;

    let mut out = Mesh::default();
    let mut normals: Vec<[f64; 3]> = Vec::new();
    let mut all_normals = true;
    let mut colours: Vec<[f64; 3]> = Vec::new();
    let mut any_colour = false;
    // per vertex, (u, 1 − v) of TEXCOORD_0; whether every primitive has it
    let mut texcoords: Vec<[f64; 2]> = Vec::new();
    let mut all_texcoords = true;
    let mut skipped_modes: Vec<String> = Vec::new();
    let mut notes = Vec::new();

    // (mesh, world transform) instances.
    let mut instances: Vec<(::gltf::Mesh, [[f64; 4]; 4])> = Vec::new();
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    if doc.scenes().len() > 1 {
        notes.push(format!(
            "glTF has {} scenes; read scene {} only",
            doc.scenes().len(),
            scene.as_ref().map_or(0, |s| s.index())
        ));
    }
    let roots: Vec<::gltf::Node> = match &scene {
        Some(s) => s.nodes().collect(),
        None => {
            let mut has_parent = vec![false; doc.nodes().len()];
            for n in doc.nodes() {
                for c in n.children() {
                    has_parent[c.index()] = true;
                }
            }
            doc.nodes().filter(|n| !has_parent[n.index()]).collect()
        }
    };
    if doc.nodes().len() == 0 {
        instances.extend(doc.meshes().map(|m| (m, IDENTITY)));
    } else {
        // Each node is visited once: valid glTF node graphs are disjoint trees, and this also
        // stops cycles and shared children in invalid ones.
        let mut visited = vec![false; doc.nodes().len()];
        // Depth first in file order: siblings are pushed in reverse so the first pops first.
        let mut stack: Vec<(::gltf::Node, [[f64; 4]; 4])> = roots.into_iter().rev().map(|n| (n, IDENTITY)).collect();
        while let Some((node, parent)) = stack.pop() {
            if std::mem::replace(&mut visited[node.index()], true) {
                continue;
            }
            let local = node.transform().matrix().map(|c| c.map(f64::from));
            let world = mat_mul(&parent, &local);
            if let Some(m) = node.mesh() {
                instances.push((m, world));
            }
            let children: Vec<_> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world)));
        }
    }

    for (mesh, m) in &instances {
        let lin = [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]];
        let det = det3(&lin);
        let normal_mat = inverse_transpose(&lin, det);
        for prim in mesh.primitives() {
            if prim.mode() != Mode::Triangles {
                skipped_modes.push(format!("{:?}", prim.mode()));
                continue;
            }
            let where_ = format!("mesh {} primitive {}", mesh.index(), prim.index());
            let pos_acc = prim
                .get(&::gltf::Semantic::Positions)
                .ok_or_else(|| corrupt(&where_, "primitive has no POSITION attribute"))?;
            let pos = read_vec3(&pos_acc, &buffers, &format!("{where_} POSITION"))?;
            let nrm = match prim.get(&::gltf::Semantic::Normals) {
                Some(a) => Some(read_vec3(&a, &buffers, &format!("{where_} NORMAL"))?),
                None => None,
            };
            if nrm.as_ref().is_some_and(|n| n.len() != pos.len()) {
                return Err(corrupt(&where_, "NORMAL and POSITION accessors differ in count"));
            }
            let factor = prim.material().index().map(|_| prim.material().pbr_metallic_roughness().base_color_factor());
            let colour_0 = match prim.get(&::gltf::Semantic::Colors(0)) {
                Some(a) => Some(read_colour(&a, &buffers, &format!("{where_} COLOR_0"))?),
                None => None,
            };
            if colour_0.as_ref().is_some_and(|c| c.len() != pos.len()) {
                return Err(corrupt(&where_, "COLOR_0 and POSITION accessors differ in count"));
            }
            match prim.get(&::gltf::Semantic::TexCoords(0)) {
                Some(a) => {
                    let t = read_texcoord(&a, &buffers, &format!("{where_} TEXCOORD_0"))?;
                    if t.len() != pos.len() {
                        return Err(corrupt(&where_, "TEXCOORD_0 and POSITION accessors differ in count"));
                    }
                    texcoords.extend(t.iter().map(|t| [t[0], 1.0 - t[1]]));
                }
                None => all_texcoords = false,
            }
            any_colour |= factor.is_some() || colour_0.is_some();
            let f = factor.unwrap_or([1.0; 4]);
            let f = [f[0], f[1], f[2]].map(|v| enc.to_linear(f64::from(v), false));
            match &colour_0 {
                Some(c) => colours.extend(c.iter().map(|c| [0, 1, 2].map(|k| f[k] * enc.to_linear(c[k], false)))),
                None => colours.extend(std::iter::repeat_n(f, pos.len())),
            }
            let base = out.positions.len();
            let nv = pos.len();
            if base + nv > u32::MAX as usize {
                return Err(IoError::Unsupported { format: FORMAT, what: "more than 2^32 - 1 vertices".to_string() });
            }
            let idx: Vec<u32> = match prim.indices() {
                Some(a) => read_indices(&a, &buffers, &format!("{where_} indices"))?,
                None => (0..nv as u32).collect(),
            };
            if !idx.len().is_multiple_of(3) {
                notes.push(format!("{where_}: {} indices is not a multiple of 3; the last {} ignored", idx.len(), idx.len() % 3));
            }
            for p in &pos {
                out.positions.push(transform_point(m, *p));
            }
            match nrm {
                Some(n) => normals.extend(n.iter().map(|v| mat3_apply(&normal_mat, *v))),
                None => all_normals = false,
            }
            for tri in idx.chunks_exact(3) {
                let face = out.triangles.len();
                if let Some(&bad) = tri.iter().find(|&&i| i as usize >= nv) {
                    return Err(IoError::IndexOutOfRange { format: FORMAT, face, index: bad as i64, n_vertices: nv });
                }
                let t = [tri[0], tri[1], tri[2]].map(|i| i + base as u32);
                out.triangles.push(if det < 0.0 { [t[0], t[2], t[1]] } else { t });
            }
        }
    }
    if !skipped_modes.is_empty() {
        notes.push(format!(
            "skipped {} glTF primitives that are not TRIANGLES (modes {})",
            skipped_modes.len(),
            skipped_modes.join(", ")
        ));
    }
    if any_colour {
        out.colours = Some(colours);
    }
    if doc.materials().any(|m| m.pbr_metallic_roughness().base_color_texture().is_some()) {
        notes.push("glTF materials have a baseColorTexture; textures are not read, baseColorFactor and COLOR_0 are used".to_string());
    }
    if all_texcoords && !out.positions.is_empty() {
        out.uvs = Some(super::UvLayer::per_vertex(texcoords, &out.triangles));
    } else if !texcoords.is_empty() {
        notes.push("some glTF primitives have no TEXCOORD_0; the mesh has no texture coordinates".to_string());
    }
    if all_normals && !out.positions.is_empty() {
        out.normals = Some(normals);
    } else if !normals.is_empty() {
        notes.push("some glTF primitives have no NORMAL; recomputed angle-weighted vertex normals".to_string());
    }
    Ok((out, notes, 0))
}

const IDENTITY: [[f64; 4]; 4] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

/// Column-major 4x4 product `a * b` (`m[col][row]`, as glTF stores matrices).
fn mat_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut r = [[0.0; 4]; 4];
    for (c, rc) in r.iter_mut().enumerate() {
        for (row, v) in rc.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

fn transform_point(m: &[[f64; 4]; 4], p: [f32; 3]) -> [f64; 3] {
    let p = p.map(f64::from);
    let mut r = [0.0; 3];
    for (row, v) in r.iter_mut().enumerate() {
        *v = m[0][row] * p[0] + m[1][row] * p[1] + m[2][row] * p[2] + m[3][row];
    }
    r
}

/// Row-major 3x3 determinant.
fn det3(a: &[[f64; 3]; 3]) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

/// $A^{-T}$ = cofactor matrix / det (row-major); the identity for a singular matrix (the
/// triangles are then degenerate and removed anyway).
fn inverse_transpose(a: &[[f64; 3]; 3], det: f64) -> [[f64; 3]; 3] {
    if det == 0.0 || !det.is_finite() {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0];
    [
        [c(1, 2, 1, 2), -c(1, 2, 0, 2), c(1, 2, 0, 1)],
        [-c(0, 2, 1, 2), c(0, 2, 0, 2), -c(0, 2, 0, 1)],
        [c(0, 1, 1, 2), -c(0, 1, 0, 2), c(0, 1, 0, 1)],
    ]
    .map(|row| row.map(|v| v / det))
}

fn mat3_apply(a: &[[f64; 3]; 3], v: [f32; 3]) -> [f64; 3] {
    let v = v.map(f64::from);
    a.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
}

/// Load every buffer's bytes, checked against its declared `byteLength`.
fn load_buffers(doc: &::gltf::Document, blob: Option<&[u8]>, base_dir: Option<&Path>) -> Result<Vec<Vec<u8>>, IoError> {
    let mut out = Vec::new();
    for b in doc.buffers() {
        let loc = format!("buffer {}", b.index());
        let data = match b.source() {
            Source::Bin => blob.ok_or_else(|| corrupt(&loc, "refers to the GLB BIN chunk, but there is none"))?.to_vec(),
            Source::Uri(uri) if uri.starts_with("data:") => {
                let comma = uri.find(',').ok_or_else(|| corrupt(&loc, "data: URI without ','"))?;
                if !uri[..comma].ends_with(";base64") {
                    return Err(IoError::Unsupported { format: FORMAT, what: format!("{loc}: a data: URI that is not base64") });
                }
                base64::engine::general_purpose::STANDARD
                    .decode(&uri[comma + 1..])
                    .map_err(|e| corrupt(&loc, format!("bad base64 in data: URI: {e}")))?
            }
            Source::Uri(uri) => {
                if uri.contains("://") {
                    return Err(IoError::Unsupported {
                        format: FORMAT,
                        what: format!("{loc}: the URI {uri:?} (only data: URIs and relative file paths are read)"),
                    });
                }
                let dir = base_dir.ok_or_else(|| IoError::Unsupported {
                    format: FORMAT,
                    what: format!("{loc}: the external file {uri:?} without a base directory (use read_mesh with a path)"),
                })?;
                crate::read_file(&dir.join(percent_decode(uri)))?
            }
        };
        if data.len() < b.length() {
            return Err(IoError::Truncated {
                location: loc,
                format: FORMAT,
                expected: b.length() as u64,
                found: data.len() as u64,
            });
        }
        out.push(data);
    }
    Ok(out)
}

/// `%XX` escapes of a URI path (RFC 3986), e.g. `my%20mesh.bin`.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The bytes of an accessor's elements, each `elem` bytes at `stride` apart, after checking
/// every range with overflow-checked arithmetic. Returns (data from the first element,
/// stride, count).
fn accessor_bytes<'b>(
    acc: &::gltf::Accessor,
    buffers: &'b [Vec<u8>],
    what: &str,
) -> Result<(&'b [u8], usize, usize), IoError> {
    if acc.sparse().is_some() {
        return Err(IoError::Unsupported { format: FORMAT, what: format!("{what}: sparse accessors") });
    }
    let view = acc
        .view()
        .ok_or_else(|| IoError::Unsupported { format: FORMAT, what: format!("{what}: an accessor without a buffer view") })?;
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem);
    let count = acc.count();
    if stride < elem {
        return Err(corrupt(what, format!("byteStride {stride} is smaller than the element size {elem}")));
    }
    let buf = buffers.get(view.buffer().index()).ok_or_else(|| corrupt(what, "buffer index out of range"))?;
    let view_end = view.offset().checked_add(view.length());
    let view_bytes = view_end
        .and_then(|e| buf.get(view.offset()..e))
        .ok_or_else(|| corrupt(what, format!("buffer view {} lies outside its buffer", view.index())))?;
    if count == 0 {
        return Ok((&[], stride, 0));
    }
    let need = stride
        .checked_mul(count - 1)
        .and_then(|v| v.checked_add(elem))
        .and_then(|v| v.checked_add(acc.offset()));
    match need {
        Some(end) if end <= view_bytes.len() => Ok((&view_bytes[acc.offset()..end], stride, count)),
        _ => Err(corrupt(
            what,
            format!("accessor {} ({count} elements, stride {stride}) runs past its buffer view of {} bytes", acc.index(), view_bytes.len()),
        )),
    }
}

fn read_vec3(acc: &::gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<Vec<[f32; 3]>, IoError> {
    if acc.data_type() != DataType::F32 || acc.dimensions() != Dimensions::Vec3 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!("{what}: {:?} {:?} (expected VEC3 FLOAT; quantized meshes are not read)", acc.dimensions(), acc.data_type()),
        });
    }
    let (data, stride, count) = accessor_bytes(acc, buffers, what)?;
    Ok((0..count)
        .map(|i| {
            let e = &data[i * stride..i * stride + 12];
            [0, 4, 8].map(|o| f32::from_le_bytes([e[o], e[o + 1], e[o + 2], e[o + 3]]))
        })
        .collect())
}

/// A `COLOR_0` accessor as linear RGB in [0, 1] (alpha dropped).
fn read_colour(acc: &::gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<Vec<[f64; 3]>, IoError> {
    if !matches!(acc.dimensions(), Dimensions::Vec3 | Dimensions::Vec4) {
        return Err(corrupt(what, format!("COLOR_0 is {:?}; expected VEC3 or VEC4", acc.dimensions())));
    }
    read_normalised(acc, buffers, what, "COLOR_0")
}

/// TEXCOORD_0 as stored, (u, v) with v down: FLOAT, or normalised UNSIGNED_BYTE / SHORT.
fn read_texcoord(acc: &::gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<Vec<[f64; 2]>, IoError> {
    if acc.dimensions() != Dimensions::Vec2 {
        return Err(corrupt(what, format!("TEXCOORD_0 is {:?}; expected VEC2", acc.dimensions())));
    }
    read_normalised(acc, buffers, what, "TEXCOORD_0")
}

/// The first K components of each element of a FLOAT or normalised UNSIGNED_BYTE /
/// UNSIGNED_SHORT accessor (the types COLOR_0 and TEXCOORD_0 allow), scaled to [0, 1].
fn read_normalised<const K: usize>(acc: &::gltf::Accessor, buffers: &[Vec<u8>], what: &str, name: &str) -> Result<Vec<[f64; K]>, IoError> {
    let (size, scale) = match acc.data_type() {
        DataType::F32 => (4, 1.0),
        DataType::U8 if acc.normalized() => (1, 1.0 / u8::MAX as f64),
        DataType::U16 if acc.normalized() => (2, 1.0 / u16::MAX as f64),
        t => {
            return Err(corrupt(
                what,
                format!("{name} component type {t:?} (normalized: {}); expected FLOAT, or normalized UNSIGNED_BYTE or UNSIGNED_SHORT", acc.normalized()),
            ))
        }
    };
    let (data, stride, count) = accessor_bytes(acc, buffers, what)?;
    Ok((0..count)
        .map(|i| {
            let e = &data[i * stride..];
            std::array::from_fn(|k| {
                let b = &e[k * size..];
                scale
                    * match size {
                        4 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                        2 => u16::from_le_bytes([b[0], b[1]]) as f64,
                        _ => b[0] as f64,
                    }
            })
        })
        .collect())
}

fn read_indices(acc: &::gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<Vec<u32>, IoError> {
    if acc.dimensions() != Dimensions::Scalar {
        return Err(corrupt(what, format!("index accessor is {:?}, expected SCALAR", acc.dimensions())));
    }
    let (data, stride, count) = accessor_bytes(acc, buffers, what)?;
    let at = |i: usize| &data[i * stride..];
    Ok(match acc.data_type() {
        DataType::U8 => (0..count).map(|i| at(i)[0] as u32).collect(),
        DataType::U16 => (0..count).map(|i| u16::from_le_bytes([at(i)[0], at(i)[1]]) as u32).collect(),
        DataType::U32 => (0..count).map(|i| u32::from_le_bytes([at(i)[0], at(i)[1], at(i)[2], at(i)[3]])).collect(),
        t => return Err(corrupt(what, format!("index component type {t:?}; expected UNSIGNED_BYTE, _SHORT or _INT"))),
    })
}
