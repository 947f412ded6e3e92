//! Radiance RGBE pictures (`.hdr`, `.pic`): reader and writer.
//!
//! # File layout
//!
//! ```text
//! #?RADIANCE                 magic line ("#?RGBE" also accepted)
//! FORMAT=32-bit_rle_rgbe     optional; 32-bit_rle_xyze is rejected
//! EXPOSURE=2.0               optional, may repeat
//! <other header lines>       comments, SOFTWARE=, VIEW=, ... are ignored
//!                            blank line ends the header
//! -Y 512 +X 1024             resolution line: 512 scanlines of 1024 pixels
//! <scanlines>
//! ```
//!
//! Each pixel is four bytes `(r, g, b, e)`: three mantissas sharing one exponent.
//! A scanline is stored either **flat** (4 bytes per pixel, where the pixel
//! `(1, 1, 1, n)` is an *old-style run*: repeat the previous pixel `n << s` times, with
//! `s` growing by 8 for each consecutive run pixel, as in Radiance's `oldreadcolrs`),
//! or, for widths in `8..=0x7fff`, **new-style RLE**: the marker `2 2 hi lo` with
//! `hi << 8 | lo` = width, then the four channels one after another, each as codes
//! `c > 128` (a run: the next byte repeated `c - 128` times) or `1 <= c <= 128`
//! (a literal: the next `c` bytes). Each scanline picks its encoding independently.
//!
//! # Conventions
//!
//! **RGBE to float.** `e == 0` is black; otherwise `v = m * 2^(e - 136)` (that is
//! `m / 256 * 2^(e - 128)`), with no half-unit offset. This is what `stb_image`, the
//! `image` crate, OpenImageIO and Bruce Walter's `rgbe.c` compute. Radiance's own
//! `colr_color` adds one half: `(m + 0.5) * 2^(e - 136)`, because its encoder
//! truncates. The writer here therefore **rounds** to the nearest mantissa, so that
//! write-then-read is unbiased and accurate to half a mantissa unit (relative error
//! at most `2^-8` of the pixel's largest channel). A file written by Radiance and read
//! here comes out low by half a unit on average (at most `2^-7` relative).
//!
//! **EXPOSURE and COLORCORR are applied.** Radiance records in `EXPOSURE=` a factor
//! already multiplied into the pixels; radiance is the stored value divided by the
//! product of all `EXPOSURE` lines (and, per channel, of all `COLORCORR=` lines). The
//! reader divides, so the returned image is in the units of the original rendering.
//! The writer writes no `EXPOSURE` line, so what it stores is the radiance.
//!
//! **Orientation.** The resolution line names the slow (scanline) axis first.
//! `-Y H +X W` is standard: top scanline first, left to right. All eight
//! combinations (`±Y ±X`, and the transposed `±X ±Y`) are read and reoriented into a
//! top-first [`Image`]; the writer always writes `-Y H +X W`.
//!
//! **Writer range.** Negative values are stored as 0 and values below `2^-128` as
//! black, as Radiance's `setcolr` does; values above the largest RGBE value
//! (`255 * 2^119`, about `1.7e38`) are clamped to it; NaN and infinity are errors.
//!
//! # References
//!
//! 1. G. Ward, "Real Pixels", *Graphics Gems II*, 1991, pp. 80–83 (the RGBE encoding).
//! 2. Radiance file formats, `ray/doc/notes/fileformats` (header, resolution string,
//!    EXPOSURE semantics), and `src/common/color.c` (`freadcolrs`, `oldreadcolrs`,
//!    `fwritecolrs`, `colr_color`, `setcolr`).

use std::path::Path;

use crate::error::escaped_prefix;
use crate::{check_pixels, Image, IoError};

const FORMAT: &str = "Radiance HDR";
/// Scanline widths that may use new-style RLE (Radiance's `MINELEN..=MAXELEN`).
const RLE_WIDTHS: std::ops::RangeInclusive<usize> = 8..=0x7fff;
/// Shortest run the writer encodes as a run rather than as literals.
const MIN_RUN: usize = 4;

/// Read a Radiance `.hdr` file. See [`decode`].
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>) -> Result<Image, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?).map_err(|e| e.in_file(path))
}

