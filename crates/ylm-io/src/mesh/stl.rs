//! STL, ASCII and binary, through the `stl_io` crate.
//!
//! Binary STL is an 80-byte header, a little-endian `u32` triangle count n, and n records of
//! 50 bytes, so a binary file is exactly $84 + 50n$ bytes. That size decides, not the first
//! word: many binary exporters begin the header with `solid`, which `stl_io` alone would
//! read as ASCII. Files longer than $84 + 50n$ are read as binary with a note when they do
//! not start with `solid`; shorter ones are [`IoError::Truncated`]. Everything else that
//! starts with `solid` is ASCII.
//!
//! STL stores every triangle with its own three corners; corners with equal coordinates are
//! welded into one vertex (`-0.0` and `+0.0` count as equal). The facet normals in the file
//! are not used: vertex normals are computed from the geometry.

use super::obj::canonical_bits;
use super::Mesh;
use crate::error::IoError;
use std::collections::HashMap;

const FORMAT: &str = "STL";

/// The triangle count in a binary header, if the file is long enough to have one.
fn binary_count(bytes: &[u8]) -> Option<u64> {
    let c = bytes.get(80..84)?;
    Some(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64)
}

/// True when the size is exactly that of a binary STL with the count in its header.
pub(crate) fn looks_binary(bytes: &[u8]) -> bool {
    binary_count(bytes).is_some_and(|n| 84 + 50 * n == bytes.len() as u64)
}

/// Decode an STL file: the mesh (unvalidated), notes, and the count of skipped faces (0).
pub(crate) fn decode(bytes: &[u8]) -> Result<(Mesh, Vec<String>, usize), IoError> {
    let starts_solid = {
        let s = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
        bytes[s..].starts_with(b"solid")
    };
    let mut notes = Vec::new();
    let (input, binary): (Vec<u8>, bool) = if looks_binary(bytes) {
        (bytes.to_vec(), true)
    } else if starts_solid {
        // stl_io wants exactly "solid " at the very start.
        let s = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(0);
        let mut v = b"solid ".to_vec();
        v.extend_from_slice(&bytes[s + 5..]);
        (v, false)
    } else {
        match binary_count(bytes) {
            None => {
                return Err(IoError::Truncated {
                    location: "binary header".to_string(),
                    format: FORMAT,
                    expected: 84,
                    found: bytes.len() as u64,
                })
            }
            Some(n) if 84 + 50 * n > bytes.len() as u64 => {
                return Err(IoError::Truncated {
                    location: format!("binary triangle records ({n} declared)"),
                    format: FORMAT,
                    expected: 50 * n,
                    found: bytes.len() as u64 - 84,
                })
            }
            Some(n) => {
                let end = (84 + 50 * n) as usize;
                notes.push(format!("binary STL has {} bytes after its {n} triangles (ignored)", bytes.len() - end));
                (bytes[..end].to_vec(), true)
            }
        }
    };
    let mut input = input;
    if binary && input.starts_with(b"solid") {
        // Keep stl_io from taking a binary header that starts with "solid" for ASCII.
        input[..5].copy_from_slice(b"SOLID");
    }
    let indexed = super::guard(FORMAT, || {
        stl_io::read_stl(&mut std::io::Cursor::new(&input)).map_err(|e| IoError::Corrupt {
            format: FORMAT,
            location: if binary { "binary records" } else { "ASCII text" }.to_string(),
            message: format!("stl_io: {e}"),
        })
    })?;
    // Re-weld with -0.0 == +0.0 (stl_io welds bit patterns).
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let remap: Vec<u32> = indexed
        .vertices
        .iter()
        .map(|v| {
            let p = [v[0] as f64, v[1] as f64, v[2] as f64];
            *index.entry(p.map(canonical_bits)).or_insert_with(|| {
                positions.push(p);
                (positions.len() - 1) as u32
            })
        })
        .collect();
    let mut triangles = Vec::with_capacity(indexed.faces.len());
    for (face, f) in indexed.faces.iter().enumerate() {
        let mut t = [0u32; 3];
        for (tc, &i) in t.iter_mut().zip(&f.vertices) {
            *tc = *remap.get(i).ok_or(IoError::IndexOutOfRange {
                format: FORMAT,
                face,
                index: i as i64,
                n_vertices: remap.len(),
            })?;
        }
        triangles.push(t);
    }
    Ok((Mesh { positions, triangles, normals: None, colours: None, uvs: None }, notes, 0))
}
