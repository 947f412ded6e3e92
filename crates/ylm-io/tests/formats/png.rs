//! PNG: every colour type at 8 and 16 bits (and packed/palette), exact sRGB decoding, errors.

use png::{BitDepth, ColorType};
use ylm_io::{decode_image, png_io, IoError};

use crate::common::{expect_err, temp_dir};

/// The sRGB EOTF written out independently of the crate (IEC 61966-2-1).
fn srgb(u: u32, max: u32) -> f32 {
    let v = u as f64 / max as f64;
    let l = if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    };
    l as f32
}

fn lin(u: u32, max: u32) -> f32 {
    (u as f64 / max as f64) as f32
}

/// Encode raw big-endian samples with the png crate.
fn encode(
    w: u32,
    h: u32,
    color: ColorType,
    depth: BitDepth,
    data: &[u8],
    setup: impl FnOnce(&mut png::Encoder<&mut Vec<u8>>),
) -> Vec<u8> {
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        setup(&mut enc);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(data).unwrap();
    }
    buf
}

fn be16(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_be_bytes()).collect()
}

#[test]
fn srgb_eotf_values() {
    assert_eq!(png_io::srgb_to_linear(0.0), 0.0);
    assert_eq!(png_io::srgb_to_linear(1.0), 1.0);
    assert_eq!(png_io::srgb_to_linear(0.04045), 0.04045 / 12.92);
    assert!((png_io::srgb_to_linear(0.5) - 0.214_041_140_482_232_5).abs() < 1e-15);
    // Continuous at the knee to within the published constants' rounding (~1e-7 relative).
    let (a, b) = (
        png_io::srgb_to_linear(0.04045),
        png_io::srgb_to_linear(0.04045 + 1e-12),
    );
    assert!((a - b).abs() < 1e-8, "{a} vs {b}");
}

#[test]
fn rgb8_exact_values_and_top_row_first() {
    // 2 x 2: top row (0,10,128) (255,1,254); bottom row (11,12,13) (200,100,50).
    let px: [u8; 12] = [0, 10, 128, 255, 1, 254, 11, 12, 13, 200, 100, 50];
    let bytes = encode(2, 2, ColorType::Rgb, BitDepth::Eight, &px, |_| {});
    let img = png_io::decode(&bytes, false).unwrap();
    assert_eq!((img.width, img.height, img.channels), (2, 2, 3));
    let want: Vec<f32> = px.iter().map(|&u| srgb(u as u32, 255)).collect();
    assert_eq!(img.data, want);
    assert_eq!(
        img.get(0, 0, 1),
        (10.0f64 / 255.0 / 12.92) as f32,
        "10/255 is on the linear segment"
    );
    assert_eq!(img.get(1, 0, 0), 1.0);
    assert_eq!(
        img.get(0, 1, 0),
        srgb(11, 255),
        "row 1 is the second row in the file"
    );
    let raw = png_io::decode(&bytes, true).unwrap();
    assert_eq!(
        raw.data,
        px.iter().map(|&u| lin(u as u32, 255)).collect::<Vec<_>>()
    );
    // The dispatcher decodes sRGB.
    assert_eq!(decode_image(&bytes).unwrap(), img);
}

#[test]
fn rgba16_exact_values() {
    let px: [u16; 8] = [0, 65535, 1000, 32768, 40000, 2650, 65534, 1];
    let bytes = encode(2, 1, ColorType::Rgba, BitDepth::Sixteen, &be16(&px), |_| {});
    let img = png_io::decode(&bytes, false).unwrap();
    assert_eq!(img.channels, 4);
    let want = [
        srgb(0, 65535),
        srgb(65535, 65535),
        srgb(1000, 65535),
        lin(32768, 65535),
        srgb(40000, 65535),
        srgb(2650, 65535),
        srgb(65534, 65535),
        lin(1, 65535),
    ];
    assert_eq!(img.data, want, "alpha is linear, colour is sRGB-decoded");
    let raw = png_io::decode(&bytes, true).unwrap();
    assert_eq!(raw.data, px.map(|u| lin(u as u32, 65535)));
}

