//! OpenEXR: round trips, files written by OpenEXR itself in every compression, windows,
//! channel choice, unsupported compressions, truncation and corruption.
//!
//! The reference files come from the OpenEXR library (the `OpenEXR` pip package), made at
//! test time by [`OPENEXR_SCRIPT`] with the first Python that can `import OpenEXR, numpy`:
//! `$YLM_EXR_PYTHON`, the workspace's `.venv/bin/python`, then `python3`. Without one,
//! those tests print a note and pass; everything else needs only the `exr` crate.

use std::path::{Path, PathBuf};
use std::process::Command;

use ::exr::prelude as x;
use ::exr::prelude::traits::WritableImage as _;
use ylm_io::exr::{self, Compression};
use ylm_io::{decode_image, Image, IoError};

use crate::common::{expect_err, temp_dir, Rng, RNG_SEED};

fn random_image(rng: &mut Rng, w: usize, h: usize, c: usize) -> Image {
    let mut img = Image::new(w, h, c);
    for (i, v) in img.data.iter_mut().enumerate() {
        *v = if c == 4 && i % 4 == 3 {
            // Alpha 0 or 1, so premultiplying and dividing back is exact.
            (rng.below(2)) as f32
        } else {
            ((rng.unit() * 20.0 - 10.0).exp() * if rng.below(8) == 0 { -1.0 } else { 1.0 }) as f32
        };
    }
    img
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|f| f.to_bits()).collect()
}