/// Decode a Radiance RGBE picture held in memory.
///
/// # Returns
///
/// An [`Image`] with `channels == 3` (linear RGB), top row first, with `EXPOSURE` and
/// `COLORCORR` divided out (see [the conventions](self#conventions)).
///
/// # Errors
///
/// - [`IoError::BadMagic`]: the first line is not `#?RADIANCE` or `#?RGBE`.
/// - [`IoError::Unsupported`]: the header says `FORMAT=32-bit_rle_xyze`.
/// - [`IoError::InvalidHeader`]: an unknown `FORMAT`, a bad `EXPOSURE`/`COLORCORR`
///   value, or a malformed resolution line.
/// - [`IoError::TooLarge`]: more than [`crate::MAX_PIXELS`] pixels.
/// - [`IoError::Truncated`]: the header or a scanline (named) ends early, or the file
///   is too short for the claimed number of scanlines (checked before decoding).
/// - [`IoError::Corrupt`]: a run that overflows its scanline, a zero-length RLE code,
///   an RLE marker whose width disagrees with the resolution line, or an old-style run
///   with no pixel before it in its scanline.
///
/// Bytes after the last scanline are ignored.
pub fn decode(bytes: &[u8]) -> Result<Image, IoError> {
    let header = parse_header(bytes)?;
    let Header {
        res,
        inv_scale,
        data_start,
    } = header;
    check_length(&res, &bytes[data_start..])?;
    let (n_scan, scan_len) = (res.n_scan, res.scan_len);
    let mut reader = ScanReader {
        bytes,
        pos: data_start,
        n_scan,
    };
    let mut line: Vec<[u8; 4]> = Vec::new();
    let mut planar: Vec<u8> = Vec::new();
    let mut out: Vec<f32> = Vec::new();
    for i in 0..if scan_len == 0 { 0 } else { n_scan } {
        line.clear();
        reader.scanline(i, scan_len, &mut line, &mut planar)?;
        debug_assert_eq!(line.len(), scan_len);
        let start = out.len();
        out.resize(start + scan_len * 3, 0.0);
        to_linear(&line, &inv_scale, &mut out[start..]);
    }
    Ok(res.reorient(out))
}

/// The cheapest possible scanline is 4 bytes (one pixel followed by old-style runs), so a
/// file shorter than 4 bytes per scanline cannot be complete. Checked before any
/// allocation; the pixel buffer then grows only as scanlines actually decode.
fn check_length(res: &Resolution, data: &[u8]) -> Result<(), IoError> {
    let (n_scan, scan_len) = (res.n_scan, res.scan_len);
    if scan_len > 0 {
        let need = n_scan as u128 * 4;
        if need > data.len() as u128 {
            return Err(IoError::Truncated {
                format: FORMAT,
                location: format!("pixel data ({n_scan} scanlines of {scan_len} pixels)"),
                expected: need.min(u64::MAX as u128) as u64,
                found: data.len() as u64,
            });
        }
    }
    Ok(())
}

/// One decoded scanline of RGBE pixels to linear RGB (`out`: 3 values per pixel), with
/// `EXPOSURE`/`COLORCORR` divided out.
fn to_linear(line: &[[u8; 4]], inv_scale: &[f64; 3], out: &mut [f32]) {
    for (&p, o) in line.iter().zip(out.chunks_exact_mut(3)) {
        let rgb = rgbe_to_rgb(p);
        for c in 0..3 {
            o[c] = if inv_scale[c] == 1.0 {
                rgb[c]
            } else {
                (rgb[c] as f64 * inv_scale[c]) as f32
            };
        }
    }
}

/// The scanlines of a picture stored top-first (`-Y H +X W`, the standard orientation),
/// decoded on demand: for work that consumes rows as they arrive, such as a projection
/// that runs while the file decodes. The pixels are those of [`decode`], row by row.
pub struct Rows<'a> {
    reader: ScanReader<'a>,
    width: usize,
    height: usize,
    inv_scale: [f64; 3],
    next: usize,
    line: Vec<[u8; 4]>,
    planar: Vec<u8>,
}

