//! Portable Float Map (`.pfm`): reader and writer.
//!
//! # File layout
//!
//! ```text
//! PF            "PF" = 3 channels (RGB), "Pf" = 1 channel (grey)
//! 640 480       width height
//! -1.0          scale: its sign gives the byte order (negative = little endian)
//! <data>        width * height * channels IEEE-754 f32, rows BOTTOM to top,
//!               left to right, channels interleaved
//! ```
//!
//! The three header fields may be separated by any ASCII whitespace; exactly one
//! whitespace byte (normally `\n`) separates the scale from the data.
//!
//! # Conventions
//!
//! - **Scale magnitude is ignored**; only its sign is used (for the byte order).
//!   Some writers store a brightness factor there, but there is no agreed meaning, and
//!   most readers (e.g. OpenImageIO, the `image` crate) do the same. A scale of 0 or
//!   NaN is an error because it gives no byte order.
//! - **Rows are flipped** into the top-first [`Image`] layout on read and back on write.
//! - Values are stored as they are, NaN and infinity included.
//! - The writer writes `-1.0` (little endian) unless asked for big endian.
//!
//! # References
//!
//! 1. P. Debevec, "PFM Portable Float Map", `www.pauldebevec.com/Research/HDR/PFM/`.

use std::path::Path;

use crate::error::escaped_prefix;
use crate::{Image, IoError};

const FORMAT: &str = "PFM";

/// Byte order of the float data in a PFM file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// Least significant byte first; written as scale `-1.0`.
    Little,
    /// Most significant byte first; written as scale `1.0`.
    Big,
}

/// Read a PFM file. See [`decode`].
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>) -> Result<Image, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?).map_err(|e| e.in_file(path))
}

/// Decode a PFM file held in memory.
///
/// # Returns
///
/// An [`Image`] with `channels` 3 (`PF`) or 1 (`Pf`), top row first.
///
/// # Errors
///
/// - [`IoError::BadMagic`]: the file does not start with `PF` or `Pf` and whitespace.
/// - [`IoError::InvalidHeader`]: a missing or non-numeric width, height or scale, or a
///   scale of 0 or NaN.
/// - [`IoError::Truncated`]: fewer data bytes than `width * height * channels * 4`
///   (checked before allocating).
/// - [`IoError::Corrupt`]: more data bytes than that.
pub fn decode(bytes: &[u8]) -> Result<Image, IoError> {
    let channels = match bytes.get(..3) {
        Some([b'P', b'F', w]) if w.is_ascii_whitespace() => 3,
        Some([b'P', b'f', w]) if w.is_ascii_whitespace() => 1,
        _ => {
            return Err(IoError::BadMagic {
                format: FORMAT,
                expected: "\"PF\" or \"Pf\" followed by whitespace",
                found: escaped_prefix(bytes, 16),
            })
        }
    };
    let mut pos = 2;
    let bad = |message: String| IoError::InvalidHeader {
        format: FORMAT,
        message,
    };
    let width = token(bytes, &mut pos, "width")?;
    let height = token(bytes, &mut pos, "height")?;
    let scale = token(bytes, &mut pos, "scale")?;
    let size = |s: &str, what: &str| {
        let ok = !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        ok.then(|| s.parse::<u64>().ok()).flatten().ok_or_else(|| {
            bad(format!(
                "expected a non-negative integer {what}, found {s:?}"
            ))
        })
    };
    let (w, h) = (size(&width, "width")?, size(&height, "height")?);
    let scale_v: f64 = scale
        .parse()
        .map_err(|_| bad(format!("expected a number as scale, found {scale:?}")))?;
    let order = if scale_v < 0.0 {
        ByteOrder::Little
    } else if scale_v > 0.0 {
        ByteOrder::Big
    } else {
        return Err(bad(format!(
            "expected a non-zero scale (its sign gives the byte order), found {scale:?}"
        )));
    };
    // Exactly one whitespace byte ends the header (`token` stopped on it).
    match bytes.get(pos) {
        Some(b) if b.is_ascii_whitespace() => pos += 1,
        _ => {
            return Err(IoError::Truncated {
                format: FORMAT,
                location: "the header (no whitespace after the scale)".into(),
                expected: 1,
                found: 0,
            })
        }
    }
    let data = &bytes[pos..];
    let need = (w as u128 * h as u128).saturating_mul(channels as u128 * 4);
    if need > data.len() as u128 {
        return Err(IoError::Truncated {
            format: FORMAT,
            location: format!("pixel data ({w} x {h} x {channels} f32)"),
            expected: need.min(u64::MAX as u128) as u64,
            found: data.len() as u64,
        });
    }
    if need < data.len() as u128 {
        return Err(IoError::Corrupt {
            format: FORMAT,
            location: "pixel data".into(),
            message: format!(
                "expected {need} bytes for {w} x {h} x {channels} f32, found {} (wrong header?)",
                data.len()
            ),
        });
    }
    let (w, h) = match (usize::try_from(w), usize::try_from(h)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(IoError::TooLarge {
                format: FORMAT,
                width: w,
                height: h,
                limit: crate::MAX_PIXELS,
            })
        }
    };
    if w == 0 || h == 0 {
        return Ok(Image {
            width: w,
            height: h,
            channels,
            data: Vec::new(),
        });
    }
    // Both non-zero and need <= data.len(), so these products fit in usize.
    let row = w * channels;
    let mut out = vec![0.0f32; row * h];
    for (r, file_row) in data.chunks_exact(row * 4).enumerate() {
        let y = h - 1 - r;
        for (v, b) in out[y * row..(y + 1) * row]
            .iter_mut()
            .zip(file_row.chunks_exact(4))
        {
            let b = [b[0], b[1], b[2], b[3]];
            *v = match order {
                ByteOrder::Little => f32::from_le_bytes(b),
                ByteOrder::Big => f32::from_be_bytes(b),
            };
        }
    }
    Ok(Image {
        width: w,
        height: h,
        channels,
        data: out,
    })
}

