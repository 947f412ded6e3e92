//! OpenEXR (`.exr`): reader and writer, through the [`exr`](https://docs.rs/exr) crate.
//!
//! # What is read
//!
//! | Feature | Read |
//! |---------|------|
//! | Storage | scanline and tiled parts; of a mip- or rip-mapped part, only the full-resolution level |
//! | Compression | none, RLE, ZIPS, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB (all of OpenEXR 3.3's) |
//! | Sample types | HALF (exact in `f32`), FLOAT, UINT (converted with `as f32`, exact below 2^24) |
//! | Channels | `R`,`G`,`B` (+`A`) or `Y` (+`A`), optionally behind a layer prefix (`diffuse.R`) |
//! | Parts | single- and multi-part files; one channel group is chosen (below) |
//!
//! Compressions added after OpenEXR 3.3 (HTJ2K256 = 10, HTJ2K32 = 11, and the codes 12 and 13
//! that OpenEXR 3.5 writes as LJ2K and ZSTD), deep parts and chroma-subsampled channels fail
//! with [`IoError::Unsupported`] naming what was found and how to convert the file. The
//! compression is read from each part's header by this module before the `exr` crate
//! is called, so the error names it exactly.
//!
//! # Conventions
//!
//! **Which channels.** Channel names are split at their last `.` into a group prefix and a
//! suffix, per part. The first group (parts in file order, channels in name order) that
//! has `R`, `G` and `B` is chosen, preferring in turn a group with no prefix and a group
//! whose prefix ends in `Combined` (Blender's beauty pass, `ViewLayer.Combined.R`). Without
//! any RGB group, the first group with `Y` (luminance) is used and copied into all three
//! colour channels, as [`crate::png_io`] does with grey. The group's `A`, if any, makes the
//! image RGBA. Other channels (depth, normals, AOVs) are ignored.
//!
//! **Windows.** The returned image covers the file's *display window*. Pixels of the
//! display window outside the chosen part's *data window* are zero; data outside the
//! display window is dropped. Row 0 is the top (`y = displayWindow.min.y`), as OpenEXR's
//! y axis points down.
//!
//! **Alpha.** OpenEXR stores premultiplied (associated) colour; [`Image`] holds straight
//! alpha. The reader divides colour by alpha where `a > 0` and keeps the stored colour
//! where `a <= 0` (an emissive pixel with no coverage); the writer multiplies by alpha. So an
//! RGBA round trip is bit-exact where `a` is 0 or 1 and within one rounding of `c * a / a`
//! elsewhere; RGB round trips are bit-exact.
//!
//! **Writer.** [`encode`] writes one scanline part with `f32` channels `R`, `G`, `B`
//! (and `A`), increasing line order, display window = data window = the image. NaN and
//! infinity are stored as they are. PXR24 (24-bit floats), DWAA and DWAB (DCT of the
//! colour channels after rounding them to half) are lossy for `f32` data; every other
//! [`Compression`] is lossless. Of two decoders of the same DWA file, this one and
//! OpenEXR's agree bit for bit on HALF data and to within a few half ulps on FLOAT colour
//! channels (their float-to-half roundings differ), as the tests check.
//!
//! # Robustness
//!
//! Before the `exr` crate sees the bytes, this module parses every header and offset
//! table itself and checks: the version flags; each part's type (deep parts are
//! rejected, the `exr` crate would panic on them); the compression code; the window sizes
//! against [`crate::MAX_PIXELS`]; the raw pixel bytes against the file length times the
//! compression's largest plausible expansion ([`max_expansion`]); and that every chunk in
//! every offset table lies inside the file. Decoding then runs on the calling thread (the
//! `exr` crate's parallel decoder would abort the process on an internal panic) inside
//! [`std::panic::catch_unwind`], so a bug in the decoder becomes [`IoError::Corrupt`].
//!
//! # References
//!
//! 1. OpenEXR, *OpenEXR File Layout* (`openexr.com/en/latest/OpenEXRFileLayout.html`):
//!    magic number, version field flags, header attributes, offset tables, chunk layout.
//! 2. OpenEXR, *Technical Introduction*: data and display windows, premultiplied alpha,
//!    the compression methods and their scanlines per block.
//! 3. OpenEXR, *Interpreting OpenEXR Deep Pixels* and *Multi-Part and Deep Data*: part
//!    `type` values.

use std::io::Cursor;
use std::path::Path;

use ::exr::prelude as x;
use ::exr::prelude::traits::{ReadChannels as _, ReadLayers as _, WritableImage as _};

use crate::{check_pixels, Image, IoError};

const FORMAT: &str = "OpenEXR";
const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
/// What to tell the user to do with a file this module cannot read.
const CONVERT_HINT: &str =
    "re-save with ZIP or PIZ, e.g. `oiiotool in.exr --compression zip -o out.exr`";