/// Start decoding `bytes` row by row. `Ok(None)` when the picture is not stored top-first
/// (any orientation but `-Y H +X W`) or is empty: use [`decode`] for those.
///
/// # Errors
///
/// The header errors of [`decode`], and [`IoError::Truncated`] when the file is too short
/// for its scanlines (checked before any row is decoded).
pub fn rows(bytes: &[u8]) -> Result<Option<Rows<'_>>, IoError> {
    let Header {
        res,
        inv_scale,
        data_start,
    } = parse_header(bytes)?;
    check_length(&res, &bytes[data_start..])?;
    if !(res.y_major && res.major_neg && !res.minor_neg) || res.n_scan == 0 || res.scan_len == 0 {
        return Ok(None);
    }
    Ok(Some(Rows {
        reader: ScanReader {
            bytes,
            pos: data_start,
            n_scan: res.n_scan,
        },
        width: res.scan_len,
        height: res.n_scan,
        inv_scale,
        next: 0,
        line: Vec::new(),
        planar: Vec::new(),
    }))
}

impl Rows<'_> {
    /// Pixels per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Decode the next `out.len() / (3·width)` rows into `out`, linear RGB f32, (rows, W, 3).
    ///
    /// # Errors
    ///
    /// [`decode`]'s scanline errors ([`IoError::Truncated`], [`IoError::Corrupt`]), naming
    /// the scanline; [`IoError::ShapeMismatch`] when `out` is not a whole number of rows or
    /// asks for more rows than remain (nothing is decoded then).
    pub fn read(&mut self, out: &mut [f32]) -> Result<(), IoError> {
        let row_len = 3 * self.width;
        let n = (out.len() / row_len).min(self.height - self.next);
        if out.len() != n * row_len {
            return Err(IoError::ShapeMismatch {
                what: format!(
                    "Radiance HDR rows (whole rows of {row_len} values, {} of {} rows left)",
                    self.height - self.next,
                    self.height
                ),
                expected: n * row_len,
                got: out.len(),
            });
        }
        for o in out.chunks_exact_mut(row_len) {
            self.line.clear();
            self.reader.scanline(self.next, self.width, &mut self.line, &mut self.planar)?;
            debug_assert_eq!(self.line.len(), self.width);
            to_linear(&self.line, &self.inv_scale, o);
            self.next += 1;
        }
        Ok(())
    }
}

/// Encode an image as a Radiance RGBE picture, `-Y H +X W` orientation.
///
/// Scanlines use new-style RLE when `width` is in `8..=0x7fff` and are flat otherwise.
/// One-channel images are written as grey (the value in all three channels).
///
/// # Errors
///
/// - [`IoError::ShapeMismatch`]: `image.data.len()` disagrees with its shape.
/// - [`IoError::Channels`]: `image.channels` is not 1 or 3.
/// - [`IoError::NonFinite`]: a NaN or infinite value, naming the pixel.
///
/// # Examples
///
/// ```
/// use ylm_io::{hdr, Image};
/// let img = Image::from_data(1, 1, 3, vec![1.0, 0.5, 0.25]).unwrap();
/// let back = hdr::decode(&hdr::encode(&img).unwrap()).unwrap();
/// assert_eq!(back, img); // these values are exact in RGBE
/// ```
pub fn encode(image: &Image) -> Result<Vec<u8>, IoError> {
    image.check_len()?;
    let ch = image.channels;
    if ch != 1 && ch != 3 {
        return Err(IoError::Channels {
            format: FORMAT,
            expected: "1 or 3",
            got: ch,
        });
    }
    let (w, h) = (image.width, image.height);
    if let Some(i) = image.data.iter().position(|v| !v.is_finite()) {
        let (p, c) = (i / ch, i % ch);
        return Err(IoError::NonFinite {
            format: FORMAT,
            x: p % w,
            y: p / w,
            c,
            value: image.data[i],
        });
    }
    let mut out = format!("#?RADIANCE\nSOFTWARE=ylm-io\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n")
        .into_bytes();
    let mut line: Vec<[u8; 4]> = Vec::with_capacity(w);
    for y in 0..h {
        line.clear();
        for x in 0..w {
            let p = image.pixel(x, y);
            let rgb = if ch == 1 {
                [p[0]; 3]
            } else {
                [p[0], p[1], p[2]]
            };
            line.push(rgb_to_rgbe(rgb));
        }
        if RLE_WIDTHS.contains(&w) {
            write_rle_scanline(&line, &mut out);
        } else {
            out.extend(line.iter().flatten());
        }
    }
    Ok(out)
}

