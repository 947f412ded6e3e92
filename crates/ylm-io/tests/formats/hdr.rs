//! Radiance HDR: conversions, hand-made files in each encoding, round trips, errors.

use ylm_io::hdr::{self, rgb_to_rgbe, rgbe_to_rgb};
use ylm_io::{decode_image, Image, IoError};

use crate::common::{expect_err, temp_dir, Rng, RNG_SEED};

/// Half a mantissa unit of the largest channel: the writer rounds to nearest, so a
/// round trip is off by at most 2^-9 of the exponent scale, i.e. 2^-8 of a value >= 2^(k-1).
const RGBE_RTOL: f32 = 1.0 / 256.0;

/// A header for `res` (e.g. "-Y 2 +X 3") with optional extra header lines.
fn header(extra: &str, res: &str) -> Vec<u8> {
    format!("#?RADIANCE\n# made by hand\n{extra}FORMAT=32-bit_rle_rgbe\n\n{res}\n").into_bytes()
}

fn random_image(rng: &mut Rng, w: usize, h: usize) -> Image {
    let mut img = Image::new(w, h, 3);
    for v in img.data.iter_mut() {
        // Log-uniform over 1e-6 .. 1e6, with some exact zeros.
        *v = if rng.below(10) == 0 {
            0.0
        } else {
            10f64.powf(rng.unit() * 12.0 - 6.0) as f32
        };
    }
    img
}

fn assert_rgbe_close(got: &Image, want: &Image) {
    assert_eq!(
        (got.width, got.height, got.channels),
        (want.width, want.height, 3)
    );
    for (i, (g, w)) in got.data.chunks(3).zip(want.data.chunks(3)).enumerate() {
        let scale = w.iter().cloned().fold(0.0f32, f32::max);
        for c in 0..3 {
            let err = (g[c] - w[c]).abs();
            assert!(
                err <= RGBE_RTOL * scale,
                "pixel {i} channel {c}: got {}, want {} (max {scale})",
                g[c],
                w[c]
            );
        }
    }
}

#[test]
fn rgbe_conversion_exact_values() {
    assert_eq!(rgbe_to_rgb([128, 64, 32, 129]), [1.0, 0.5, 0.25]);
    assert_eq!(rgbe_to_rgb([255, 1, 0, 136]), [255.0, 1.0, 0.0]);
    assert_eq!(
        rgbe_to_rgb([200, 100, 50, 0]),
        [0.0; 3],
        "e = 0 is black whatever the mantissas"
    );
    // No +0.5 (stb_image / image crate convention): m = 128, e = 128 gives exactly 0.5.
    assert_eq!(rgbe_to_rgb([128, 0, 0, 128]), [0.5, 0.0, 0.0]);
    // Smallest exponent: exact subnormal f32.
    assert_eq!(rgbe_to_rgb([1, 0, 0, 1])[0], 2f32.powi(-135));
    assert_eq!(rgb_to_rgbe([1.0, 0.5, 0.25]), [128, 64, 32, 129]);
    assert_eq!(rgb_to_rgbe([0.0, 0.0, 0.0]), [0; 4]);
    assert_eq!(
        rgb_to_rgbe([-1.0, f32::NAN, 0.0]),
        [0; 4],
        "negative and NaN store as 0"
    );
    assert_eq!(
        rgb_to_rgbe([1e-39, 0.0, 0.0]),
        [0; 4],
        "below 2^-128 is black"
    );
    // Rounding up past 255 bumps the exponent: 0.999 -> 1.0.
    assert_eq!(rgb_to_rgbe([0.999, 0.0, 0.0]), [128, 0, 0, 129]);
    // Round to nearest, not truncate: 1.5 * 2^-8 above 1.0 at e = 129 is mantissa 128.75 -> 129.
    assert_eq!(
        rgb_to_rgbe([1.0 + 0.75 / 128.0, 0.0, 0.0]),
        [129, 0, 0, 129]
    );
    assert_eq!(
        rgb_to_rgbe([f32::MAX, f32::INFINITY, 1.0]),
        [255, 255, 0, 255],
        "clamped to the largest RGBE"
    );
    assert_eq!(rgbe_to_rgb([255, 0, 0, 255])[0], 255.0 * 2f32.powi(119));
}

