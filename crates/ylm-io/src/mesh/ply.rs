//! Stanford PLY through the `ply-rs-bw` crate (ASCII, `binary_little_endian`,
//! `binary_big_endian`; gzip is undone by [`super::read_mesh`] first).
//!
//! Reads the `vertex` element's `x y z` (any numeric type) and, when all three are present,
//! `nx ny nz`; and the `face` element's `vertex_indices` (or `vertex_index`) list of any
//! integer type; the vertex colour `red green blue` (or `diffuse_red diffuse_green
//! diffuse_blue`) when all three are present, in any numeric type: integers are divided by
//! their type's maximum (`uchar` 255, `ushort` 65535, …), floats are taken as they are, and
//! the result is decoded from sRGB to linear (vertex colours in PLY are display colours, as
//! scanners and MeshLab write them; alpha is not read). Faces with more than three vertices are fan-triangulated
//! $(v_0, v_k, v_{k+1})$; faces with fewer are skipped and counted as degenerate. Other
//! elements and properties are read past and ignored. Texture coordinates: the vertex
//! properties `u v` (or `s t`, `texture_u texture_v`, `texture_s texture_t`), one pair per
//! vertex, v up. `ply-rs-bw` caps what it
//! preallocates from header counts, so a lying header cannot exhaust memory.

use super::Mesh;
use crate::error::IoError;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult, PropertyType};

const FORMAT: &str = "PLY";

#[derive(Default)]
struct Vertex {
    p: [f64; 3],
    n: [f64; 3],
    /// The colour as read, scaled to [0, 1] (still sRGB-encoded).
    c: [f64; 3],
    /// Texture coordinates (u, v).
    uv: [f64; 2],
}

/// The texture-coordinate property names: any pair, both of it.
const UV_NAMES: [[&str; 2]; 4] = [["u", "v"], ["s", "t"], ["texture_u", "texture_v"], ["texture_s", "texture_t"]];

/// A colour component scaled to [0, 1]: integers by their type's maximum.
fn colour_component(p: &Property) -> Option<f64> {
    let max = match *p {
        Property::Char(_) => i8::MAX as f64,
        Property::UChar(_) => u8::MAX as f64,
        Property::Short(_) => i16::MAX as f64,
        Property::UShort(_) => u16::MAX as f64,
        Property::Int(_) => i32::MAX as f64,
        Property::UInt(_) => u32::MAX as f64,
        _ => 1.0,
    };
    scalar(p).map(|v| v / max)
}