/// Encode `image` (see [`encode`]) and write it with [`crate::write_atomic`].
///
/// # Errors
///
/// [`encode`]'s errors, or [`IoError::File`].
pub fn write(path: impl AsRef<Path>, image: &Image) -> Result<(), IoError> {
    crate::write_atomic(path, &encode(image)?)
}

/// Convert one RGBE pixel to linear RGB: black if `e == 0`, else `m * 2^(e - 136)`.
///
/// Exact in `f32` for every input. See [the conventions](self#conventions) for why
/// there is no `+ 0.5`.
pub fn rgbe_to_rgb(rgbe: [u8; 4]) -> [f32; 3] {
    let [r, g, b, e] = rgbe;
    if e == 0 {
        return [0.0; 3];
    }
    let f = exp2i(e as i32 - 136);
    // m < 2^8 and the exponent is at least -135 > -149, so each product is an exact f32.
    [
        (r as f64 * f) as f32,
        (g as f64 * f) as f32,
        (b as f64 * f) as f32,
    ]
}

/// Convert linear RGB to the nearest RGBE pixel (for the [`rgbe_to_rgb`] decoding).
///
/// With `d = max(r, g, b)` written as `d = f * 2^k`, `f` in `[0.5, 1)` (C's `frexp`),
/// each mantissa is `round(v * 2^(8 - k))` and the exponent byte is `k + 128`; if the
/// largest mantissa rounds up to 256 the exponent is bumped. Negative values and NaN
/// give 0; values below `2^-128` give black; values above `255 * 2^119` are clamped.
pub fn rgb_to_rgbe(rgb: [f32; 3]) -> [u8; 4] {
    const MAX: f64 = 255.0 * (1u128 << 119) as f64;
    let v = rgb.map(|v| if v > 0.0 { (v as f64).min(MAX) } else { 0.0 });
    let d = v[0].max(v[1]).max(v[2]);
    if d == 0.0 {
        return [0; 4];
    }
    // frexp: every f32 is a normal f64, so the biased exponent field gives k directly.
    let mut k = ((d.to_bits() >> 52) & 0x7ff) as i32 - 1022;
    if k + 128 < 1 {
        return [0; 4];
    }
    let mant = |k: i32| v.map(|x| (x * exp2i(8 - k) + 0.5).floor());
    let mut m = mant(k);
    if m[0].max(m[1]).max(m[2]) >= 256.0 {
        k += 1;
        m = mant(k);
    }
    // k <= 127 because d <= 255 * 2^119 < 2^127, and max m <= 255 there.
    [m[0] as u8, m[1] as u8, m[2] as u8, (k + 128) as u8]
}

/// `2^k` exactly, for `-1022 <= k <= 1023`.
fn exp2i(k: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&k));
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// Write one scanline in new-style RLE. `line.len()` must be in [`RLE_WIDTHS`].
fn write_rle_scanline(line: &[[u8; 4]], out: &mut Vec<u8>) {
    let w = line.len();
    out.extend_from_slice(&[2, 2, (w >> 8) as u8, (w & 0xff) as u8]);
    let mut chan = Vec::with_capacity(w);
    for c in 0..4 {
        chan.clear();
        chan.extend(line.iter().map(|p| p[c]));
        let run_at = |i: usize| {
            chan[i..]
                .iter()
                .take(127)
                .take_while(|&&b| b == chan[i])
                .count()
        };
        let mut i = 0;
        while i < w {
            let run = run_at(i);
            if run >= MIN_RUN {
                out.extend_from_slice(&[128 + run as u8, chan[i]]);
                i += run;
                continue;
            }
            // Literal: up to 128 bytes, stopping where a worthwhile run begins.
            let start = i;
            i += run;
            while i < w && i - start < 128 && run_at(i) < MIN_RUN {
                i += 1;
            }
            let end = i.min(start + 128);
            i = end;
            out.push((end - start) as u8);
            out.extend_from_slice(&chan[start..end]);
        }
    }
}