#[test]
fn grey_and_grey_alpha_at_8_and_16_bits() {
    let img = png_io::decode(
        &encode(
            3,
            1,
            ColorType::Grayscale,
            BitDepth::Eight,
            &[0, 100, 255],
            |_| {},
        ),
        false,
    )
    .unwrap();
    assert_eq!(img.channels, 3);
    let g = [srgb(0, 255), srgb(100, 255), 1.0];
    assert_eq!(
        img.data,
        [g[0], g[0], g[0], g[1], g[1], g[1], g[2], g[2], g[2]]
    );

    let bytes = encode(
        1,
        2,
        ColorType::Grayscale,
        BitDepth::Sixteen,
        &be16(&[12345, 65535]),
        |_| {},
    );
    let img = png_io::decode(&bytes, false).unwrap();
    let g = srgb(12345, 65535);
    assert_eq!(img.data, [g, g, g, 1.0, 1.0, 1.0]);

    let bytes = encode(
        1,
        1,
        ColorType::GrayscaleAlpha,
        BitDepth::Eight,
        &[50, 128],
        |_| {},
    );
    let img = png_io::decode(&bytes, false).unwrap();
    let g = srgb(50, 255);
    assert_eq!(
        (img.channels, img.data.as_slice()),
        (4, &[g, g, g, lin(128, 255)][..])
    );

    let bytes = encode(
        1,
        1,
        ColorType::GrayscaleAlpha,
        BitDepth::Sixteen,
        &be16(&[500, 60000]),
        |_| {},
    );
    let img = png_io::decode(&bytes, true).unwrap();
    let g = lin(500, 65535);
    assert_eq!(img.data, [g, g, g, lin(60000, 65535)]);
}

#[test]
fn packed_grey_and_palettes_are_expanded() {
    // 1-bit grey, 8 pixels in one byte: 1 -> white, 0 -> black.
    let img = png_io::decode(
        &encode(
            8,
            1,
            ColorType::Grayscale,
            BitDepth::One,
            &[0b1010_0000],
            |_| {},
        ),
        false,
    )
    .unwrap();
    let reds: Vec<f32> = img.data.chunks(3).map(|p| p[0]).collect();
    assert_eq!(reds, [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    // Palette without and with tRNS.
    let pal = |e: &mut png::Encoder<&mut Vec<u8>>| e.set_palette(vec![255, 0, 0, 0, 64, 200]);
    let img = png_io::decode(
        &encode(2, 1, ColorType::Indexed, BitDepth::Eight, &[1, 0], pal),
        false,
    )
    .unwrap();
    assert_eq!(img.channels, 3);
    assert_eq!(
        img.data,
        [0.0, srgb(64, 255), srgb(200, 255), 1.0, 0.0, 0.0]
    );
    let pal_trns = |e: &mut png::Encoder<&mut Vec<u8>>| {
        e.set_palette(vec![255, 0, 0, 0, 64, 200]);
        e.set_trns(vec![10, 255]);
    };
    let img = png_io::decode(
        &encode(2, 1, ColorType::Indexed, BitDepth::Eight, &[0, 1], pal_trns),
        false,
    )
    .unwrap();
    assert_eq!(img.channels, 4);
    assert_eq!(
        img.data,
        [
            1.0,
            0.0,
            0.0,
            lin(10, 255),
            0.0,
            srgb(64, 255),
            srgb(200, 255),
            1.0
        ]
    );
}

#[test]
fn read_from_file() {
    let dir = temp_dir("png");
    let path = dir.join("a.png");
    ylm_io::write_atomic(
        &path,
        &encode(1, 1, ColorType::Rgb, BitDepth::Eight, &[1, 2, 3], |_| {}),
    )
    .unwrap();
    assert_eq!(
        png_io::read(&path, true).unwrap().data,
        [lin(1, 255), lin(2, 255), lin(3, 255)]
    );
    assert_eq!(
        ylm_io::read_image(&path).unwrap().data,
        [srgb(1, 255), srgb(2, 255), srgb(3, 255)]
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// CRC-32 (ISO-HDLC) as PNG chunks use it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG with a valid IHDR for `w x h` RGBA16 and a few bytes of IDAT garbage.
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    let mut f = vec![0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    let mut chunk = |kind: &[u8], data: &[u8]| {
        f.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        f.extend_from_slice(&body);
        f.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[16, 6, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0, 0, 0, 0]);
    chunk(b"IEND", &[]);
    f
}

#[test]
fn errors() {
    let t = std::time::Instant::now();
    // Over MAX_PIXELS.
    let e = expect_err(png_io::decode(&png_claiming(60000, 60000), false));
    assert!(
        matches!(
            e,
            IoError::TooLarge {
                width: 60000,
                height: 60000,
                ..
            }
        ),
        "{e}"
    );
    // Under the cap, but more than any deflate stream in this file could expand to.
    let e = expect_err(png_io::decode(&png_claiming(30000, 30000), false));
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    assert!(t.elapsed().as_secs_f64() < 1.0, "took {:?}", t.elapsed());
    // Small enough to attempt: the garbage IDAT is a png crate error, not a panic.
    assert!(matches!(
        expect_err(png_io::decode(&png_claiming(4, 4), false)),
        IoError::Png(_)
    ));
    // Every prefix that cuts into the image data is an error. (Losing only the IEND
    // chunk is tolerated by the png crate: the image is complete.)
    let bytes = encode(3, 2, ColorType::Rgba, BitDepth::Sixteen, &[7u8; 48], |_| {});
    for n in 0..bytes.len() - 12 {
        expect_err(png_io::decode(&bytes[..n], false));
    }
    // A corrupted byte in the image data.
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 20] ^= 0xff;
    expect_err(png_io::decode(&bad, false));
}