/// An OpenEXR compression method that this module can read and write.
///
/// The discriminants are the codes of the header's `compression` attribute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Compression {
    /// No compression.
    None = 0,
    /// Run-length encoding of bytes, one scanline per block.
    Rle = 1,
    /// zlib, one scanline per block.
    Zips = 2,
    /// zlib, 16 scanlines per block. The writer's default.
    #[default]
    Zip = 3,
    /// Wavelet + Huffman, 32 scanlines per block; lossless, good on noisy renders.
    Piz = 4,
    /// FLOAT rounded to 24 bits, then zlib. Lossy for `f32`, lossless for half and uint.
    Pxr24 = 5,
    /// 4 x 4 blocks of HALF packed to 14 bytes: lossy for half, other types stored as is.
    B44 = 6,
    /// B44, with flat blocks packed to 3 bytes.
    B44a = 7,
    /// Lossy DCT on the colour channels (`R`, `G`, `B`, `Y`, quantised to half first),
    /// 32 scanlines per block; `A` and other channels lossless. Blender's and many HDRI
    /// sites' default.
    Dwaa = 8,
    /// DWAA with 256 scanlines per block.
    Dwab = 9,
}

impl Compression {
    /// Every method, in code order.
    pub const ALL: [Compression; 10] = [
        Compression::None,
        Compression::Rle,
        Compression::Zips,
        Compression::Zip,
        Compression::Piz,
        Compression::Pxr24,
        Compression::B44,
        Compression::B44a,
        Compression::Dwaa,
        Compression::Dwab,
    ];

    /// The method with header code `code`, if this module supports it.
    pub fn from_code(code: u8) -> Option<Compression> {
        Compression::ALL.get(code as usize).copied()
    }

    /// The header code (`0..=9`).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The name OpenEXR's tools use, e.g. `"ZIP"`, `"DWAA"`.
    pub fn name(self) -> &'static str {
        compression_name(self.code())
    }

    /// Whether [`encode`] followed by [`decode`] gives back `f32` data bit for bit
    /// (up to the premultiplication of RGBA; see [the conventions](self#conventions)).
    pub fn is_lossless_for_f32(self) -> bool {
        !matches!(
            self,
            Compression::Pxr24 | Compression::Dwaa | Compression::Dwab
        )
    }

    fn to_exr(self) -> x::Compression {
        match self {
            Compression::None => x::Compression::Uncompressed,
            Compression::Rle => x::Compression::RLE,
            Compression::Zips => x::Compression::ZIP1,
            Compression::Zip => x::Compression::ZIP16,
            Compression::Piz => x::Compression::PIZ,
            Compression::Pxr24 => x::Compression::PXR24,
            Compression::B44 => x::Compression::B44,
            Compression::B44a => x::Compression::B44A,
            Compression::Dwaa => x::Compression::DWAA(None),
            Compression::Dwab => x::Compression::DWAB(None),
        }
    }
}

/// The name of compression code `code`, including codes this module cannot read.
fn compression_name(code: u8) -> &'static str {
    match code {
        0 => "no",
        1 => "RLE",
        2 => "ZIPS",
        3 => "ZIP",
        4 => "PIZ",
        5 => "PXR24",
        6 => "B44",
        7 => "B44A",
        8 => "DWAA",
        9 => "DWAB",
        10 => "HTJ2K256 (OpenEXR 3.4+)",
        11 => "HTJ2K32 (OpenEXR 3.4+)",
        12 => "LJ2K (OpenEXR 3.5+)",
        13 => "ZSTD (OpenEXR 3.5+)",
        _ => "unknown",
    }
}

/// Scanlines per chunk of a scanline part (OpenEXR Technical Introduction, table of
/// compression methods).
fn lines_per_block(c: Compression) -> u64 {
    match c {
        Compression::None | Compression::Rle | Compression::Zips => 1,
        Compression::Zip | Compression::Pxr24 => 16,
        Compression::Piz | Compression::B44 | Compression::B44a | Compression::Dwaa => 32,
        Compression::Dwab => 256,
    }
}

/// The largest ratio of raw pixel bytes to file bytes that a real file compressed with
/// `c` can reach, used only to reject absurd headers before allocating.
///
/// Each bound is generous: deflate expands at most 1032:1 (ZIP, ZIPS; PXR24 first drops
/// FLOAT to 3 bytes); a byte run of 128 costs 2 bytes (RLE); Huffman with run codes spends
/// about 11 bits on 255 equal 16-bit values (PIZ, ~370:1, bound 4096); a flat B44A block
/// is 3 bytes for 32; DWA keeps one deflated DC value per 8 x 8 block (~132000:1, bound
/// 2^18).
pub fn max_expansion(c: Compression) -> u64 {
    match c {
        Compression::None => 1,
        Compression::Rle => 128,
        Compression::Zips | Compression::Zip => 1032,
        Compression::Pxr24 => 2048,
        Compression::Piz => 4096,
        Compression::B44 | Compression::B44a => 32,
        Compression::Dwaa | Compression::Dwab => 1 << 18,
    }
}

/// Read an OpenEXR file. See [`decode`].
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>) -> Result<Image, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?).map_err(|e| e.in_file(path))
}