/// What the header tells the pixel decoder.
struct Header {
    res: Resolution,
    /// `1 / (product of EXPOSURE * product of COLORCORR[c])` per channel.
    inv_scale: [f64; 3],
    /// Offset of the first scanline byte.
    data_start: usize,
}

/// Split off the next `\n`-terminated line at `*pos` (without the `\n` or a `\r`).
fn next_line<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a [u8]> {
    let rest = &bytes[*pos..];
    let n = rest.iter().position(|&b| b == b'\n')?;
    *pos += n + 1;
    let line = &rest[..n];
    Some(line.strip_suffix(b"\r").unwrap_or(line))
}

fn parse_header(bytes: &[u8]) -> Result<Header, IoError> {
    let bad = |message: String| IoError::InvalidHeader {
        format: FORMAT,
        message,
    };
    if !(bytes.starts_with(b"#?RADIANCE") || bytes.starts_with(b"#?RGBE")) {
        return Err(IoError::BadMagic {
            format: FORMAT,
            expected: "\"#?RADIANCE\" or \"#?RGBE\"",
            found: escaped_prefix(bytes, 16),
        });
    }
    let truncated = |what: &str, pos: usize| IoError::Truncated {
        format: FORMAT,
        location: format!("{what} (no line end after byte {pos})"),
        expected: 1,
        found: 0,
    };
    let mut pos = 0;
    let mut exposure = 1.0f64;
    let mut colorcorr = [1.0f64; 3];
    next_line(bytes, &mut pos).ok_or_else(|| truncated("the header", pos))?;
    loop {
        let line = next_line(bytes, &mut pos).ok_or_else(|| truncated("the header", pos))?;
        if line.is_empty() {
            break;
        }
        let text = String::from_utf8_lossy(line);
        if let Some(v) = text.strip_prefix("FORMAT=") {
            match v.trim() {
                "32-bit_rle_rgbe" => {}
                "32-bit_rle_xyze" => {
                    return Err(IoError::Unsupported {
                        format: FORMAT,
                        what: "FORMAT=32-bit_rle_xyze (CIE XYZ pixels); expected 32-bit_rle_rgbe, \
                               convert with Radiance's `ra_xyze -r`"
                            .to_string(),
                    })
                }
                other => {
                    return Err(bad(format!(
                        "expected FORMAT=32-bit_rle_rgbe, found FORMAT={other}"
                    )))
                }
            }
        } else if let Some(v) = text.strip_prefix("EXPOSURE=") {
            let e = v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|e| e.is_finite() && *e > 0.0);
            let e = e.ok_or_else(|| {
                bad(format!(
                    "expected a positive number in EXPOSURE=, found {:?}",
                    v.trim()
                ))
            })?;
            exposure *= e;
        } else if let Some(v) = text.strip_prefix("COLORCORR=") {
            let parts: Vec<Option<f64>> = v
                .split_ascii_whitespace()
                .map(|s| s.parse::<f64>().ok().filter(|e| e.is_finite() && *e > 0.0))
                .collect();
            match parts[..] {
                [Some(r), Some(g), Some(b)] => {
                    colorcorr = [colorcorr[0] * r, colorcorr[1] * g, colorcorr[2] * b];
                }
                _ => {
                    return Err(bad(format!(
                        "expected three positive numbers in COLORCORR=, found {:?}",
                        v.trim()
                    )))
                }
            }
        }
    }
    let res_line =
        next_line(bytes, &mut pos).ok_or_else(|| truncated("the resolution line", pos))?;
    let res = Resolution::parse(res_line)?;
    let inv_scale = colorcorr.map(|c| 1.0 / (exposure * c));
    if inv_scale.iter().any(|s| !s.is_finite() || *s == 0.0) {
        return Err(bad(format!(
            "EXPOSURE {exposure} times COLORCORR {colorcorr:?} is out of range; expected a product \
             whose reciprocal is a finite non-zero number"
        )));
    }
    Ok(Header {
        res,
        inv_scale,
        data_start: pos,
    })
}