#[test]
fn rgbe_every_encoding_decodes_back_to_itself() {
    // Every normalised RGBE value with e in a spread of exponents is a fixed point.
    for e in [1u8, 2, 100, 128, 136, 200, 255] {
        for m in 128..=255u8 {
            let p = [m, m / 2, 255 - m, e];
            assert_eq!(rgb_to_rgbe(rgbe_to_rgb(p)), p, "pixel {p:?}");
        }
    }
}

#[test]
fn flat_file_known_values() {
    let mut f = header("", "-Y 2 +X 2");
    f.extend_from_slice(&[
        128, 64, 32, 129, 0, 0, 0, 0, 255, 255, 255, 136, 3, 5, 7, 137,
    ]);
    let img = hdr::decode(&f).unwrap();
    assert_eq!((img.width, img.height, img.channels), (2, 2, 3));
    assert_eq!(
        img.data,
        [1.0, 0.5, 0.25, 0.0, 0.0, 0.0, 255.0, 255.0, 255.0, 6.0, 10.0, 14.0]
    );
    assert_eq!(img.pixel(1, 1), [6.0, 10.0, 14.0]);
}

#[test]
fn old_style_runs() {
    // Width 5: pixel A, run of 3 (repeat A), pixel B.
    let mut f = header("", "-Y 1 +X 5");
    f.extend_from_slice(&[10, 20, 30, 136, 1, 1, 1, 3, 40, 50, 60, 136]);
    let img = hdr::decode(&f).unwrap();
    let a = [10.0, 20.0, 30.0];
    assert_eq!(img.data, [a, a, a, a, [40.0, 50.0, 60.0]].concat());
    // Consecutive runs shift: 43 + (1 << 8) = 299 repeats, 300 pixels in all. Width 300
    // is in the RLE range, but a scanline not starting with 2 2 is read as flat.
    let mut f = header("", "-Y 2 +X 300");
    f.extend_from_slice(&[10, 20, 30, 136, 1, 1, 1, 43, 1, 1, 1, 1]);
    f.extend_from_slice(&[9, 9, 9, 136, 1, 1, 1, 43, 1, 1, 1, 1]);
    let img = hdr::decode(&f).unwrap();
    assert!(img.data[..900].chunks(3).all(|p| p == a));
    assert!(img.data[900..].chunks(3).all(|p| p == [9.0; 3]));
}

#[test]
fn new_style_rle_known_values() {
    let mut f = header("", "-Y 1 +X 8");
    f.extend_from_slice(&[2, 2, 0, 8]);
    f.extend_from_slice(&[128 + 8, 128]); // R: run of 8 x 128
    f.extend_from_slice(&[8, 0, 1, 2, 3, 4, 5, 6, 7]); // G: literal 0..8
    f.extend_from_slice(&[128 + 4, 0, 4, 9, 9, 9, 9]); // B: run of 4 zeros, literal 4 nines
    f.extend_from_slice(&[128 + 8, 136]); // E: run of 8 x 136
    let img = hdr::decode(&f).unwrap();
    for x in 0..8 {
        let b = if x < 4 { 0.0 } else { 9.0 };
        assert_eq!(img.pixel(x, 0), [128.0, x as f32, b], "pixel {x}");
    }
    // A scanline in the RLE width range that starts with 2 but not 2 2 is flat.
    let mut f = header("", "-Y 1 +X 8");
    for x in 0..8u8 {
        f.extend_from_slice(&[2, 3 + x, 0, 136]);
    }
    let img = hdr::decode(&f).unwrap();
    assert_eq!(img.pixel(7, 0), [2.0, 10.0, 0.0]);
}