/// Decode an OpenEXR file held in memory.
///
/// # Returns
///
/// An [`Image`] with `channels` 3 (RGB, or luminance copied to RGB) or 4 (RGBA, straight
/// alpha), covering the display window, top row first. See
/// [the conventions](self#conventions) for which channels are read and how windows and
/// alpha are handled.
///
/// # Errors
///
/// - [`IoError::BadMagic`]: the file does not start with `76 2f 31 01`.
/// - [`IoError::Unsupported`]: a file version other than 2, unknown version flags, a
///   deep part, a compression other than the ten of [`Compression`] (named, with how to
///   convert the file), no `R`/`G`/`B` or `Y` channels (the names found are listed), or
///   subsampled channels.
/// - [`IoError::InvalidHeader`]: a malformed or missing header attribute (named).
/// - [`IoError::TooLarge`]: a data or display window of more than [`crate::MAX_PIXELS`]
///   pixels.
/// - [`IoError::Truncated`]: the headers, an offset table or a chunk (named) end early,
///   or the raw pixel data could not fit in the file at the compression's
///   [`max_expansion`].
/// - [`IoError::Corrupt`]: an offset pointing into the headers, or data the `exr` crate
///   rejects (its message is kept).
///
/// # Examples
///
/// ```
/// use ylm_io::{exr, Image};
/// let img = Image::from_data(2, 1, 3, vec![0.5, 1.0, 2.0, 4.0, 8.0, 16.0]).unwrap();
/// let bytes = exr::encode(&img, exr::Compression::Piz).unwrap();
/// assert_eq!(exr::decode(&bytes).unwrap(), img);
/// ```
pub fn decode(bytes: &[u8]) -> Result<Image, IoError> {
    let parts = parse_headers(bytes)?;
    for p in &parts {
        let (w, h) = p.data_window.size();
        let raw = p.raw_bytes();
        let bound = (bytes.len() as u128) * max_expansion(p.compression) as u128;
        if raw > bound {
            return Err(IoError::Truncated {
                format: FORMAT,
                location: format!(
                    "pixel data of part {} ({w} x {h}, {} channels, {} compression)",
                    p.index,
                    p.channels.len(),
                    p.compression.name()
                ),
                expected: (raw / max_expansion(p.compression) as u128).min(u64::MAX as u128) as u64,
                found: bytes.len() as u64,
            });
        }
    }
    let image = std::panic::catch_unwind(|| {
        x::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .non_parallel()
            .from_buffered(Cursor::new(bytes))
    })
    .map_err(|panic| IoError::Corrupt {
        format: FORMAT,
        location: "pixel data".to_string(),
        message: format!("the exr crate panicked: {}", panic_message(&panic)),
    })?
    .map_err(from_exr_error)?;
    to_image(&image, &parts)
}

/// Encode `image` (3 or 4 channels) as a single-part scanline OpenEXR file with `f32`
/// channels and the given compression. See [the conventions](self#conventions).
///
/// # Errors
///
/// - [`IoError::ShapeMismatch`]: `image.data.len()` disagrees with its shape.
/// - [`IoError::Channels`]: `image.channels` is not 3 or 4.
/// - [`IoError::Unsupported`]: the image is empty or wider or taller than `i32::MAX`
///   (OpenEXR windows are non-empty `i32` boxes).
pub fn encode(image: &Image, compression: Compression) -> Result<Vec<u8>, IoError> {
    image.check_len()?;
    let (w, h, nc) = (image.width, image.height, image.channels);
    let names: &[&str] = match nc {
        3 => &["R", "G", "B"],
        4 => &["R", "G", "B", "A"],
        got => {
            return Err(IoError::Channels {
                format: FORMAT,
                expected: "3 (RGB) or 4 (RGBA)",
                got,
            })
        }
    };
    if w == 0 || h == 0 || w > i32::MAX as usize || h > i32::MAX as usize {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!("writing a {w} x {h} image (sizes must be 1..=2^31-1)"),
        });
    }
    // Planar channels; colour premultiplied by alpha as OpenEXR stores it.
    let mut planes: Vec<Vec<f32>> = (0..nc).map(|_| Vec::with_capacity(w * h)).collect();
    for px in image.data.chunks_exact(nc) {
        let a = if nc == 4 { px[3] } else { 1.0 };
        for (c, plane) in planes.iter_mut().enumerate() {
            // a <= 0 stays unmultiplied, as the reader reads it (see the conventions).
            plane.push(if c < 3 && a > 0.0 { px[c] * a } else { px[c] });
        }
    }
    let list = names
        .iter()
        .zip(planes)
        .map(|(&n, p)| x::AnyChannel::new(n, x::FlatSamples::F32(p)))
        .collect::<Vec<_>>();
    let channels = x::AnyChannels::sort(x::SmallVec::from_vec(list));
    let encoding = x::Encoding {
        compression: compression.to_exr(),
        blocks: x::Blocks::ScanLines,
        line_order: x::LineOrder::Increasing,
    };
    let layer = x::Layer::new((w, h), x::LayerAttributes::default(), encoding, channels);
    let mut out = Vec::new();
    x::Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(Cursor::new(&mut out))
        .map_err(|e| IoError::Unsupported {
            format: FORMAT,
            what: format!("writing this {w} x {h} image ({e})"),
        })?;
    Ok(out)
}

/// Write `image` to `path` as OpenEXR with [`Compression::Zip`], atomically (see
/// [`crate::write_atomic`]).
///
/// # Errors
///
/// [`encode`]'s errors, or [`IoError::File`].
pub fn write(path: impl AsRef<Path>, image: &Image) -> Result<(), IoError> {
    crate::write_atomic(path, &encode(image, Compression::Zip)?)
}

// ---------------------------------------------------------------------------------------
// Header parsing (OpenEXR File Layout, reference 1).