/// The resolution line, e.g. `-Y 512 +X 1024`.
#[derive(Debug)]
struct Resolution {
    /// The slow axis is Y (rows are scanlines) rather than X (columns are scanlines).
    y_major: bool,
    /// The slow axis runs in decreasing coordinate (`-`).
    major_neg: bool,
    /// The fast axis runs in decreasing coordinate (`-`).
    minor_neg: bool,
    n_scan: usize,
    scan_len: usize,
}

impl Resolution {
    fn parse(line: &[u8]) -> Result<Resolution, IoError> {
        let text = String::from_utf8_lossy(line);
        let bad = || IoError::InvalidHeader {
            format: FORMAT,
            message: format!("expected a resolution line like \"-Y 512 +X 1024\", found {text:?}"),
        };
        let t: Vec<&str> = text.split_ascii_whitespace().collect();
        let [a1, n1, a2, n2] = t[..] else {
            return Err(bad());
        };
        let axis = |s: &str| match s {
            "-Y" => Some(('Y', true)),
            "+Y" => Some(('Y', false)),
            "-X" => Some(('X', true)),
            "+X" => Some(('X', false)),
            _ => None,
        };
        let size = |s: &str| {
            if s.bytes().all(|b| b.is_ascii_digit()) {
                s.parse::<u64>().ok()
            } else {
                None
            }
        };
        let ((ax1, neg1), (ax2, neg2)) = (axis(a1).ok_or_else(bad)?, axis(a2).ok_or_else(bad)?);
        let (n1, n2) = (size(n1).ok_or_else(bad)?, size(n2).ok_or_else(bad)?);
        if ax1 == ax2 {
            return Err(bad());
        }
        let (w, h) = if ax1 == 'Y' { (n2, n1) } else { (n1, n2) };
        check_pixels(FORMAT, w, h)?;
        let to_usize = |n: u64| {
            usize::try_from(n).map_err(|_| IoError::TooLarge {
                format: FORMAT,
                width: w,
                height: h,
                limit: crate::MAX_PIXELS,
            })
        };
        Ok(Resolution {
            y_major: ax1 == 'Y',
            major_neg: neg1,
            minor_neg: neg2,
            n_scan: to_usize(n1)?,
            scan_len: to_usize(n2)?,
        })
    }

    /// Turn scanlines in file order (`n_scan * scan_len * 3` values) into a top-first image.
    fn reorient(&self, file_order: Vec<f32>) -> Image {
        let (ns, nl) = (self.n_scan, self.scan_len);
        let (width, height) = if self.y_major { (nl, ns) } else { (ns, nl) };
        if ns == 0 || nl == 0 {
            return Image {
                width,
                height,
                channels: 3,
                data: Vec::new(),
            };
        }
        // Radiance's Y axis points up, so "-Y" (decreasing Y) is top-first.
        if self.y_major && self.major_neg && !self.minor_neg {
            return Image {
                width,
                height,
                channels: 3,
                data: file_order,
            };
        }
        let mut data = vec![0.0; file_order.len()];
        for i in 0..ns {
            let major = if self.y_major == self.major_neg {
                i
            } else {
                ns - 1 - i
            };
            for j in 0..nl {
                let minor = if self.y_major != self.minor_neg {
                    j
                } else {
                    nl - 1 - j
                };
                let (x, y) = if self.y_major {
                    (minor, major)
                } else {
                    (major, minor)
                };
                let src = (i * nl + j) * 3;
                let dst = (y * width + x) * 3;
                data[dst..dst + 3].copy_from_slice(&file_order[src..src + 3]);
            }
        }
        Image {
            width,
            height,
            channels: 3,
            data,
        }
    }
}

/// Reads scanlines from the pixel data.
struct ScanReader<'a> {
    /// The whole file.
    bytes: &'a [u8],
    /// The next byte to read.
    pos: usize,
    n_scan: usize,
}