#[test]
fn orientations() {
    // Scanline i, pixel j holds red value 10 + 3 i + j (file order).
    let file = |res: &str, n_scan: u8, len: u8| {
        let mut f = header("", res);
        for i in 0..n_scan {
            for j in 0..len {
                f.extend_from_slice(&[10 + i * len + j, 0, 0, 136]);
            }
        }
        hdr::decode(&f).unwrap()
    };
    let red = |img: &Image| -> Vec<Vec<f32>> {
        (0..img.height)
            .map(|y| (0..img.width).map(|x| img.get(x, y, 0)).collect())
            .collect()
    };
    assert_eq!(
        red(&file("-Y 2 +X 3", 2, 3)),
        [[10.0, 11.0, 12.0], [13.0, 14.0, 15.0]]
    );
    assert_eq!(
        red(&file("+Y 2 +X 3", 2, 3)),
        [[13.0, 14.0, 15.0], [10.0, 11.0, 12.0]]
    );
    assert_eq!(
        red(&file("-Y 2 -X 3", 2, 3)),
        [[12.0, 11.0, 10.0], [15.0, 14.0, 13.0]]
    );
    assert_eq!(
        red(&file("+Y 2 -X 3", 2, 3)),
        [[15.0, 14.0, 13.0], [12.0, 11.0, 10.0]]
    );
    // X-major: scanlines are columns. "+X 3 -Y 2": columns left to right, each top-down.
    assert_eq!(
        red(&file("+X 3 -Y 2", 3, 2)),
        [[10.0, 12.0, 14.0], [11.0, 13.0, 15.0]]
    );
    assert_eq!(
        red(&file("-X 3 +Y 2", 3, 2)),
        [[15.0, 13.0, 11.0], [14.0, 12.0, 10.0]]
    );
}

#[test]
fn exposure_and_colorcorr_are_divided_out() {
    let mut f = header(
        "EXPOSURE=2\nEXPOSURE= 4.0\nCOLORCORR=1 2 0.5\n",
        "-Y 1 +X 1",
    );
    f.extend_from_slice(&[128, 128, 128, 136]);
    let img = hdr::decode(&f).unwrap();
    assert_eq!(img.data, [128.0 / 8.0, 128.0 / 16.0, 128.0 / 4.0]);
    // RGBE alias magic, CRLF line ends and no FORMAT line are accepted too.
    let mut f = b"#?RGBE\r\nEXPOSURE=0.5\r\n\r\n-Y 1 +X 1\r\n".to_vec();
    f.extend_from_slice(&[128, 64, 32, 129]);
    assert_eq!(hdr::decode(&f).unwrap().data, [2.0, 1.0, 0.5]);
}

#[test]
fn round_trip_rle_flat_and_grey() {
    let mut rng = Rng::new(RNG_SEED);
    // 37 wide: RLE. 5 wide: flat (below 8). 0x8000 wide: flat (above 0x7fff).
    for (w, h) in [(37, 5), (8, 3), (0x7fff, 1), (5, 4), (0x8000, 1), (1, 1)] {
        let img = random_image(&mut rng, w, h);
        let bytes = hdr::encode(&img).unwrap();
        let back = hdr::decode(&bytes).unwrap();
        assert_rgbe_close(&back, &img);
        // The magic-byte dispatcher gives the same image.
        assert_eq!(decode_image(&bytes).unwrap(), back);
    }
    // Runs: a constant 1000-wide image compresses to a few bytes per scanline.
    let img = Image::from_data(1000, 2, 3, vec![0.75; 6000]).unwrap();
    let bytes = hdr::encode(&img).unwrap();
    // 4 marker bytes + 4 channels x 8 runs x 2 bytes = 68 per scanline, against 4000 flat.
    let header_len = bytes.windows(3).position(|w| w == b"+X ").unwrap() + 8;
    assert_eq!(
        bytes.len(),
        header_len + 2 * 68,
        "constant image took {} bytes",
        bytes.len()
    );
    assert_eq!(hdr::decode(&bytes).unwrap(), img);
    // Mixed runs and literals of every length around the 127/128 limits.
    let mut img = Image::new(700, 1, 3);
    let mut x = 0;
    for (k, len) in [1usize, 2, 3, 4, 5, 126, 127, 128, 129, 1, 130, 1, 2, 255]
        .iter()
        .enumerate()
    {
        for _ in 0..*len {
            if x < 700 {
                img.pixel_mut(x, 0)
                    .copy_from_slice(&[k as f32 + 1.0, (x % 7) as f32, 0.5]);
                x += 1;
            }
        }
    }
    assert_eq!(hdr::decode(&hdr::encode(&img).unwrap()).unwrap(), img);
    // Grey images are written with the value in all three channels.
    let grey = Image::from_data(3, 1, 1, vec![0.0, 1.0, 2.5]).unwrap();
    let back = hdr::decode(&hdr::encode(&grey).unwrap()).unwrap();
    assert_eq!(back.data, [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.5, 2.5, 2.5]);
    // Empty images round-trip.
    let empty = Image::new(0, 3, 3);
    assert_eq!(hdr::decode(&hdr::encode(&empty).unwrap()).unwrap(), empty);
}