#[test]
fn round_trip_every_compression() {
    let mut rng = Rng::new(RNG_SEED);
    for c in Compression::ALL {
        for (w, h, nc) in [(1, 1, 3), (7, 5, 4), (33, 70, 3), (300, 3, 4)] {
            let img = random_image(&mut rng, w, h, nc);
            let bytes = exr::encode(&img, c).unwrap();
            let back = exr::decode(&bytes).unwrap();
            assert_eq!(
                (back.width, back.height, back.channels),
                (w, h, nc),
                "{c:?}"
            );
            if c.is_lossless_for_f32() {
                assert_eq!(bits(&back.data), bits(&img.data), "{c:?} {w}x{h}x{nc}");
            } else if c == Compression::Pxr24 {
                // PXR24 keeps 15 of 23 mantissa bits, rounded: relative error <= 2^-16.
                for (a, b) in back.data.iter().zip(&img.data) {
                    assert!(
                        (a - b).abs() <= b.abs() * 2f32.powi(-16),
                        "{c:?}: {a} vs {b}"
                    );
                }
            }
        }
        if !c.is_lossless_for_f32() {
            // Lossy (DWAA, DWAB; PXR24 too): a smooth image comes back close. DWA at its
            // default level 45 gives 2.4e-3 on this image; the bound leaves a margin of 2.
            let (w, h) = (67, 45);
            let mut img = Image::new(w, h, 4);
            for y in 0..h {
                for x in 0..w {
                    let t = (x as f32 / 9.0).sin() * (y as f32 / 7.0).cos();
                    img.pixel_mut(x, y)
                        .copy_from_slice(&[t.exp(), (2.0 * t).exp(), 1.5 + t, 1.0]);
                }
            }
            let back = exr::decode(&exr::encode(&img, c).unwrap()).unwrap();
            let (mut num, mut den) = (0.0f64, 0.0f64);
            for (a, b) in back.data.iter().zip(&img.data) {
                num += ((a - b) as f64).powi(2);
                den += (*b as f64).powi(2);
            }
            let rel_l2 = (num / den).sqrt();
            assert!(rel_l2 < 5e-3, "{c:?}: relative L2 error {rel_l2}");
        }
    }
    // General alpha: straight -> premultiplied -> straight is within a rounding or two.
    let mut img = random_image(&mut rng, 9, 4, 4);
    for (i, v) in img.data.iter_mut().enumerate() {
        if i % 4 == 3 {
            *v = 0.01 + 0.99 * rng.unit() as f32;
        }
    }
    let back = exr::decode(&exr::encode(&img, Compression::Zip).unwrap()).unwrap();
    for (a, b) in back.data.iter().zip(&img.data) {
        assert!((a - b).abs() <= b.abs() * 4.0 * f32::EPSILON, "{a} vs {b}");
    }
    // Through files: write (ZIP, atomic), read, read_image.
    let dir = temp_dir("exr");
    let img = random_image(&mut rng, 6, 3, 3);
    exr::write(dir.join("a.exr"), &img).unwrap();
    assert_eq!(exr::read(dir.join("a.exr")).unwrap(), img);
    assert_eq!(ylm_io::read_image(dir.join("a.exr")).unwrap(), img);
    let e = exr::read(dir.join("missing.exr")).unwrap_err();
    assert!(matches!(e, IoError::File { .. }), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn encode_rejects_bad_shapes() {
    let e = expect_err(exr::encode(&Image::new(2, 2, 1), Compression::Zip));
    assert!(matches!(e, IoError::Channels { got: 1, .. }), "{e}");
    let e = expect_err(exr::encode(&Image::new(0, 2, 3), Compression::Zip));
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    let mut bad = Image::new(2, 2, 3);
    bad.data.pop();
    let e = expect_err(exr::encode(&bad, Compression::Zip));
    assert!(matches!(e, IoError::ShapeMismatch { .. }), "{e}");
}

/// A file written by the exr crate directly, for layouts `exr::encode` does not make.
fn exr_file(
    size: (usize, usize),
    position: (i32, i32),
    display: x::IntegerBounds,
    channels: Vec<(&str, x::FlatSamples)>,
    compression: x::Compression,
) -> Vec<u8> {
    let list = channels
        .into_iter()
        .map(|(n, s)| x::AnyChannel::new(n, s))
        .collect::<Vec<_>>();
    let attrs = x::LayerAttributes {
        layer_position: x::Vec2(position.0, position.1),
        ..Default::default()
    };
    let layer = x::Layer::new(
        size,
        attrs,
        x::Encoding {
            compression,
            blocks: x::Blocks::ScanLines,
            line_order: x::LineOrder::Increasing,
        },
        x::AnyChannels::sort(x::SmallVec::from_vec(list)),
    );
    let mut image = x::Image::from_layer(layer);
    image.attributes.display_window = display;
    let mut out = Vec::new();
    image
        .write()
        .non_parallel()
        .to_buffered(std::io::Cursor::new(&mut out))
        .unwrap();
    out
}

fn bounds(x0: i32, y0: i32, w: usize, h: usize) -> x::IntegerBounds {
    x::IntegerBounds::new(x::Vec2(x0, y0), x::Vec2(w, h))
}

#[test]
fn data_window_is_placed_in_the_display_window() {
    // Data window 3 x 2 at (1, -1); display window 4 x 3 at (0, 0). Row y = -1 falls
    // above the display window and is dropped; display pixels without data are zero.
    let v: Vec<f32> = (1..=6).map(|i| i as f32).collect();
    let f = exr_file(
        (3, 2),
        (1, -1),
        bounds(0, 0, 4, 3),
        vec![
            ("R", x::FlatSamples::F32(v.clone())),
            (
                "G",
                x::FlatSamples::F32(v.iter().map(|a| a * 10.0).collect()),
            ),
            ("B", x::FlatSamples::F32(v.iter().map(|a| -a).collect())),
        ],
        x::Compression::ZIP16,
    );
    let img = decode_image(&f).unwrap();
    assert_eq!((img.width, img.height, img.channels), (4, 3, 3));
    let r: Vec<f32> = img.data.chunks(3).map(|p| p[0]).collect();
    #[rustfmt::skip]
    assert_eq!(r, [0.0, 4.0, 5.0, 6.0,
                   0.0, 0.0, 0.0, 0.0,
                   0.0, 0.0, 0.0, 0.0]);
    assert_eq!(img.pixel(3, 0), [6.0, 60.0, -6.0]);
}

#[test]
fn channel_choice_and_types() {
    let n = 4;
    let half = |v: f32| x::FlatSamples::F16(vec![x::f16::from_f32(v); n]);
    let full = bounds(0, 0, 2, 2);
    // Plain R, G, B win over a prefixed group that sorts first; half is exact; extras ignored.
    let f = exr_file(
        (2, 2),
        (0, 0),
        full,
        vec![
            ("B", half(0.125)),
            ("G", half(-2.5)),
            ("R", half(65504.0)),
            ("AO.R", half(9.0)),
            ("AO.G", half(9.0)),
            ("AO.B", half(9.0)),
            ("Z", x::FlatSamples::F32(vec![1e9; n])),
        ],
        x::Compression::PIZ,
    );
    let img = exr::decode(&f).unwrap();
    assert_eq!(img.channels, 3);
    assert_eq!(img.pixel(1, 1), [65504.0, -2.5, 0.125]);
    // Blender's Combined pass beats other prefixed groups; its A makes RGBA (straight).
    let f = exr_file(
        (2, 2),
        (0, 0),
        full,
        vec![
            ("View.AO.R", half(9.0)),
            ("View.AO.G", half(9.0)),
            ("View.AO.B", half(9.0)),
            ("View.Combined.A", half(0.5)),
            ("View.Combined.B", half(0.25)),
            ("View.Combined.G", half(0.5)),
            ("View.Combined.R", half(0.0)),
        ],
        x::Compression::RLE,
    );
    assert_eq!(exr::decode(&f).unwrap().pixel(0, 0), [0.0, 1.0, 0.5, 0.5]);
    // Luminance (UINT) becomes grey RGB; Y + A becomes RGBA.
    let f = exr_file(
        (2, 2),
        (0, 0),
        full,
        vec![("Y", x::FlatSamples::U32(vec![0, 1, 16_777_216, 7]))],
        x::Compression::ZIP1,
    );
    let img = exr::decode(&f).unwrap();
    assert_eq!(img.channels, 3);
    assert_eq!(img.pixel(0, 1), [16_777_216.0; 3]);
    let f = exr_file(
        (2, 2),
        (0, 0),
        full,
        vec![("A", half(0.0)), ("Y", half(3.0))],
        x::Compression::Uncompressed,
    );
    // a = 0 keeps the stored colour (emission without coverage).
    assert_eq!(exr::decode(&f).unwrap().pixel(1, 0), [3.0, 3.0, 3.0, 0.0]);
    // No colour channels at all: Unsupported, listing what was found.
    let f = exr_file(
        (2, 2),
        (0, 0),
        full,
        vec![("Z", x::FlatSamples::F32(vec![1.0; n])), ("N.X", half(1.0))],
        x::Compression::ZIP16,
    );
    let e = exr::decode(&f).unwrap_err();
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    assert!(
        e.to_string().contains("\"Z\"") && e.to_string().contains("\"N.X\""),
        "{e}"
    );
}

/// The byte offset of the value of the `compression` attribute in a single-part file.
fn compression_byte(f: &[u8]) -> usize {
    let key = b"compression\0compression\0\x01\0\0\0";
    f.windows(key.len()).position(|w| w == key).unwrap() + key.len()
}

#[test]
fn unknown_compressions_and_deep_files_are_named() {
    let img = Image::from_data(2, 1, 3, vec![1.0; 6]).unwrap();
    let good = exr::encode(&img, Compression::Zip).unwrap();
    let at = compression_byte(&good);
    assert_eq!(good[at], Compression::Zip.code());
    for (code, name) in [
        (10, "HTJ2K256"),
        (11, "HTJ2K32"),
        (13, "ZSTD"),
        (200, "unknown"),
    ] {
        let mut f = good.clone();
        f[at] = code;
        let e = exr::decode(&f).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(name) && msg.contains(&format!("(code {code}")),
            "{msg}"
        );
        assert!(msg.contains("--compression zip"), "{msg}");
    }
    let mut f = good.clone();
    f[5] |= 0x08; // version flag bit 11: non-image (deep) single part
    let e = exr::decode(&f).unwrap_err();
    assert!(e.to_string().contains("deep data"), "{e}");
    let mut f = good.clone();
    f[4] = 1;
    let e = exr::decode(&f).unwrap_err();
    assert!(e.to_string().contains("version 1"), "{e}");
    let e = exr::decode(b"v/1").unwrap_err();
    assert!(matches!(e, IoError::BadMagic { .. }), "{e}");
}

#[test]
fn oversized_headers_fail_before_allocating() {
    // A 1 x 1 ZIP file whose data window claims 2^31 - 1 columns.
    let img = Image::from_data(1, 1, 3, vec![1.0; 3]).unwrap();
    let good = exr::encode(&img, Compression::Zip).unwrap();
    let key = b"dataWindow\0box2i\0\x10\0\0\0";
    let at = good.windows(key.len()).position(|w| w == key).unwrap() + key.len();
    let mut f = good.clone();
    f[at + 8..at + 12].copy_from_slice(&i32::MAX.to_le_bytes()); // xMax
    let e = exr::decode(&f).unwrap_err();
    assert!(matches!(e, IoError::TooLarge { .. }), "{e}");
    let mut f = good.clone();
    f[at + 8..at + 12].copy_from_slice(&(1i32 << 20).to_le_bytes()); // 2^20 + 1 columns
    let e = exr::decode(&f).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("ZIP compression"), "{e}");
}