/// The colour property names: either set, all three of it.
const COLOUR_NAMES: [[&str; 3]; 2] = [["red", "green", "blue"], ["diffuse_red", "diffuse_green", "diffuse_blue"]];

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let slot = match name {
            "x" => &mut self.p[0],
            "y" => &mut self.p[1],
            "z" => &mut self.p[2],
            "nx" => &mut self.n[0],
            "ny" => &mut self.n[1],
            "nz" => &mut self.n[2],
            "u" | "s" | "texture_u" | "texture_s" => &mut self.uv[0],
            "v" | "t" | "texture_v" | "texture_t" => &mut self.uv[1],
            "red" | "diffuse_red" | "green" | "diffuse_green" | "blue" | "diffuse_blue" => {
                let k = match name.trim_start_matches("diffuse_") {
                    "red" => 0,
                    "green" => 1,
                    _ => 2,
                };
                return match colour_component(&property) {
                    Some(v) => {
                        self.c[k] = v;
                        PropertyAccessResult::Set
                    }
                    None => PropertyAccessResult::UnsupportedType,
                };
            }
            _ => return PropertyAccessResult::Ignored,
        };
        match scalar(&property) {
            Some(v) => {
                *slot = v;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

#[derive(Default)]
struct Face {
    idx: Vec<i64>,
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Face::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        self.idx = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// An element this reader does not use: read past, nothing stored.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn parse_err(e: ply_rs_bw::parser::ParseError) -> IoError {
    IoError::Corrupt {
        format: FORMAT,
        location: e.line().map_or_else(|| "file".to_string(), |l| format!("line {l}")),
        message: e.to_string(),
    }
}

/// Decode a PLY file: the mesh (unvalidated), notes, and the count of skipped faces.
/// `enc`: how the colour values are encoded (sRGB by default).
pub(crate) fn decode(bytes: &[u8], enc: super::ColourEncoding) -> Result<(Mesh, Vec<String>, usize), IoError> {
    super::guard(FORMAT, || decode_inner(bytes, enc))
}

fn decode_inner(bytes: &[u8], enc: super::ColourEncoding) -> Result<(Mesh, Vec<String>, usize), IoError> {
    let mut reader = Reader::new(std::io::Cursor::new(bytes));
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| IoError::InvalidHeader {
        format: FORMAT,
        message: e.to_string(),
    })?;
    let Some(vdef) = header.elements.get("vertex") else {
        return Err(IoError::InvalidHeader {
            format: FORMAT,
            message: "no 'element vertex' in the header".to_string(),
        });
    };
    for c in ["x", "y", "z"] {
        match vdef.properties.get(c).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            _ => {
                return Err(IoError::InvalidHeader {
                    format: FORMAT,
                    message: format!("element vertex has no scalar property '{c}'"),
                })
            }
        }
    }
    let scalar_prop = |c: &str| matches!(vdef.properties.get(c).map(|p| &p.data_type), Some(PropertyType::Scalar(_)));
    let has_normals = ["nx", "ny", "nz"].iter().all(|c| scalar_prop(c));
    let has_colours = COLOUR_NAMES.iter().any(|names| names.iter().all(|c| scalar_prop(c)));
    let has_uvs = UV_NAMES.iter().any(|names| names.iter().all(|c| scalar_prop(c)));
    let mut notes = Vec::new();
    if let Some(fdef) = header.elements.get("face") {
        let list = ["vertex_indices", "vertex_index"]
            .iter()
            .find_map(|n| fdef.properties.get(*n).map(|p| &p.data_type));
        if !matches!(list, Some(PropertyType::List(..))) {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: "element face has no list property 'vertex_indices' or 'vertex_index'".to_string(),
            });
        }
    } else {
        notes.push("PLY file has no face element".to_string());
    }

    let mut vertices: Vec<Vertex> = Vec::new();
    let mut faces: Vec<Face> = Vec::new();
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                vertices = Parser::<Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(parse_err)?
            }
            "face" => {
                faces = Parser::<Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(parse_err)?
            }
            _ => {
                Parser::<Skip>::new().read_payload_for_element(&mut reader, def, &header).map_err(parse_err)?;
            }
        }
    }

    let nv = vertices.len();
    let mut triangles = Vec::with_capacity(faces.len());
    let mut skipped = 0;
    for (face, f) in faces.iter().enumerate() {
        if let Some(&index) = f.idx.iter().find(|&&i| i < 0 || i as u64 >= nv as u64) {
            return Err(IoError::IndexOutOfRange { format: FORMAT, face, index, n_vertices: nv });
        }
        if f.idx.len() < 3 {
            skipped += 1;
            continue;
        }
        for k in 1..f.idx.len() - 1 {
            triangles.push([f.idx[0] as u32, f.idx[k] as u32, f.idx[k + 1] as u32]);
        }
    }
    if nv > u32::MAX as usize {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!("{nv} vertices (more than 2^32 - 1)"),
        });
    }
    let positions = vertices.iter().map(|v| v.p).collect();
    let normals = has_normals.then(|| vertices.iter().map(|v| v.n).collect());
    let colours = has_colours.then(|| vertices.iter().map(|v| v.c.map(|c| enc.to_linear(c, true))).collect());
    let uvs = has_uvs.then(|| super::UvLayer::per_vertex(vertices.iter().map(|v| v.uv).collect(), &triangles));
    Ok((Mesh { positions, triangles, normals, colours, uvs }, notes, skipped))
}
