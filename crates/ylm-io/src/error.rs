//! The one error type of this crate.

use std::fmt::Write as _;
use std::path::PathBuf;

/// Everything that can go wrong reading or writing a file in `ylm-io`.
///
/// Every message names what was expected and what was found. Readers never panic on
/// malformed input: every problem with the bytes comes back as one of these variants.
/// Errors from the path-taking functions (`read`, [`crate::read_image`]) are wrapped
/// in [`IoError::InFile`] so the message names the file; [`IoError::root`] unwraps it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The operating system refused to read, write, rename or create something.
    #[error("cannot {action} {}: {source}", path.display())]
    File {
        /// What was being attempted, e.g. `"read"`, `"write"`, `"create directory"`.
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying OS error.
        #[source]
        source: std::io::Error,
    },

    /// A decoding error, with the file it came from.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The file being decoded.
        path: PathBuf,
        /// What went wrong inside it.
        #[source]
        source: Box<IoError>,
    },

    /// The file does not start with the magic bytes of the format it was given to.
    #[error("{format}: expected the file to start with {expected}, found {found}")]
    BadMagic {
        /// The format being decoded (`"Radiance HDR"`, `"PFM"`, `"NPY"`).
        format: &'static str,
        /// The accepted magic strings, quoted.
        expected: &'static str,
        /// The first bytes of the file, escaped.
        found: String,
    },

    /// [`crate::decode_image`] recognised none of the supported formats.
    #[error(
        "unrecognised image format: expected a Radiance HDR ('#?RADIANCE' or '#?RGBE'), \
         PFM ('PF' or 'Pf') or PNG signature, found first bytes {first_bytes}"
    )]
    UnknownFormat {
        /// The first (up to 16) bytes in hex.
        first_bytes: String,
    },

    /// A directory of cube-map faces that cannot be used (a face missing, named twice, or
    /// of another size).
    #[error("cube map faces in {}: {message}", dir.display())]
    CubeFaces {
        /// The directory searched.
        dir: PathBuf,
        /// What was expected and what was found.
        message: String,
    },

    /// A legal file that uses a feature this crate does not implement.
    #[error("{format}: {what} is not supported")]
    Unsupported {
        /// The format concerned.
        format: &'static str,
        /// What is not supported, and where relevant what to do instead.
        what: String,
    },

    /// A header that could not be parsed.
    #[error("{format}: invalid header: {message}")]
    InvalidHeader {
        /// The format concerned.
        format: &'static str,
        /// What was expected and what was found.
        message: String,
    },

    /// The file ends before the data its header promises.
    #[error("{format}: file truncated in {location}: expected at least {expected} more bytes, found {found}")]
    Truncated {
        /// Which part was being read, e.g. `"scanline 3 of 10"`.
        location: String,
        /// The format concerned.
        format: &'static str,
        /// Bytes needed (at least) to continue.
        expected: u64,
        /// Bytes left in the file.
        found: u64,
    },

    /// Data that cannot be right, e.g. a run-length code that overflows its scanline.
    #[error("{format}: corrupt data in {location}: {message}")]
    Corrupt {
        /// The format concerned.
        format: &'static str,
        /// Which part was being read, e.g. `"scanline 3 of 10"`.
        location: String,
        /// What was expected and what was found.
        message: String,
    },

    /// The header claims more pixels than this crate will allocate.
    #[error(
        "{format}: image of {width} x {height} pixels is too large: \
         expected at most {limit} pixels (ylm_io::MAX_PIXELS)"
    )]
    TooLarge {
        /// The format concerned.
        format: &'static str,
        /// Claimed width.
        width: u64,
        /// Claimed height.
        height: u64,
        /// The limit, [`crate::MAX_PIXELS`].
        limit: u64,
    },

    /// A buffer's length does not match the shape it is supposed to have.
    #[error("{what}: expected {expected} values, got {got}")]
    ShapeMismatch {
        /// What was being checked, e.g. `"image 4 x 2 x 3"`.
        what: String,
        /// The length the shape implies.
        expected: usize,
        /// The length found.
        got: usize,
    },

    /// The image has a channel count the format cannot store.
    #[error("{format}: cannot store an image with {got} channels; expected {expected}")]
    Channels {
        /// The format concerned.
        format: &'static str,
        /// The accepted channel counts.
        expected: &'static str,
        /// The image's channel count.
        got: usize,
    },

    /// A value the format cannot represent (NaN or infinity in Radiance HDR).
    #[error(
        "{format}: cannot store {value} at pixel (x={x}, y={y}) channel {c}; expected a finite value"
    )]
    NonFinite {
        /// The format concerned.
        format: &'static str,
        /// Column of the offending pixel.
        x: usize,
        /// Row of the offending pixel, 0 = top.
        y: usize,
        /// Channel of the offending value.
        c: usize,
        /// The value found.
        value: f32,
    },

    /// [`crate::mesh::read_mesh`] could not tell which mesh format a file is in.
    #[error(
        "unrecognised mesh format: expected an extension .obj, .ply, .ply.gz, .stl, .gltf or .glb \
         (or the magic of a PLY, gzip, glTF/GLB or STL file), found {found}"
    )]
    UnknownMeshFormat {
        /// The extension and first bytes that were looked at.
        found: String,
    },

    /// A triangle refers to a vertex that does not exist.
    #[error(
        "{format}: face {face} refers to vertex {index}, but the mesh has {n_vertices} vertices \
         (valid indices 0..{n_vertices}; face and vertex numbers are zero-based, in file order)"
    )]
    IndexOutOfRange {
        /// The format concerned, or `"mesh"` for a mesh built in code.
        format: &'static str,
        /// Zero-based triangle (or, before triangulation, face) number, in file order.
        face: usize,
        /// The offending zero-based vertex index (as read; negative values are shown as read).
        index: i64,
        /// The number of vertices.
        n_vertices: usize,
    },

    /// A vertex position with a NaN or infinite coordinate.
    #[error("{format}: vertex {vertex} has a non-finite position ({}, {}, {}); expected finite coordinates", position[0], position[1], position[2])]
    NonFinitePosition {
        /// The format concerned, or `"mesh"`.
        format: &'static str,
        /// Zero-based vertex number.
        vertex: usize,
        /// The position found.
        position: [f64; 3],
    },

    /// A vertex colour with a negative, NaN or infinite component.
    #[error("{format}: vertex {vertex} has the colour ({}, {}, {}); expected finite components >= 0 (linear RGB)", colour[0], colour[1], colour[2])]
    BadColour {
        /// The format concerned, or `"mesh"`.
        format: &'static str,
        /// Zero-based vertex number.
        vertex: usize,
        /// The colour found.
        colour: [f64; 3],
    },

    /// Texture coordinates that cannot be used: a non-finite coordinate, a corner index
    /// past the coordinates, or a layer whose triangles do not match the mesh's.
    #[error("{format}: texture coordinates (UV): {message}")]
    BadUv {
        /// The format concerned, or `"mesh"`.
        format: &'static str,
        /// What is wrong, naming the triangle or coordinate.
        message: String,
    },

    /// A mesh with no vertices or no (non-degenerate) triangles.
    #[error("{format}: empty mesh: {what}")]
    EmptyMesh {
        /// The format concerned, or `"mesh"`.
        format: &'static str,
        /// What is missing, e.g. "no triangles (3 faces, all degenerate)".
        what: String,
    },

    /// [`crate::export`] cannot write the coefficients in a target's format, e.g. a
    /// fixed-size target (three.js, glTF, Unity, Filament) given `l_max > 2` or channels
    /// other than R, G, B, or a shader given more than 4 channels.
    #[error("export to {target}: {message}")]
    Export {
        /// The target, e.g. `"three.js"`, `"GLSL"`.
        target: &'static str,
        /// What was expected, what was found, and what to do.
        message: String,
    },

    /// [`crate::export::export`] or [`crate::export::file_name`] got a target name it does
    /// not know.
    #[error("unknown export target {got:?}: expected one of {expected}")]
    UnknownTarget {
        /// The name given.
        got: String,
        /// The accepted names.
        expected: &'static str,
    },

    /// The `png` crate rejected the file.
    #[error("PNG: {0}")]
    Png(#[from] png::DecodingError),
}