/// A box of pixels, bounds inclusive as in the file.
#[derive(Clone, Copy, Debug)]
struct Window {
    min: (i32, i32),
    max: (i32, i32),
}

impl Window {
    /// Width and height (positive once [`parse_window`] accepted it).
    fn size(self) -> (u64, u64) {
        (
            (self.max.0 as i64 - self.min.0 as i64 + 1) as u64,
            (self.max.1 as i64 - self.min.1 as i64 + 1) as u64,
        )
    }
}

/// A channel as listed in the `channels` attribute.
#[derive(Debug)]
struct ChannelInfo {
    /// Bytes per sample: 4 (UINT, FLOAT) or 2 (HALF).
    bytes: u64,
    sampling: (u64, u64),
}

#[derive(Debug)]
enum Storage {
    Scanline,
    Tiled {
        tile: (u64, u64),
        /// 0 one level, 1 mipmap, 2 ripmap.
        level_mode: u8,
        round_up: bool,
    },
}

/// What this module needs from one part's header.
#[derive(Debug)]
struct Part {
    index: usize,
    compression: Compression,
    data_window: Window,
    channels: Vec<ChannelInfo>,
    storage: Storage,
    chunk_count: Option<u64>,
}

impl Part {
    /// Bytes of uncompressed level-0 pixel data.
    fn raw_bytes(&self) -> u128 {
        let (w, h) = self.data_window.size();
        self.channels
            .iter()
            .map(|c| {
                (w.div_ceil(c.sampling.0) as u128)
                    * (h.div_ceil(c.sampling.1) as u128)
                    * c.bytes as u128
            })
            .sum()
    }

    /// Number of chunks in the offset table (saturating; checked against the file).
    fn chunks(&self) -> u64 {
        if let Some(n) = self.chunk_count {
            return n;
        }
        let (w, h) = self.data_window.size();
        match self.storage {
            Storage::Scanline => h.div_ceil(lines_per_block(self.compression)),
            Storage::Tiled {
                tile,
                level_mode,
                round_up,
            } => {
                let levels = |n: u64| {
                    let floor = 63 - n.leading_zeros() as u64; // floor(log2 n), n >= 1
                    let ceil = floor + u64::from(!n.is_power_of_two());
                    1 + if round_up { ceil } else { floor }
                };
                let size = |n: u64, l: u64| {
                    if l >= 64 {
                        1
                    } else if round_up {
                        n.div_ceil(1 << l).max(1)
                    } else {
                        (n >> l).max(1)
                    }
                };
                let tiles =
                    |lw: u64, lh: u64| lw.div_ceil(tile.0).saturating_mul(lh.div_ceil(tile.1));
                match level_mode {
                    0 => tiles(w, h),
                    1 => (0..levels(w.max(h)))
                        .map(|l| tiles(size(w, l), size(h, l)))
                        .fold(0u64, u64::saturating_add),
                    _ => (0..levels(w))
                        .flat_map(|lx| (0..levels(h)).map(move |ly| (lx, ly)))
                        .map(|(lx, ly)| tiles(size(w, lx), size(h, ly)))
                        .fold(0u64, u64::saturating_add),
                }
            }
        }
    }
}

/// A little-endian cursor over the file that reports truncation by location.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, location: impl FnOnce() -> String) -> Result<&'a [u8], IoError> {
        let left = self.bytes.len() - self.pos;
        if n > left {
            return Err(IoError::Truncated {
                format: FORMAT,
                location: location(),
                expected: n as u64,
                found: left as u64,
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// A NUL-terminated name of at most `max_len` bytes (31, or 255 with long names).
    fn name(&mut self, max_len: usize, what: &str) -> Result<String, IoError> {
        let rest = &self.bytes[self.pos..];
        let Some(end) = rest.iter().take(max_len + 1).position(|&b| b == 0) else {
            if rest.len() <= max_len {
                return Err(IoError::Truncated {
                    format: FORMAT,
                    location: format!("{what} (no terminating NUL)"),
                    expected: rest.len() as u64 + 1,
                    found: rest.len() as u64,
                });
            }
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!("{what} is longer than {max_len} bytes"),
            });
        };
        self.pos += end + 1;
        Ok(String::from_utf8_lossy(&rest[..end]).into_owned())
    }
}

fn le_i32(b: &[u8]) -> i32 {
    i32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// A raw attribute: name, type name, value bytes.
struct Attribute<'a> {
    name: String,
    ty: String,
    value: &'a [u8],
}