/// Encode an image as little-endian PFM (`PF` for 3 channels, `Pf` for 1).
///
/// # Errors
///
/// See [`encode_with_byte_order`].
pub fn encode(image: &Image) -> Result<Vec<u8>, IoError> {
    encode_with_byte_order(image, ByteOrder::Little)
}

/// Encode an image as PFM with the given byte order (scale `-1.0` or `1.0`).
///
/// # Errors
///
/// - [`IoError::ShapeMismatch`]: `image.data.len()` disagrees with its shape.
/// - [`IoError::Channels`]: `image.channels` is not 1 or 3.
///
/// # Examples
///
/// ```
/// use ylm_io::{pfm, Image};
/// let img = Image::from_data(2, 1, 1, vec![0.5, -3.0]).unwrap();
/// let bytes = pfm::encode_with_byte_order(&img, pfm::ByteOrder::Big).unwrap();
/// assert!(bytes.starts_with(b"Pf\n2 1\n1.0\n"));
/// assert_eq!(pfm::decode(&bytes).unwrap(), img);
/// ```
pub fn encode_with_byte_order(image: &Image, order: ByteOrder) -> Result<Vec<u8>, IoError> {
    image.check_len()?;
    let magic = match image.channels {
        3 => "PF",
        1 => "Pf",
        got => {
            return Err(IoError::Channels {
                format: FORMAT,
                expected: "1 or 3",
                got,
            })
        }
    };
    let scale = match order {
        ByteOrder::Little => "-1.0",
        ByteOrder::Big => "1.0",
    };
    let (w, h) = (image.width, image.height);
    let mut out = format!("{magic}\n{w} {h}\n{scale}\n").into_bytes();
    out.reserve(image.data.len() * 4);
    let row = w * image.channels;
    for y in (0..h).rev() {
        for &v in &image.data[y * row..(y + 1) * row] {
            out.extend_from_slice(&match order {
                ByteOrder::Little => v.to_le_bytes(),
                ByteOrder::Big => v.to_be_bytes(),
            });
        }
    }
    Ok(out)
}

/// Encode `image` as little-endian PFM and write it with [`crate::write_atomic`].
///
/// # Errors
///
/// [`encode`]'s errors, or [`IoError::File`].
pub fn write(path: impl AsRef<Path>, image: &Image) -> Result<(), IoError> {
    crate::write_atomic(path, &encode(image)?)
}

/// Skip whitespace, then return the next run of non-whitespace bytes (at most 64).
fn token(bytes: &[u8], pos: &mut usize, what: &str) -> Result<String, IoError> {
    while bytes.get(*pos).is_some_and(|b| b.is_ascii_whitespace()) {
        *pos += 1;
    }
    let start = *pos;
    while bytes.get(*pos).is_some_and(|b| !b.is_ascii_whitespace()) && *pos - start < 64 {
        *pos += 1;
    }
    if start == *pos {
        return Err(IoError::Truncated {
            format: FORMAT,
            location: format!("the header (reading the {what})"),
            expected: 1,
            found: 0,
        });
    }
    if bytes.get(*pos).is_some_and(|b| !b.is_ascii_whitespace()) {
        return Err(IoError::InvalidHeader {
            format: FORMAT,
            message: format!("expected a {what} of at most 64 characters, found a longer one"),
        });
    }
    Ok(String::from_utf8_lossy(&bytes[start..*pos]).into_owned())
}
