//! PFM: byte layout, both byte orders, round trips, errors.

use ylm_io::pfm::{self, ByteOrder};
use ylm_io::{decode_image, Image, IoError};

use crate::common::{expect_err, temp_dir, Rng, RNG_SEED};

fn random_image(rng: &mut Rng, w: usize, h: usize, c: usize) -> Image {
    let mut img = Image::new(w, h, c);
    for v in img.data.iter_mut() {
        *v = ((rng.unit() - 0.5) * 1e4) as f32;
    }
    img
}

#[test]
fn layout_is_bottom_row_first() {
    // 2 x 2 grey, top row [1, 2], bottom row [3, 4]: the file starts with the bottom row.
    let img = Image::from_data(2, 2, 1, vec![1.0, 2.0, 3.0, 4.0]).unwrap();
    let bytes = pfm::encode(&img).unwrap();
    let head = b"Pf\n2 2\n-1.0\n";
    assert_eq!(&bytes[..head.len()], head);
    let data: Vec<f32> = bytes[head.len()..]
        .chunks(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(data, [3.0, 4.0, 1.0, 2.0]);
}

#[test]
fn hand_made_files_both_byte_orders() {
    // Big endian, scale magnitude 4 ignored (only the sign counts); extra whitespace in the header.
    let mut f = b"PF\n1  2\n\n4.0\n".to_vec();
    for v in [0.5f32, 1.0, 2.0, -8.0, 16.0, 32.0] {
        f.extend_from_slice(&v.to_be_bytes());
    }
    let img = pfm::decode(&f).unwrap();
    assert_eq!((img.width, img.height, img.channels), (1, 2, 3));
    assert_eq!(
        img.pixel(0, 0),
        [-8.0, 16.0, 32.0],
        "top row is the last in the file"
    );
    assert_eq!(img.pixel(0, 1), [0.5, 1.0, 2.0]);
    // Little endian with scale -0.5, CR LF after the magic.
    let mut f = b"Pf\r\n3 1 -0.5\n".to_vec();
    for v in [1.5f32, f32::INFINITY, -0.0] {
        f.extend_from_slice(&v.to_le_bytes());
    }
    let img = decode_image(&f).unwrap();
    assert_eq!(img.data, [1.5, f32::INFINITY, -0.0]);
    assert!(img.data[2].is_sign_negative());
}

#[test]
fn round_trips() {
    let mut rng = Rng::new(RNG_SEED);
    for order in [ByteOrder::Little, ByteOrder::Big] {
        for (w, h, c) in [(7, 5, 3), (1, 1, 1), (13, 2, 1), (0, 4, 3), (4, 0, 1)] {
            let img = random_image(&mut rng, w, h, c);
            let bytes = pfm::encode_with_byte_order(&img, order).unwrap();
            assert_eq!(pfm::decode(&bytes).unwrap(), img, "{order:?} {w}x{h}x{c}");
        }
    }
    let dir = temp_dir("pfm");
    let img = random_image(&mut rng, 3, 2, 3);
    pfm::write(dir.join("a.pfm"), &img).unwrap();
    assert_eq!(pfm::read(dir.join("a.pfm")).unwrap(), img);
    assert_eq!(ylm_io::read_image(dir.join("a.pfm")).unwrap(), img);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn errors() {
    for (bytes, kind) in [
        (&b"P6\n1 1\n255\n"[..], "BadMagic"),
        (b"PFX\n1 1\n-1\n", "BadMagic"),
        (b"", "BadMagic"),
        (b"PF\n", "Truncated"),
        (b"PF\n2", "Truncated"),
        (b"PF\n2 2\n-1.0", "Truncated"),
        (b"PF\nab 2\n-1.0\n", "InvalidHeader"),
        (b"PF\n2 -2\n-1.0\n", "InvalidHeader"),
        (b"PF\n2 2\nbig\n", "InvalidHeader"),
        (b"PF\n2 2\n0.0\n", "InvalidHeader"),
        (b"PF\n2 2\nNaN\n", "InvalidHeader"),
        (b"PF\n2 2\n-1.0\n\0\0\0\0", "Truncated"),
    ] {
        let e = expect_err(pfm::decode(bytes));
        assert!(
            format!("{e:?}").starts_with(kind),
            "{:?}: {e}",
            String::from_utf8_lossy(bytes)
        );
    }
    let long = format!("PF\n{} 1\n-1\n", "9".repeat(100));
    assert!(matches!(
        expect_err(pfm::decode(long.as_bytes())),
        IoError::InvalidHeader { .. }
    ));
    // Zero scale: the message says why.
    let e = expect_err(pfm::decode(b"Pf\n1 1\n0\n\0\0\0\0"));
    assert!(e.to_string().contains("byte order"), "{e}");
    // Too much data means the header is wrong.
    let e = expect_err(pfm::decode(b"Pf\n1 1\n-1\n\0\0\0\0\0"));
    assert!(
        matches!(e, IoError::Corrupt { .. }) && e.to_string().contains("expected 4 bytes"),
        "{e}"
    );
    // Absurd size in a short file fails before allocating.
    let e = expect_err(pfm::decode(b"PF\n100000000 100000000\n-1.0\n\0\0\0\0"));
    assert!(
        matches!(
            e,
            IoError::Truncated {
                expected: 120000000000000000,
                found: 4,
                ..
            }
        ),
        "{e}"
    );
    let e = expect_err(pfm::decode(
        format!("PF\n{} {}\n-1\n", u64::MAX, u64::MAX).as_bytes(),
    ));
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    // Every prefix of a valid file is an error.
    let bytes = pfm::encode(&random_image(&mut Rng::new(RNG_SEED + 1), 3, 2, 3)).unwrap();
    for n in 0..bytes.len() {
        expect_err(pfm::decode(&bytes[..n]));
    }
    // Writer checks.
    let e = expect_err(pfm::encode(&Image::new(1, 1, 2)));
    assert!(matches!(e, IoError::Channels { got: 2, .. }), "{e}");
    let e = expect_err(pfm::encode(&Image {
        width: 2,
        height: 1,
        channels: 3,
        data: vec![0.0; 3],
    }));
    assert!(
        matches!(
            e,
            IoError::ShapeMismatch {
                expected: 6,
                got: 3,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng::new(RNG_SEED + 2);
    let valid = pfm::encode(&random_image(&mut rng, 4, 3, 3)).unwrap();
    for _ in 0..3000 {
        let mut f = valid.clone();
        for _ in 0..1 + rng.below(3) {
            let i = rng.below(24.min(f.len()));
            f[i] = b"PFf0123456789 \n-.e"[rng.below(18)];
        }
        let _ = pfm::decode(&f);
    }
}