/// Parse the magic, version field and every part header, then check each offset table
/// and each chunk's extent.
fn parse_headers(bytes: &[u8]) -> Result<Vec<Part>, IoError> {
    if !bytes.starts_with(&MAGIC) {
        return Err(IoError::BadMagic {
            format: FORMAT,
            expected: "76 2f 31 01",
            found: crate::error::hex_prefix(bytes, 4),
        });
    }
    let mut r = Reader { bytes, pos: 4 };
    let version = u32::from_le_bytes(
        r.take(4, || "version field".to_string())?
            .try_into()
            .unwrap_or_default(),
    );
    let (number, flags) = (version & 0xff, version >> 8);
    if number != 2 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!("file format version {number} (expected 2)"),
        });
    }
    // Bits 9..=12 of the version field: tiled, long names, non-image (deep), multi-part.
    let (tiled, long_names, deep, multipart) = (
        flags & 0x2 != 0,
        flags & 0x4 != 0,
        flags & 0x8 != 0,
        flags & 0x10 != 0,
    );
    if flags & !0x1e != 0 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!("version flags {version:#010x} (unknown bits set)"),
        });
    }
    if deep && !multipart {
        return Err(deep_error(0));
    }
    let max_name = if long_names { 255 } else { 31 };

    let mut parts = Vec::new();
    loop {
        let index = parts.len();
        let mut attrs = Vec::new();
        loop {
            let name = r.name(max_name, &format!("attribute name in header {index}"))?;
            if name.is_empty() {
                break;
            }
            let ty = r.name(max_name, &format!("type of attribute {name:?}"))?;
            let size = le_i32(r.take(4, || format!("size of attribute {name:?}"))?);
            let size = usize::try_from(size).map_err(|_| IoError::InvalidHeader {
                format: FORMAT,
                message: format!("attribute {name:?} has negative size {size}"),
            })?;
            let value = r.take(size, || format!("value of attribute {name:?}"))?;
            attrs.push(Attribute { name, ty, value });
        }
        if attrs.is_empty() {
            if index == 0 {
                return Err(IoError::InvalidHeader {
                    format: FORMAT,
                    message: "the first header has no attributes".to_string(),
                });
            }
            break; // The empty header that ends a multi-part file's header list.
        }
        parts.push(parse_part(index, &attrs, tiled, multipart)?);
        if !multipart {
            break;
        }
    }

    // Offset tables: one u64 per chunk and part, then the chunks.
    let mut tables = Vec::with_capacity(parts.len());
    for p in &parts {
        let n = p.chunks();
        let need = n.saturating_mul(8);
        let left = (bytes.len() - r.pos) as u64;
        if need > left {
            return Err(IoError::Truncated {
                format: FORMAT,
                location: format!("offset table of part {} ({n} chunks)", p.index),
                expected: need,
                found: left,
            });
        }
        tables.push(r.take(need as usize, String::new)?);
    }
    let headers_end = r.pos as u64;
    for (p, table) in parts.iter().zip(tables) {
        let head = match p.storage {
            Storage::Scanline => 8,
            Storage::Tiled { .. } => 20,
        } + if multipart { 4 } else { 0 };
        let n = table.len() / 8;
        for (i, o) in table.chunks_exact(8).enumerate() {
            let off = u64::from_le_bytes(o.try_into().unwrap_or_default());
            let location = || format!("chunk {i} of {n} in part {}", p.index);
            if off < headers_end {
                return Err(IoError::Corrupt {
                    format: FORMAT,
                    location: location(),
                    message: format!(
                        "offset {off} points into the headers (which end at byte {headers_end}); \
                         the file was probably not completely written"
                    ),
                });
            }
            let left = (bytes.len() as u64).saturating_sub(off);
            if left < head {
                return Err(IoError::Truncated {
                    format: FORMAT,
                    location: location(),
                    expected: head,
                    found: left,
                });
            }
            let at = (off + head - 4) as usize;
            let size = le_i32(&bytes[at..at + 4]);
            if size < 0 || (size as u64) > left - head {
                if size < 0 {
                    return Err(IoError::Corrupt {
                        format: FORMAT,
                        location: location(),
                        message: format!("negative data size {size}"),
                    });
                }
                return Err(IoError::Truncated {
                    format: FORMAT,
                    location: location(),
                    expected: head + size as u64,
                    found: left,
                });
            }
            if matches!(p.compression, Compression::Dwaa | Compression::Dwab) {
                let coords = &bytes[off as usize + if multipart { 4 } else { 0 }..at];
                let data = &bytes[at + 4..at + 4 + size as usize];
                check_dwa_counters(p, coords, data).map_err(|message| IoError::Corrupt {
                    format: FORMAT,
                    location: location(),
                    message,
                })?;
            }
        }
    }
    Ok(parts)
}

/// Samples of a channel with sampling rate `s` at coordinates `a..=b`: the multiples of
/// `s` in that range (OpenEXR's `numSamples`).
fn num_samples(s: u64, a: i64, b: i64) -> u64 {
    let s = s as i64;
    (b.div_euclid(s) - (a - 1).div_euclid(s)).max(0) as u64
}