impl ScanReader<'_> {
    fn truncated(&self, i: usize, what: &str, expected: usize) -> IoError {
        IoError::Truncated {
            format: FORMAT,
            location: format!("scanline {i} of {} ({what})", self.n_scan),
            expected: expected as u64,
            found: (self.bytes.len() - self.pos) as u64,
        }
    }

    fn corrupt(&self, i: usize, message: String) -> IoError {
        IoError::Corrupt {
            format: FORMAT,
            location: format!(
                "scanline {i} of {} (byte {} of the file)",
                self.n_scan, self.pos
            ),
            message,
        }
    }

    fn take(&mut self, n: usize, i: usize, what: &str) -> Result<&[u8], IoError> {
        if self.bytes.len() - self.pos < n {
            return Err(self.truncated(i, what, n));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// Decode scanline `i` of `len` pixels into `line` (which starts empty).
    fn scanline(
        &mut self,
        i: usize,
        len: usize,
        line: &mut Vec<[u8; 4]>,
        planar: &mut Vec<u8>,
    ) -> Result<(), IoError> {
        if !RLE_WIDTHS.contains(&len) {
            return self.old_scanline(i, len, line);
        }
        let rest = &self.bytes[self.pos..];
        if rest.first() != Some(&2) {
            return self.old_scanline(i, len, line);
        }
        let head: [u8; 4] = self.take(4, i, "RLE marker")?.try_into().unwrap_or([0; 4]);
        if head[1] != 2 || head[2] & 0x80 != 0 {
            // Not a marker: a flat pixel that happens to start with 2 (as in freadcolrs).
            line.push(head);
            return self.old_scanline(i, len, line);
        }
        let claimed = (head[2] as usize) << 8 | head[3] as usize;
        if claimed != len {
            return Err(self.corrupt(
                i,
                format!("RLE marker gives scanline width {claimed}, expected {len} from the resolution line"),
            ));
        }
        planar.clear();
        planar.resize(4 * len, 0);
        for c in 0..4 {
            let chan = &mut planar[c * len..(c + 1) * len];
            let mut j = 0;
            while j < len {
                let code = self.take(1, i, "RLE code")?[0] as usize;
                let (n, run) = if code > 128 {
                    (code - 128, true)
                } else {
                    (code, false)
                };
                if n == 0 {
                    return Err(self.corrupt(
                        i,
                        format!("zero-length RLE literal in channel {c} at pixel {j}"),
                    ));
                }
                if j + n > len {
                    return Err(self.corrupt(
                        i,
                        format!(
                            "RLE {} of {n} in channel {c} at pixel {j} overflows the scanline: \
                             expected at most {} pixels",
                            if run { "run" } else { "literal" },
                            len - j
                        ),
                    ));
                }
                if run {
                    let v = self.take(1, i, "RLE run value")?[0];
                    chan[j..j + n].fill(v);
                } else {
                    chan[j..j + n].copy_from_slice(self.take(n, i, "RLE literal")?);
                }
                j += n;
            }
        }
        line.extend((0..len).map(|j| {
            [
                planar[j],
                planar[len + j],
                planar[2 * len + j],
                planar[3 * len + j],
            ]
        }));
        Ok(())
    }

    /// Flat pixels with old-style runs, appended to `line` until it holds `len` pixels.
    fn old_scanline(
        &mut self,
        i: usize,
        len: usize,
        line: &mut Vec<[u8; 4]>,
    ) -> Result<(), IoError> {
        let mut shift = 0u32;
        while line.len() < len {
            let p: [u8; 4] = self.take(4, i, "pixel")?.try_into().unwrap_or([0; 4]);
            if p[..3] == [1, 1, 1] {
                let Some(&prev) = line.last() else {
                    return Err(self.corrupt(
                        i,
                        "old-style run (1 1 1 n) at the start of a scanline: expected a pixel to repeat".into(),
                    ));
                };
                let left = len - line.len();
                let count = if p[3] == 0 {
                    0
                } else if shift >= 40 {
                    u64::MAX
                } else {
                    (p[3] as u64) << shift
                };
                if count > left as u64 {
                    return Err(self.corrupt(
                        i,
                        format!("old-style run of {count} pixels overflows the scanline: expected at most {left}"),
                    ));
                }
                line.extend(std::iter::repeat_n(prev, count as usize));
                shift = shift.saturating_add(8);
            } else {
                line.push(p);
                shift = 0;
            }
        }
        Ok(())
    }
}
