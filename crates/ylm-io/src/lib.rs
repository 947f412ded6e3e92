//! # ylm-io: images and file formats for ylm
//!
//! Readers and writers for the files ylm consumes and produces. No spherical-harmonic
//! maths lives here (only colour decoding), and nothing here depends on Python.
//!
//! | Module | Format | Read | Write | Channels |
//! |--------|--------|------|-------|----------|
//! | [`hdr`] | Radiance RGBE (`.hdr`, `.pic`) | flat, old RLE, new RLE; all 8 orientations | new RLE (flat outside widths 8..=32767) | 3 (write: 1 or 3) |
//! | [`pfm`] | Portable Float Map | `PF`, `Pf`, both byte orders | either byte order | 1 or 3 |
//! | [`exr`] | OpenEXR | scanline, tiled, multi-part; half/float/uint; every compression of OpenEXR 3.3 incl. PIZ, B44, DWAA/DWAB | `f32`, ZIP (or any of those) | 3 or 4 |
//! | [`png_io`] | PNG, 1–16 bit | all colour types, sRGB → linear | — | 3 or 4 |
//! | [`npy`] | NumPy `.npy` | `<f4`, `<f8`, `<i8`, `<U{k}`, C order | the same | — |
//! | [`npz`] | NumPy `.npz` (ZIP of `.npy`) | stored or deflate members | stored | — |
//!
//! Cube maps given as six face files in a directory are read by [`cubemap::read_faces`]
//! into one vertical strip.
//!
//! Triangle meshes (OBJ, PLY, STL, glTF 2.0) are read by [`mesh::read_mesh`] into a
//! [`mesh::Mesh`]; see [`mesh`] for the formats, the vertex normals and the cleaning.
//!
//! Every reader returns an [`Image`]: linear `f32`, top row first, channels interleaved
//! (see [`Image`] for the exact index formula). [`read_image`] picks the reader from the
//! file's magic bytes, never from its extension.
//!
//! ## Robustness contract
//!
//! Readers take the whole file as a byte slice and never panic on any input. A size
//! claimed by a header is checked against the bytes that remain (and against
//! [`MAX_PIXELS`]) before anything of that size is allocated. Writers go through
//! [`write_atomic`], so an output file is either the old one or the complete new one.

#![warn(missing_docs)]

pub mod cubemap;
mod error;
pub mod export;
pub mod exr;
pub mod hdr;
pub mod image;
pub mod mesh;
pub mod npy;
pub mod npz;
pub mod pfm;
pub mod png_io;

pub use error::IoError;
pub use image::Image;

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// The most pixels (`width * height`) any reader will accept: 2^30, about a 46341²
/// image, or 12 GiB as 3-channel `f32`. Larger claims fail with [`IoError::TooLarge`].
pub const MAX_PIXELS: u64 = 1 << 30;

/// The PNG file signature.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
/// The OpenEXR magic number (20000630 little endian).
const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Read an image file, choosing the decoder by its magic bytes.
///
/// See [`decode_image`] for the formats recognised.
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise the decoder's error wrapped
/// in [`IoError::InFile`] naming `path`.
pub fn read_image(path: impl AsRef<Path>) -> Result<Image, IoError> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    decode_image(&bytes).map_err(|e| e.in_file(path))
}

/// Decode an in-memory image file, choosing the decoder by its magic bytes.
///
/// | Starts with | Decoder |
/// |-------------|---------|
/// | `#?` (`#?RADIANCE`, `#?RGBE`) | [`hdr::decode`] |
/// | `PF` or `Pf` then whitespace | [`pfm::decode`] |
/// | the PNG signature | [`png_io::decode`] with sRGB decoding (`linear = false`) |
/// | `76 2f 31 01` (OpenEXR) | [`exr::decode`] |
///
/// # Errors
///
/// The chosen decoder's errors; [`IoError::UnknownFormat`] naming the first bytes in hex
/// for anything else.
pub fn decode_image(bytes: &[u8]) -> Result<Image, IoError> {
    let is_ws = |b: Option<&u8>| b.is_some_and(|b| b.is_ascii_whitespace());
    if bytes.starts_with(b"#?") {
        // Any "#?" goes to the HDR reader so a wrong program name gets its precise error.
        hdr::decode(bytes)
    } else if (bytes.starts_with(b"PF") || bytes.starts_with(b"Pf")) && is_ws(bytes.get(2)) {
        pfm::decode(bytes)
    } else if bytes.starts_with(&PNG_SIGNATURE) {
        png_io::decode(bytes, false)
    } else if bytes.starts_with(&EXR_MAGIC) {
        exr::decode(bytes)
    } else {
        Err(IoError::UnknownFormat {
            first_bytes: error::hex_prefix(bytes, 16),
        })
    }
}