/// Check the counters at the start of a DWAA/DWAB chunk against the size of the chunk.
///
/// The `exr` crate sizes its zlib output buffers from these counters before inflating,
/// so a damaged counter would otherwise make it allocate without bound (and abort).
/// `coords` are the chunk header's coordinates (after any part number): `y` for
/// scanlines, `tile x, tile y, level x, level y` for tiles. A chunk whose data is as
/// long as its raw pixels is stored uncompressed and has no counters.
fn check_dwa_counters(p: &Part, coords: &[u8], data: &[u8]) -> Result<(), String> {
    let (w, h) = p.data_window.size();
    let (x0, y0) = (p.data_window.min.0 as i64, p.data_window.min.1 as i64);
    let (cw, ch, cy0) = match p.storage {
        Storage::Scanline => {
            let y = le_i32(coords) as i64;
            let end = (y0 + h as i64).min(y + lines_per_block(p.compression) as i64);
            (w, (end - y).clamp(0, 256) as u64, y)
        }
        Storage::Tiled { tile, round_up, .. } => {
            let c: Vec<i64> = (0..4).map(|i| le_i32(&coords[4 * i..]) as i64).collect();
            let level = |n: u64, l: i64| {
                let l = l.clamp(0, 63) as u32;
                if round_up {
                    n.div_ceil(1 << l).max(1)
                } else {
                    (n >> l).max(1)
                }
            };
            let edge = |lsize: u64, t: u64, i: i64| {
                let start = (i.max(0) as u64).saturating_mul(t);
                lsize.saturating_sub(start).clamp(1, t)
            };
            let (lw, lh) = (level(w, c[2]), level(h, c[3]));
            (edge(lw, tile.0, c[0]), edge(lh, tile.1, c[1]), 0)
        }
    };
    let (mut raw, mut padded) = (0u64, 0u64);
    for c in &p.channels {
        let (nx, ny) = match p.storage {
            Storage::Scanline => (
                num_samples(c.sampling.0, x0, x0 + cw as i64 - 1),
                num_samples(c.sampling.1, cy0, cy0 + ch as i64 - 1),
            ),
            Storage::Tiled { .. } => (cw, ch),
        };
        raw = raw.saturating_add(nx.saturating_mul(ny).saturating_mul(c.bytes));
        padded = padded.saturating_add(nx.div_ceil(8).saturating_mul(ny.div_ceil(8)) * 64);
    }
    if data.len() as u64 >= raw {
        return Ok(()); // stored uncompressed
    }
    let Some(head) = data.get(..88) else {
        return Ok(()); // too short for counters: the exr crate reports it
    };
    let counter =
        |i: usize| u64::from_le_bytes(head[8 * i..8 * i + 8].try_into().unwrap_or_default());
    // (index, name, limit): the sizes of the unpacked sections, bounded by the chunk's raw
    // bytes, by its sample count padded to 8 x 8 DCT blocks, or (the zlib output that RLE
    // then expands) twice the raw bytes.
    let limits = [
        (1, "unknownUncompressedSize", raw),
        (
            6,
            "rleUncompressedSize",
            raw.saturating_mul(2).saturating_add(64),
        ),
        (7, "rleRawSize", raw),
        (8, "totalAcUncompressedCount", padded),
        (9, "totalDcUncompressedCount", padded),
    ];
    for (i, name, limit) in limits {
        let v = counter(i);
        if v > limit {
            return Err(format!(
                "DWA counter {name} is {v}, more than the {limit} this {cw} x {ch} chunk can hold"
            ));
        }
    }
    Ok(())
}

fn deep_error(index: usize) -> IoError {
    IoError::Unsupported {
        format: FORMAT,
        what: format!("deep data (part {index}); flatten it first, e.g. `oiiotool in.exr --flatten -o out.exr`"),
    }
}