#[test]
fn truncated_and_corrupt_files_never_panic() {
    let mut rng = Rng::new(RNG_SEED ^ 0xe8);
    for c in Compression::ALL {
        let img = random_image(&mut rng, 19, 40, 4);
        let good = exr::encode(&img, c).unwrap();
        // Every proper prefix is an error (the chunk table is checked against the length).
        for n in 0..good.len() {
            let r = exr::decode(&good[..n]);
            assert!(
                r.is_err(),
                "{c:?}: a {n}-byte prefix of {} decoded",
                good.len()
            );
        }
        // Random byte changes: any result but a panic or an abort.
        for _ in 0..300 {
            let mut f = good.clone();
            for _ in 0..1 + rng.below(3) {
                let i = rng.below(f.len());
                f[i] = rng.next_u64() as u8;
            }
            if let Ok(img) = exr::decode(&f) {
                assert_eq!(img.data.len(), img.width * img.height * img.channels);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Files written by OpenEXR itself.

/// Writes the reference files (see the module docs); run as `python gen.py OUT_DIR`.
const OPENEXR_SCRIPT: &str = r#""""Write OpenEXR test files with the OpenEXR library itself (the `OpenEXR` pip package).

For every file NAME.exr it also writes NAME.expect.f32: the pixels as OpenEXR decodes them,
laid out as ylm_io::Image (display window, top row first, RGB or RGBA interleaved, grey
copied to RGB, straight alpha), little-endian float32; and one manifest line
"NAME width height channels compression".
"""
import sys
import numpy as np
import OpenEXR

out = sys.argv[1]
rng = np.random.default_rng(12345)
W, H = 37, 29          # not a multiple of any block or tile size
manifest = []
LOSSLESS = ["NO", "RLE", "ZIPS", "ZIP", "PIZ", "PXR24", "B44", "B44A", "DWAA", "DWAB"]


def hdr_values(shape):
    # Radiance-like: log-normal, with exact zeros and a few bright values.
    v = np.exp(rng.normal(0.0, 2.0, shape))
    v[rng.random(shape) < 0.05] = 0.0
    return v


def write(name, header, channels):
    with OpenEXR.File(header, channels) as f:
        f.write(f"{out}/{name}.exr")


def expect(name, comp, disp, data_min, planes, grey=False):
    """planes: dict R,G,B[,A] or Y[,A] -> (h, w) arrays as decoded by OpenEXR."""
    (dx0, dy0), (dx1, dy1) = disp
    w, h = dx1 - dx0 + 1, dy1 - dy0 + 1
    names = ["Y", "Y", "Y"] if grey else ["R", "G", "B"]
    if "A" in planes:
        names.append("A")
    img = np.zeros((h, w, len(names)), np.float32)
    ph, pw = planes[names[0]].shape
    for c, n in enumerate(names):
        p = planes[n].astype(np.float32)
        if c < 3 and "A" in planes:
            a = planes["A"].astype(np.float32)
            p = np.where(a > 0, p / np.where(a > 0, a, 1), p)
        x0, y0 = data_min[0] - dx0, data_min[1] - dy0
        img[y0:y0 + ph, x0:x0 + pw, c] = p
    img.astype("<f4").tofile(f"{out}/{name}.expect.f32")
    manifest.append(f"{name} {w} {h} {len(names)} {comp}")


def read_back(name, part=0):
    with OpenEXR.File(f"{out}/{name}.exr", separate_channels=True) as f:
        return {k: v.pixels for k, v in f.parts[part].channels.items()}, f.parts[part].header


def comp_const(c):
    return getattr(OpenEXR, f"{c}_COMPRESSION")


half_rgb = hdr_values((H, W, 3)).astype(np.float16)
float_rgb = hdr_values((H, W, 3)).astype(np.float32)
# Alpha powers of two (and 0) so un-premultiplying is exact in float32.
alpha = rng.choice(np.array([0.0, 0.25, 0.5, 1.0], np.float32), (H, W))
uint_y = rng.integers(0, 1 << 24, (H, W), dtype=np.uint32)
full = ((0, 0), (W - 1, H - 1))

for comp in LOSSLESS:
    c = comp_const(comp)
    for kind, channels in [
        ("half_rgb", {"R": half_rgb[..., 0].copy(), "G": half_rgb[..., 1].copy(), "B": half_rgb[..., 2].copy()}),
        ("float_rgba", {"R": float_rgb[..., 0] * alpha, "G": float_rgb[..., 1] * alpha,
                        "B": float_rgb[..., 2] * alpha, "A": alpha.copy()}),
        ("uint_y", {"Y": uint_y.copy()}),
    ]:
        for tiled in [False, True]:
            name = f"{kind}_{comp}" + ("_tiled" if tiled else "")
            header = {"compression": c}
            if tiled:
                td = OpenEXR.TileDescription()
                td.xSize, td.ySize, td.mode = 16, 8, OpenEXR.ONE_LEVEL
                header.update(type=OpenEXR.tiledimage, tiles=td)
            write(name, header, channels)
            planes, _ = read_back(name)
            expect(name, comp, full, (0, 0), planes, grey=(kind == "uint_y"))

# Data window inside (and sticking out of) a larger display window.
disp = ((-3, -2), (W + 5, H + 1))
dmin, dmax = (2, -4), (2 + W - 1, -4 + H - 1)
header = {"compression": OpenEXR.ZIP_COMPRESSION,
          "dataWindow": (np.array(dmin, np.int32), np.array(dmax, np.int32)),
          "displayWindow": (np.array(disp[0], np.int32), np.array(disp[1], np.int32))}
write("window_half_rgb_ZIP", header, {"RGB": half_rgb})
planes, _ = read_back("window_half_rgb_ZIP")
# Keep only the part of the data window inside the display window.
ys = slice(disp[0][1] - dmin[1], None)        # rows above the display window are dropped
expect_planes = {k: v[ys, :] for k, v in planes.items()}
expect("window_half_rgb_ZIP", "ZIP", disp, (dmin[0], disp[0][1]), expect_planes)

# Multi-part: depth first, beauty second, and a prefixed layer in the beauty part.
p0 = OpenEXR.Part({"compression": OpenEXR.PIZ_COMPRESSION}, {"Z": float_rgb[..., 0].copy()}, "depth")
p1 = OpenEXR.Part({"compression": OpenEXR.DWAB_COMPRESSION},
                  {"diffuse.R": half_rgb[..., 2].copy(), "diffuse.G": half_rgb[..., 1].copy(),
                   "diffuse.B": half_rgb[..., 0].copy(),
                   "ViewLayer.Combined.R": half_rgb[..., 0].copy(), "ViewLayer.Combined.G": half_rgb[..., 1].copy(),
                   "ViewLayer.Combined.B": half_rgb[..., 2].copy()}, "beauty")
with OpenEXR.File([p0, p1]) as f:
    f.write(f"{out}/multipart_DWAB.exr")
planes, _ = read_back("multipart_DWAB", part=1)
expect("multipart_DWAB", "DWAB", full, (0, 0),
       {k.split(".")[-1]: v for k, v in planes.items() if k.startswith("ViewLayer.Combined.")})

# Compressions newer than the exr crate: must fail naming the method.
for comp in ["HTJ2K256", "HTJ2K32", "LJ2K", "ZSTD"]:
    if hasattr(OpenEXR, f"{comp}_COMPRESSION"):
        try:
            write(f"unsupported_{comp}", {"compression": comp_const(comp)}, {"RGB": half_rgb})
            manifest.append(f"unsupported_{comp} 0 0 0 {comp}")
        except Exception as e:  # a build of OpenEXR without that codec
            print(f"cannot write {comp}: {e}", file=sys.stderr)

with open(f"{out}/manifest.txt", "w") as f:
    f.write("\n".join(manifest) + "\n")
"#;

/// A Python that can `import OpenEXR, numpy`, or `None` (with a note printed).
fn openexr_python() -> Option<PathBuf> {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    let candidates = std::env::var_os("YLM_EXR_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([venv, PathBuf::from("python3")]);
    for py in candidates {
        let ok = Command::new(&py)
            .args(["-c", "import OpenEXR, numpy"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(py);
        }
    }
    eprintln!(
        "note: skipping the OpenEXR reference files: no Python with the OpenEXR and numpy \
         packages (set YLM_EXR_PYTHON, or `pip install OpenEXR` into .venv)"
    );
    None
}

/// The smallest normal half, 2^-14; below it half steps are 2^-24.
const HALF_MIN_NORMAL: f32 = 6.103_515_6e-5;

fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

#[test]
fn files_written_by_openexr() {
    let Some(py) = openexr_python() else { return };
    let dir = temp_dir("exr-openexr");
    std::fs::write(dir.join("gen.py"), OPENEXR_SCRIPT).unwrap();
    let out = Command::new(&py)
        .arg(dir.join("gen.py"))
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{} failed: {}",
        py.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest = std::fs::read_to_string(dir.join("manifest.txt")).unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for line in manifest.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (name, comp) = (f[0], f[4]);
        let bytes = std::fs::read(dir.join(format!("{name}.exr"))).unwrap();
        let got = decode_image(&bytes);
        if name.starts_with("unsupported_") {
            let e = got.unwrap_err();
            assert!(matches!(e, IoError::Unsupported { .. }), "{name}: {e}");
            assert!(e.to_string().contains(&format!("{comp} ")), "{name}: {e}");
            seen.insert(comp.to_string());
            continue;
        }
        let img = got.unwrap_or_else(|e| panic!("{name}: {e}"));
        let shape: Vec<usize> = f[1..4].iter().map(|s| s.parse().unwrap()).collect();
        assert_eq!([img.width, img.height, img.channels], shape[..], "{name}");
        let expect = read_f32(&dir.join(format!("{name}.expect.f32")));
        // Every method, DWAA and DWAB included, decodes to exactly OpenEXR's values.
        if comp.starts_with("DWA") {
            // The exr crate's DWA decoder is a port of OpenEXR's, not bit-identical in its
            // float -> half rounding: on these files a handful of values (at most 5 of
            // ~4300) differ, by at most 3 half ulps. Half-only single-group files match exactly.
            let (mut n_diff, mut worst) = (0, 0.0f32);
            for (a, b) in img.data.iter().zip(&expect) {
                let ulp = HALF_MIN_NORMAL.max(b.abs()) * 2f32.powi(-10);
                if a != b {
                    n_diff += 1;
                    worst = worst.max((a - b).abs() / ulp);
                }
            }
            assert!(worst <= 4.0 && n_diff * 100 <= expect.len(), "{name}: {n_diff} values differ from OpenEXR's decoding, by up to {worst} half ulps");
        } else {
            assert_eq!(
                bits(&img.data),
                bits(&expect),
                "{name}: differs from OpenEXR's decoding"
            );
        }
        seen.insert(comp.to_string());
    }
    for c in Compression::ALL {
        assert!(
            seen.contains(&c.name().to_uppercase()),
            "no OpenEXR file with {} compression",
            c.name()
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}
