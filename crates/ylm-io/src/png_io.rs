//! PNG reading, with sRGB decoding to linear values.
//!
//! # Conventions
//!
//! - **Channels.** Grey and RGB files give 3-channel RGB images (grey is copied into
//!   all three channels); grey+alpha and RGBA files, and palette or grey/RGB files with
//!   a `tRNS` transparency chunk, give 4-channel RGBA. Palettes are expanded; bit
//!   depths 1, 2 and 4 are expanded to 8 first (the `png` crate's `EXPAND`).
//! - **Colour.** Colour samples are assumed to be sRGB-encoded and are decoded with
//!   the exact piecewise sRGB EOTF ([`srgb_to_linear`]) unless `linear` is true, in which
//!   case they are only normalised to `[0, 1]`. `gAMA`, `cHRM`, `sRGB` and `iCCP` chunks
//!   are not consulted.
//! - **Alpha** is never sRGB-decoded: it is `a / (2^depth - 1)`, straight (not
//!   premultiplied).
//! - **Normalisation.** A sample `u` of bit depth `d` becomes `u / (2^d - 1)` (computed in
//!   `f64`), so 0 maps to 0.0 and the maximum to 1.0 exactly.
//! - Only the first frame of an animated PNG is read. Interlaced files are supported.
//!
//! # Size checks
//!
//! A deflate stream expands by at most 1032:1, so before allocating, the raw image size
//! implied by the `IHDR` chunk is checked against 1032 times the file length (a header
//! claiming a 60000 x 60000 image in a 100-byte file fails at once), and the pixel
//! count against [`crate::MAX_PIXELS`].
//!
//! # References
//!
//! 1. IEC 61966-2-1:1999, sRGB, equation for the inverse (decoding) transfer function.
//! 2. W3C, *Portable Network Graphics (PNG) Specification*, 3rd ed., 2025.

use std::io::Cursor;
use std::path::Path;

use png::{BitDepth, ColorType, Transformations};

use crate::{check_pixels, Image, IoError};

const FORMAT: &str = "PNG";
/// Deflate's largest expansion ratio.
const MAX_DEFLATE_RATIO: u128 = 1032;

/// Read a PNG file. See [`decode`].
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>, linear: bool) -> Result<Image, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?, linear).map_err(|e| e.in_file(path))
}

/// Decode a PNG file held in memory.
///
/// `linear = false` decodes colour samples from sRGB to linear; `linear = true` keeps
/// them as stored (normalised to `[0, 1]`), for data such as normal maps or masks.
///
/// # Returns
///
/// An [`Image`] with `channels` 3 (RGB) or 4 (RGBA), top row first, values in `[0, 1]`.
/// See [the conventions](self#conventions).
///
/// # Errors
///
/// - [`IoError::Png`]: the `png` crate rejected the file (bad signature, CRC, zlib, ...).
/// - [`IoError::TooLarge`]: more than [`crate::MAX_PIXELS`] pixels.
/// - [`IoError::Truncated`]: the header claims more image data than the file could
///   hold even at deflate's maximum compression ratio.
///
/// # Examples
///
/// ```
/// let mut bytes = Vec::new();
/// {
///     let mut enc = png::Encoder::new(&mut bytes, 1, 1);
///     enc.set_color(png::ColorType::Grayscale);
///     let mut w = enc.write_header().unwrap();
///     w.write_image_data(&[255]).unwrap();
/// }
/// let img = ylm_io::png_io::decode(&bytes, false).unwrap();
/// assert_eq!((img.channels, img.data.as_slice()), (3, &[1.0, 1.0, 1.0][..]));
/// ```
pub fn decode(bytes: &[u8], linear: bool) -> Result<Image, IoError> {
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    decoder.set_transformations(Transformations::EXPAND);
    let header = decoder.read_header_info()?;
    let (w, h) = (header.width, header.height);
    check_pixels(FORMAT, w as u64, h as u64)?;
    // Raw (filtered, unexpanded) size: one filter byte per row plus the packed samples.
    let bits = header.color_type.samples() as u128 * header.bit_depth as u8 as u128;
    let raw = (w as u128 * bits).div_ceil(8) * h as u128 + h as u128;
    let most = bytes.len() as u128 * MAX_DEFLATE_RATIO;
    if raw > most {
        return Err(IoError::Truncated {
            format: FORMAT,
            location: format!("image data ({w} x {h} pixels need {raw} bytes after inflating)"),
            expected: (raw / MAX_DEFLATE_RATIO).min(u64::MAX as u128) as u64,
            found: bytes.len() as u64,
        });
    }
    let mut reader = decoder.read_info()?;
    let size = reader.output_buffer_size().ok_or(IoError::TooLarge {
        format: FORMAT,
        width: w as u64,
        height: h as u64,
        limit: crate::MAX_PIXELS,
    })?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf)?;
    let buf = &buf[..info.buffer_size()];
    let (color, depth) = reader.output_color_type();
    let (w, h) = (info.width as usize, info.height as usize);

    let src_channels = color.samples();
    let (alpha, out_channels) = match color {
        ColorType::Grayscale | ColorType::Rgb => (false, 3),
        ColorType::GrayscaleAlpha | ColorType::Rgba => (true, 4),
        // EXPAND turns palettes into RGB(A); anything else would be a png crate change.
        ColorType::Indexed => {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: "an unexpanded palette".into(),
            })
        }
    };
    let samples: Vec<u16> = match depth {
        BitDepth::Eight => buf.iter().map(|&b| b as u16).collect(),
        BitDepth::Sixteen => buf
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]))
            .collect(),
        other => {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: format!("{other:?} output after expansion; expected 8 or 16 bits"),
            })
        }
    };
    let max = if depth == BitDepth::Sixteen {
        u16::MAX as usize
    } else {
        u8::MAX as usize
    };
    let norm = |u: u16| (u as f64 / max as f64) as f32;
    let colour_lut: Vec<f32> = (0..=max as u16)
        .map(|u| {
            if linear {
                norm(u)
            } else {
                srgb_to_linear(u as f64 / max as f64) as f32
            }
        })
        .collect();

    let n = w * h;
    if samples.len() != n * src_channels {
        return Err(IoError::ShapeMismatch {
            what: format!("decoded PNG {w} x {h} x {src_channels}"),
            expected: n * src_channels,
            got: samples.len(),
        });
    }
    let mut data = Vec::with_capacity(n * out_channels);
    for px in samples.chunks_exact(src_channels) {
        let colour = if src_channels >= 3 {
            &px[..3]
        } else {
            &px[..1]
        };
        for c in 0..3 {
            data.push(colour_lut[colour[c.min(colour.len() - 1)] as usize]);
        }
        if alpha {
            data.push(norm(px[src_channels - 1]));
        }
    }
    Ok(Image {
        width: w,
        height: h,
        channels: out_channels,
        data,
    })
}

/// The sRGB electro-optical transfer function (decoding), for `v` in `[0, 1]`.
///
/// ```text
/// linear = v / 12.92                       if v <= 0.04045
///          ((v + 0.055) / 1.055) ^ 2.4     otherwise
/// ```
///
/// IEC 61966-2-1. Inputs outside `[0, 1]` follow the same formula (negative inputs
/// use the linear segment).
pub fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}