fn parse_part(
    index: usize,
    attrs: &[Attribute<'_>],
    tiled_flag: bool,
    multipart: bool,
) -> Result<Part, IoError> {
    let find = |name: &str, ty: &str, len: Option<usize>| -> Result<Option<&[u8]>, IoError> {
        let Some(a) = attrs.iter().find(|a| a.name == name) else {
            return Ok(None);
        };
        if a.ty != ty || len.is_some_and(|n| a.value.len() != n) {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!(
                    "attribute {name:?} in header {index} has type {:?} and {} bytes; expected \
                     type {ty:?}{}",
                    a.ty,
                    a.value.len(),
                    len.map(|n| format!(" and {n} bytes")).unwrap_or_default()
                ),
            });
        }
        Ok(Some(a.value))
    };
    let require = |name: &str, ty: &str, len: Option<usize>| {
        find(name, ty, len)?.ok_or_else(|| IoError::InvalidHeader {
            format: FORMAT,
            message: format!("header {index} has no {name:?} attribute (type {ty:?})"),
        })
    };

    let tiled = match find("type", "string", None)? {
        Some(t) => match t {
            b"scanlineimage" => false,
            b"tiledimage" => true,
            b"deepscanline" | b"deeptile" => return Err(deep_error(index)),
            other => {
                return Err(IoError::Unsupported {
                    format: FORMAT,
                    what: format!(
                        "part type {:?} (part {index})",
                        String::from_utf8_lossy(other)
                    ),
                })
            }
        },
        None if multipart => {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!("multi-part header {index} has no \"type\" attribute"),
            })
        }
        None => tiled_flag,
    };

    let code = require("compression", "compression", Some(1))?[0];
    let compression = Compression::from_code(code).ok_or_else(|| IoError::Unsupported {
        format: FORMAT,
        what: format!(
            "{} compression (code {code}, part {index}; the exr crate has no decoder for it; \
             {CONVERT_HINT})",
            compression_name(code)
        ),
    })?;

    let parse_window = |name: &str| -> Result<Window, IoError> {
        let v = require(name, "box2i", Some(16))?;
        let w = Window {
            min: (le_i32(&v[0..]), le_i32(&v[4..])),
            max: (le_i32(&v[8..]), le_i32(&v[12..])),
        };
        if w.max.0 < w.min.0 || w.max.1 < w.min.1 {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!(
                    "{name} of header {index} is empty: min {:?}, max {:?} (inclusive bounds)",
                    w.min, w.max
                ),
            });
        }
        let (ww, wh) = w.size();
        check_pixels(FORMAT, ww, wh)?;
        Ok(w)
    };
    let data_window = parse_window("dataWindow")?;
    parse_window("displayWindow")?;

    // chlist: { name\0, i32 pixel type, u8 pLinear, 3 reserved, i32 xSampling, i32 ySampling }* \0
    let list = require("channels", "chlist", None)?;
    let mut cr = Reader {
        bytes: list,
        pos: 0,
    };
    let mut channels = Vec::new();
    loop {
        let name = cr.name(255, &format!("channel name in header {index}"))?;
        if name.is_empty() {
            break;
        }
        let v = cr.take(16, || format!("channel {name:?} in header {index}"))?;
        let bytes = match le_i32(&v[0..]) {
            0 | 2 => 4,
            1 => 2,
            t => return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!(
                    "channel {name:?} has pixel type {t}; expected 0 (UINT), 1 (HALF) or 2 (FLOAT)"
                ),
            }),
        };
        let (xs, ys) = (le_i32(&v[8..]), le_i32(&v[12..]));
        if xs < 1 || ys < 1 {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!("channel {name:?} has sampling {xs} x {ys}; expected >= 1"),
            });
        }
        channels.push(ChannelInfo {
            bytes,
            sampling: (xs as u64, ys as u64),
        });
    }

    let storage = if tiled {
        let v = require("tiles", "tiledesc", Some(9))?;
        let (tw, th) = (
            u32::from_le_bytes([v[0], v[1], v[2], v[3]]),
            u32::from_le_bytes([v[4], v[5], v[6], v[7]]),
        );
        let (level_mode, round_up) = (v[8] & 0xf, v[8] >> 4 == 1);
        if tw == 0 || th == 0 || level_mode > 2 || v[8] >> 4 > 1 {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!(
                    "tiles of header {index}: size {tw} x {th}, mode byte {:#04x}; expected \
                     non-zero sizes, level mode 0..=2 and rounding 0..=1",
                    v[8]
                ),
            });
        }
        Storage::Tiled {
            tile: (tw as u64, th as u64),
            level_mode,
            round_up,
        }
    } else {
        Storage::Scanline
    };

    let chunk_count = match find("chunkCount", "int", Some(4))? {
        Some(v) => Some(
            u64::try_from(le_i32(v)).map_err(|_| IoError::InvalidHeader {
                format: FORMAT,
                message: format!("chunkCount of header {index} is negative"),
            })?,
        ),
        None if multipart => {
            return Err(IoError::InvalidHeader {
                format: FORMAT,
                message: format!("multi-part header {index} has no \"chunkCount\" attribute"),
            })
        }
        None => None,
    };

    Ok(Part {
        index,
        compression,
        data_window,
        channels,
        storage,
        chunk_count,
    })
}

// ---------------------------------------------------------------------------------------
// From the exr crate's image to ours.

type ExrImage = x::Image<x::Layers<x::AnyChannels<x::FlatSamples>>>;

fn from_exr_error(e: x::Error) -> IoError {
    match e {
        x::Error::NotSupported(m) => IoError::Unsupported {
            format: FORMAT,
            what: format!("{m} (reported by the exr crate)"),
        },
        x::Error::Invalid(m) => IoError::Corrupt {
            format: FORMAT,
            location: "pixel data".to_string(),
            message: m.into_owned(),
        },
        x::Error::Io(e) => IoError::Corrupt {
            format: FORMAT,
            location: "pixel data".to_string(),
            message: e.to_string(),
        },
        x::Error::Aborted => IoError::Corrupt {
            format: FORMAT,
            location: "pixel data".to_string(),
            message: "decoding aborted".to_string(),
        },
    }
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

/// One channel group: the channels of one part sharing a name prefix.
struct Group<'a> {
    part: usize,
    prefix: &'a str,
    /// Channel indices of R, G, B, A, Y within the part.
    rgbay: [Option<usize>; 5],
}

/// Choose the channel group to read (see [the conventions](self#conventions)).
fn choose_group(layers: &[x::Layer<x::AnyChannels<x::FlatSamples>>]) -> Option<Group<'_>> {
    let mut groups: Vec<Group<'_>> = Vec::new();
    for (part, layer) in layers.iter().enumerate() {
        for (ci, ch) in layer.channel_data.list.iter().enumerate() {
            let name = ch.name.as_slice();
            // Text is a byte string; non-UTF-8 names cannot be R, G, B, A or Y anyway.
            let Ok(name) = std::str::from_utf8(name_bytes(name)) else {
                continue;
            };
            let (prefix, suffix) = match name.rfind('.') {
                Some(i) => (&name[..i], &name[i + 1..]),
                None => ("", name),
            };
            let slot = match suffix {
                "R" => 0,
                "G" => 1,
                "B" => 2,
                "A" => 3,
                "Y" => 4,
                _ => continue,
            };
            let g = match groups
                .iter_mut()
                .position(|g| g.part == part && g.prefix == prefix)
            {
                Some(i) => &mut groups[i],
                None => {
                    groups.push(Group {
                        part,
                        prefix,
                        rgbay: [None; 5],
                    });
                    groups.last_mut()?
                }
            };
            g.rgbay[slot] = Some(ci);
        }
    }
    let is_rgb = |g: &&Group<'_>| g.rgbay[..3].iter().all(Option::is_some);
    let pick = |pred: &dyn Fn(&Group<'_>) -> bool| groups.iter().position(pred);
    let i = pick(&|g| is_rgb(&g) && g.prefix.is_empty())
        .or_else(|| pick(&|g| is_rgb(&g) && g.prefix.ends_with("Combined")))
        .or_else(|| pick(&|g| is_rgb(&g)))
        .or_else(|| pick(&|g| g.rgbay[4].is_some() && g.prefix.is_empty()))
        .or_else(|| pick(&|g| g.rgbay[4].is_some()))?;
    Some(groups.swap_remove(i))
}