#[test]
fn round_trip_through_files() {
    let dir = temp_dir("hdr");
    let path = dir.join("a.hdr");
    let img = random_image(&mut Rng::new(RNG_SEED + 1), 16, 4);
    hdr::write(&path, &img).unwrap();
    assert_rgbe_close(&hdr::read(&path).unwrap(), &img);
    assert_rgbe_close(&ylm_io::read_image(&path).unwrap(), &img);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn writer_errors() {
    let mut img = Image::new(4, 2, 3);
    img.data[(4 + 2) * 3 + 1] = f32::NAN;
    let e = expect_err(hdr::encode(&img));
    assert!(
        matches!(
            e,
            IoError::NonFinite {
                x: 2,
                y: 1,
                c: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("(x=2, y=1) channel 1"), "{e}");
    let e = expect_err(hdr::encode(&Image::new(2, 2, 4)));
    assert!(matches!(e, IoError::Channels { got: 4, .. }), "{e}");
    let bad = Image {
        width: 2,
        height: 2,
        channels: 3,
        data: vec![0.0; 5],
    };
    let e = expect_err(hdr::encode(&bad));
    assert!(
        matches!(
            e,
            IoError::ShapeMismatch {
                expected: 12,
                got: 5,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn header_errors() {
    let e = expect_err(hdr::decode(
        b"#?XYZ\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 1\n\0\0\0\0",
    ));
    assert!(matches!(e, IoError::BadMagic { .. }), "{e}");
    assert!(
        e.to_string().contains(r##"found "#?XYZ\nFORMAT=32-"..."##),
        "{e}"
    );
    let e = expect_err(hdr::decode(b"P6\n"));
    assert!(matches!(e, IoError::BadMagic { .. }), "{e}");
    let e = expect_err(hdr::decode(b""));
    assert!(e.to_string().contains("empty file"), "{e}");
    // Any "#?" goes to the HDR reader, so the dispatcher reports the precise error.
    assert!(matches!(
        expect_err(decode_image(b"#?XYZ\n")),
        IoError::BadMagic { .. }
    ));

    for truncated in [
        &b"#?RADIANCE"[..],
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n",
        b"#?RADIANCE\n\n",
        b"#?RADIANCE\n\n-Y 1 +X 1",
    ] {
        let e = expect_err(hdr::decode(truncated));
        assert!(matches!(e, IoError::Truncated { .. }), "{truncated:?}: {e}");
    }
    let e = expect_err(hdr::decode(&header(
        "FORMAT=32-bit_rle_xyze\n",
        "-Y 1 +X 1",
    )));
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("32-bit_rle_xyze"), "{e}");
    let e = expect_err(hdr::decode(
        b"#?RADIANCE\nFORMAT=24-bit_rgb\n\n-Y 1 +X 1\n\0\0\0\0",
    ));
    assert!(
        matches!(e, IoError::InvalidHeader { .. }) && e.to_string().contains("24-bit_rgb"),
        "{e}"
    );
    for exposure in [
        "EXPOSURE=abc\n",
        "EXPOSURE=0\n",
        "EXPOSURE=-1\n",
        "EXPOSURE=inf\n",
        "COLORCORR=1 2\n",
        "EXPOSURE=1e-300\nEXPOSURE=1e-300\n",
    ] {
        let e = expect_err(hdr::decode(&header(exposure, "-Y 1 +X 1")));
        assert!(
            matches!(e, IoError::InvalidHeader { .. }),
            "{exposure:?}: {e}"
        );
    }
    for res in [
        "-Y 2 +Y 3",
        "Y 2 X 3",
        "-Y -2 +X 3",
        "-Y 2 +X",
        "-Y 2 +X 3 4",
        "-Y 2.5 +X 3",
        "",
    ] {
        let e = expect_err(hdr::decode(&header("", res)));
        assert!(matches!(e, IoError::InvalidHeader { .. }), "{res:?}: {e}");
        assert!(e.to_string().contains("resolution line"), "{e}");
    }
}

#[test]
fn absurd_sizes_fail_fast() {
    // 10^16 pixels in a 200-byte file: refused from the header alone.
    let mut f = header("", "-Y 100000000 +X 100000000");
    f.resize(200, 0x55);
    let t = std::time::Instant::now();
    let e = expect_err(hdr::decode(&f));
    assert!(
        matches!(
            e,
            IoError::TooLarge {
                width: 100000000,
                height: 100000000,
                ..
            }
        ),
        "{e}"
    );
    // Under the pixel cap but more scanlines than the file has bytes for.
    let mut f = header("", "-Y 1000000 +X 1000");
    f.resize(200, 0x55);
    let e = expect_err(hdr::decode(&f));
    assert!(
        matches!(
            e,
            IoError::Truncated {
                expected: 4000000,
                ..
            }
        ),
        "{e}"
    );
    // One scanline of 10^9 flat pixels: memory grows only with the bytes actually read.
    let mut f = header("", "-Y 1 +X 1000000000");
    f.resize(200, 0x55);
    let e = expect_err(hdr::decode(&f));
    assert!(
        matches!(e, IoError::Truncated { .. }) && e.to_string().contains("scanline 0 of 1"),
        "{e}"
    );
    assert!(t.elapsed().as_secs_f64() < 1.0, "took {:?}", t.elapsed());
}

#[test]
fn every_truncation_is_an_error() {
    let img = random_image(&mut Rng::new(RNG_SEED + 2), 20, 3);
    for bytes in [
        hdr::encode(&img).unwrap(),
        hdr::encode(&Image::new(3, 3, 3)).unwrap(),
    ] {
        let data_start = bytes.windows(2).position(|w| w == b"\n-").unwrap() + 1;
        for n in 0..bytes.len() {
            let e = expect_err(hdr::decode(&bytes[..n]));
            if n > data_start {
                assert!(matches!(e, IoError::Truncated { .. }), "prefix {n}: {e}");
            }
        }
        // A truncated scanline is named.
        let e = expect_err(hdr::decode(&bytes[..bytes.len() - 1]));
        assert!(e.to_string().contains("scanline 2 of 3"), "{e}");
    }
}

#[test]
fn corrupt_rle_is_an_error() {
    let rle = |channel_r: &[u8]| {
        let mut f = header("", "-Y 1 +X 8");
        f.extend_from_slice(&[2, 2, 0, 8]);
        f.extend_from_slice(channel_r);
        f.extend_from_slice(&[136, 1, 136, 1, 136, 1]);
        hdr::decode(&f)
    };
    assert!(rle(&[136, 7]).is_ok());
    for (bytes, needle) in [
        (
            &[137u8, 7][..],
            "run of 9 in channel 0 at pixel 0 overflows the scanline",
        ),
        (
            &[132, 7, 133, 7],
            "run of 5 in channel 0 at pixel 4 overflows",
        ),
        (&[9, 1, 2, 3, 4, 5, 6, 7, 8, 9], "literal of 9"),
        (&[0], "zero-length"),
    ] {
        let e = expect_err(rle(bytes));
        assert!(
            matches!(e, IoError::Corrupt { .. }) && e.to_string().contains(needle),
            "{bytes:?}: {e}"
        );
    }
    // Marker width disagrees with the resolution line.
    let mut f = header("", "-Y 1 +X 8");
    f.extend_from_slice(&[2, 2, 0, 9, 136, 1, 136, 1, 136, 1, 136, 1]);
    let e = expect_err(hdr::decode(&f));
    assert!(e.to_string().contains("width 9, expected 8"), "{e}");
    // Old-style runs: nothing to repeat, and overflowing the scanline.
    let mut f = header("", "-Y 1 +X 3");
    f.extend_from_slice(&[1, 1, 1, 2, 5, 5, 5, 136]);
    let e = expect_err(hdr::decode(&f));
    assert!(
        matches!(e, IoError::Corrupt { .. }) && e.to_string().contains("start of a scanline"),
        "{e}"
    );
    let mut f = header("", "-Y 1 +X 3");
    f.extend_from_slice(&[5, 5, 5, 136, 1, 1, 1, 3]);
    let e = expect_err(hdr::decode(&f));
    assert!(
        e.to_string()
            .contains("run of 3 pixels overflows the scanline: expected at most 2"),
        "{e}"
    );
    // Many consecutive old-style runs: the shift grows past any scanline without overflow.
    let mut f = header("", "-Y 1 +X 3");
    f.extend_from_slice(&[5, 5, 5, 136]);
    for _ in 0..10 {
        f.extend_from_slice(&[1, 1, 1, 0]);
    }
    f.extend_from_slice(&[1, 1, 1, 1]);
    assert!(matches!(
        expect_err(hdr::decode(&f)),
        IoError::Corrupt { .. }
    ));
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng::new(RNG_SEED + 3);
    let valid = hdr::encode(&random_image(&mut rng, 24, 4)).unwrap();
    for _ in 0..3000 {
        // Mutate a few bytes of a valid file (header included), or append garbage.
        let mut f = valid.clone();
        for _ in 0..1 + rng.below(4) {
            let i = rng.below(f.len());
            f[i] = rng.next_u64() as u8;
        }
        let _ = hdr::decode(&f);
        let mut g = header(
            "",
            &format!("-Y {} +X {}", 1 + rng.below(20), 1 + rng.below(40)),
        );
        g.extend((0..rng.below(400)).map(|_| [0u8, 1, 2, 128, 129, 255][rng.below(6)]));
        let _ = hdr::decode(&g);
    }
}

#[test]
fn rows_decode_the_pixels_of_decode_row_by_row() {
    // RLE (width 20) and flat (width 5) scanlines, with EXPOSURE divided out
    let mut rng = Rng::new(RNG_SEED + 7);
    for (w, h) in [(20, 7), (5, 3)] {
        let img = random_image(&mut rng, w, h);
        let mut bytes = hdr::encode(&img).unwrap();
        let at = bytes.windows(2).position(|p| p == b"\n\n").unwrap() + 1;
        bytes.splice(at..at, b"EXPOSURE=2\n".iter().copied());
        let want = hdr::decode(&bytes).unwrap();
        let mut rows = hdr::rows(&bytes).unwrap().expect("top-first");
        assert_eq!((rows.width(), rows.height()), (w, h));
        let mut got = vec![0.0f32; w * h * 3];
        // two rows, then one, then the rest
        let (a, rest) = got.split_at_mut(2 * w * 3);
        let (b, c) = rest.split_at_mut(w * 3);
        rows.read(a).unwrap();
        rows.read(b).unwrap();
        rows.read(c).unwrap();
        assert_eq!(got, want.data);
        // nothing left: asking for one more row is an error naming the rows left
        let e = rows.read(&mut vec![0.0; w * 3]).unwrap_err().to_string();
        assert!(e.contains(&format!("0 of {h} rows left")), "{e}");
    }
    // a partial row is refused
    let bytes = hdr::encode(&Image::new(4, 2, 3)).unwrap();
    let e = hdr::rows(&bytes).unwrap().unwrap().read(&mut [0.0; 5]).unwrap_err();
    assert!(matches!(e, IoError::ShapeMismatch { .. }), "{e}");
    // any other orientation is left to decode
    let mut f = header("", "+Y 2 +X 3");
    f.extend(std::iter::repeat_n([10u8, 0, 0, 136], 6).flatten());
    assert!(hdr::rows(&f).unwrap().is_none());
    // a truncated scanline is named, as by decode
    let img = random_image(&mut rng, 20, 3);
    let bytes = hdr::encode(&img).unwrap();
    let mut rows = hdr::rows(&bytes[..bytes.len() - 1]).unwrap().unwrap();
    let e = rows.read(&mut vec![0.0; 20 * 3 * 3]).unwrap_err().to_string();
    assert!(e.contains("scanline 2 of 3"), "{e}");
}