impl IoError {
    /// The underlying error, with any [`IoError::InFile`] wrappers removed.
    pub fn root(&self) -> &IoError {
        match self {
            IoError::InFile { source, .. } => source.root(),
            e => e,
        }
    }

    /// Wrap `self` in [`IoError::InFile`] unless it already names a path.
    pub fn in_file(self, path: &std::path::Path) -> IoError {
        match self {
            e @ (IoError::File { .. } | IoError::InFile { .. }) => e,
            e => IoError::InFile {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        }
    }
}

/// The first `n` bytes as a quoted, escaped byte string, e.g. `"#?XYZ\n"`.
pub(crate) fn escaped_prefix(bytes: &[u8], n: usize) -> String {
    let head = &bytes[..bytes.len().min(n)];
    let mut s = String::from("\"");
    for &b in head {
        s.extend(std::ascii::escape_default(b).map(char::from));
    }
    s.push('"');
    if bytes.len() > n {
        s.push_str("...");
    }
    if bytes.is_empty() {
        s = "an empty file".to_string();
    }
    s
}

/// The first `n` bytes in hex, e.g. `76 2f 31 01`.
pub(crate) fn hex_prefix(bytes: &[u8], n: usize) -> String {
    if bytes.is_empty() {
        return "none (empty file)".to_string();
    }
    let mut s = String::new();
    for (i, b) in bytes.iter().take(n).enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{b:02x}");
    }
    if bytes.len() > n {
        s.push_str(" ...");
    }
    s
}