fn name_bytes(s: &x::attribute::TextSlice) -> &[u8] {
    s
}

fn samples_f32(s: &x::FlatSamples) -> Vec<f32> {
    match s {
        x::FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
        x::FlatSamples::F32(v) => v.clone(),
        x::FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
    }
}

fn flat_len(s: &x::FlatSamples) -> usize {
    match s {
        x::FlatSamples::F16(v) => v.len(),
        x::FlatSamples::F32(v) => v.len(),
        x::FlatSamples::U32(v) => v.len(),
    }
}

fn to_image(image: &ExrImage, parts: &[Part]) -> Result<Image, IoError> {
    let layers = &image.layer_data;
    let Some(group) = choose_group(layers) else {
        let names: Vec<String> = layers
            .iter()
            .flat_map(|l| {
                l.channel_data
                    .list
                    .iter()
                    .map(|c| format!("{:?}", c.name.to_string()))
            })
            .collect();
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: format!(
                "a file with no R, G, B or Y channels (found {}); expected R, G, B (+A) or Y (+A), \
                 optionally behind a layer prefix such as \"diffuse.\"",
                if names.is_empty() { "none".to_string() } else { names.join(", ") }
            ),
        });
    };
    let layer = &layers[group.part];
    let list = &layer.channel_data.list;
    let grey = group.rgbay[0].is_none();
    let sources: Vec<usize> = if grey {
        let y = group.rgbay[4].unwrap_or_default();
        [Some(y), Some(y), Some(y), group.rgbay[3]]
            .into_iter()
            .flatten()
            .collect()
    } else {
        group.rgbay[..4].iter().flatten().copied().collect()
    };
    if grey {
        let dot = if group.prefix.is_empty() { "" } else { "." };
        let (ry, by) = (
            format!("{}{dot}RY", group.prefix),
            format!("{}{dot}BY", group.prefix),
        );
        let chroma = list.iter().any(|c| {
            let n = c.name.to_string();
            n == ry || n == by
        });
        if chroma {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: format!(
                    "luminance/chroma (Y, RY, BY) images (part {}); {CONVERT_HINT}",
                    group.part
                ),
            });
        }
    }
    for &ci in &sources {
        let s = list[ci].sampling;
        if s.0 != 1 || s.1 != 1 {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: format!(
                    "subsampled channel {:?} ({} x {}) in part {}",
                    list[ci].name.to_string(),
                    s.0,
                    s.1,
                    group.part
                ),
            });
        }
    }

    let nc = sources.len();
    let (dw, dh) = (layer.size.0, layer.size.1);
    let data_min = layer.attributes.layer_position;
    // The header was checked by parse_headers; the exr crate must agree with it.
    let ours = parts.get(group.part).map(|p| p.data_window);
    let agrees = ours
        .is_some_and(|w| w.min == (data_min.0, data_min.1) && w.size() == (dw as u64, dh as u64));
    let planes: Vec<Vec<f32>> = sources
        .iter()
        .map(|&ci| samples_f32(&list[ci].sample_data))
        .collect();
    if !agrees
        || sources
            .iter()
            .any(|&ci| flat_len(&list[ci].sample_data) != dw * dh)
    {
        return Err(IoError::Corrupt {
            format: FORMAT,
            location: format!("part {}", group.part),
            message: format!(
                "the exr crate decoded a {dw} x {dh} data window at {data_min:?}, which disagrees \
                 with the header ({ours:?}) or with its sample counts"
            ),
        });
    }

    let disp = image.attributes.display_window;
    let (w, h) = (disp.size.0, disp.size.1);
    check_pixels(FORMAT, w as u64, h as u64)?;
    let mut out = Image::new(w, h, nc);
    // Overlap of the data window with the display window, in file coordinates.
    let x0 = (data_min.0 as i64).max(disp.position.0 as i64);
    let y0 = (data_min.1 as i64).max(disp.position.1 as i64);
    let x1 = (data_min.0 as i64 + dw as i64).min(disp.position.0 as i64 + w as i64);
    let y1 = (data_min.1 as i64 + dh as i64).min(disp.position.1 as i64 + h as i64);
    for fy in y0..y1 {
        for fx in x0..x1 {
            let src = ((fy - data_min.1 as i64) as usize) * dw + (fx - data_min.0 as i64) as usize;
            let dst = (((fy - disp.position.1 as i64) as usize) * w
                + (fx - disp.position.0 as i64) as usize)
                * nc;
            let px = &mut out.data[dst..dst + nc];
            for (c, plane) in planes.iter().enumerate() {
                px[c] = plane[src];
            }
            if nc == 4 && px[3] > 0.0 {
                let a = px[3];
                for v in &mut px[..3] {
                    *v /= a;
                }
            }
        }
    }
    Ok(out)
}