/// Write `bytes` to `path` so that the file never appears half-written.
///
/// Creates the parent directory if needed, writes a temporary sibling
/// `.<name>.tmp-<pid>-<n>`, syncs it, and renames it over `path`. On any error the
/// temporary file is removed and `path` is left as it was.
///
/// # Errors
///
/// [`IoError::File`] naming the path and the action that failed.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let path = path.as_ref();
    fn file_err<'a>(
        action: &'static str,
        p: &'a Path,
    ) -> impl FnOnce(std::io::Error) -> IoError + 'a {
        move |source| IoError::File {
            action,
            path: p.to_path_buf(),
            source,
        }
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(file_err("create directory", dir))?;
    let name = path.file_name().ok_or_else(|| IoError::File {
        action: "write",
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
    })?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(file_err("write", path)(e));
    }
    Ok(())
}

/// `std::fs::read` with the path in the error ([`IoError::File`]).
///
/// # Errors
///
/// [`IoError::File`] when the file cannot be read.
pub fn read_file(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|source| IoError::File {
        action: "read",
        path: path.to_path_buf(),
        source,
    })
}

/// Check `width * height` against [`MAX_PIXELS`].
pub(crate) fn check_pixels(format: &'static str, width: u64, height: u64) -> Result<(), IoError> {
    if (width as u128) * (height as u128) > MAX_PIXELS as u128 {
        return Err(IoError::TooLarge {
            format,
            width,
            height,
            limit: MAX_PIXELS,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_format_names_hex_bytes() {
        let e = decode_image(b"GIF89a\x01\x02").unwrap_err();
        assert!(matches!(e, IoError::UnknownFormat { .. }), "{e}");
        assert!(e.to_string().contains("47 49 46 38 39 61 01 02"), "{e}");
        let e = decode_image(b"").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
    }

    #[test]
    fn exr_magic_goes_to_the_exr_reader() {
        let img = Image::from_data(1, 1, 3, vec![0.25, 0.5, 1.0]).unwrap();
        let bytes = exr::encode(&img, exr::Compression::Zip).unwrap();
        assert_eq!(decode_image(&bytes).unwrap(), img);
        // Magic and version only: the EXR reader's own truncation error, not UnknownFormat.
        let e = decode_image(&[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0]).unwrap_err();
        assert!(matches!(e, IoError::Truncated { format: "OpenEXR", .. }), "{e}");
    }

    #[test]
    fn write_atomic_replaces_and_cleans_up() {
        let dir = std::env::temp_dir().join(format!("ylm-io-atomic-{}", std::process::id()));
        let path = dir.join("sub").join("out.bin");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n != "out.bin")
            .collect();
        assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
        // Writing over a directory fails, names the path, and leaves no temporary behind.
        let e = write_atomic(path.parent().unwrap(), b"x").unwrap_err();
        assert!(
            matches!(
                e,
                IoError::File {
                    action: "write",
                    ..
                }
            ),
            "{e}"
        );
        let n = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(n, 1, "only sub/ should remain in {}", dir.display());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn read_image_names_the_file() {
        let e = read_image("/nonexistent/ylm-io/x.hdr").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/ylm-io/x.hdr"), "{e}");
        let dir = std::env::temp_dir().join(format!("ylm-io-read-{}", std::process::id()));
        let path = dir.join("bad.hdr");
        write_atomic(&path, b"#?RADIANCE\n").unwrap();
        let e = read_image(&path).unwrap_err();
        assert!(e.to_string().contains("bad.hdr"), "{e}");
        assert!(matches!(e.root(), IoError::Truncated { .. }), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
