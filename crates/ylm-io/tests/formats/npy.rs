//! NumPy .npy: byte-exact header, round trips, the reader's subset, errors.

use ylm_io::npy::{self, NpyArray, NpyData};
use ylm_io::IoError;

use crate::common::{expect_err, temp_dir};

#[test]
fn header_is_byte_exact_for_shape_9_3() {
    let data: Vec<f64> = (0..27).map(|i| i as f64 * 0.5).collect();
    let bytes = npy::encode(&[9, 3], &data).unwrap();
    // What numpy.save writes for np.zeros((9, 3)): 128 header bytes, 118 after the prefix.
    let mut want = b"\x93NUMPY\x01\x00\x76\x00".to_vec();
    want.extend_from_slice(b"{'descr': '<f8', 'fortran_order': False, 'shape': (9, 3), }");
    want.extend_from_slice(&[b' '; 58]);
    want.push(b'\n');
    assert_eq!(want.len(), 128);
    assert_eq!(
        &bytes[..128],
        &want[..],
        "{:?}",
        String::from_utf8_lossy(&bytes[..128])
    );
    assert_eq!(bytes.len(), 128 + 27 * 8);
    assert_eq!(&bytes[128 + 8..128 + 16], &0.5f64.to_le_bytes());
}

#[test]
fn headers_for_other_shapes_and_dtypes() {
    let h = |shape: &[usize], f32s: bool| {
        let n = shape.iter().product();
        let b = if f32s {
            npy::encode(shape, &vec![0f32; n])
        } else {
            npy::encode(shape, &vec![0f64; n])
        }
        .unwrap();
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0, "{shape:?}: header not 64-aligned");
        assert_eq!(b[10 + hlen - 1], b'\n');
        String::from_utf8(b[10..10 + hlen].to_vec())
            .unwrap()
            .trim_end()
            .to_string()
    };
    assert_eq!(
        h(&[5], true),
        "{'descr': '<f4', 'fortran_order': False, 'shape': (5,), }"
    );
    assert_eq!(
        h(&[], false),
        "{'descr': '<f8', 'fortran_order': False, 'shape': (), }"
    );
    assert_eq!(
        h(&[0, 3], false),
        "{'descr': '<f8', 'fortran_order': False, 'shape': (0, 3), }"
    );
    assert_eq!(
        h(&[2, 3, 4, 1], true),
        "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3, 4, 1), }"
    );
}

#[test]
fn round_trips() {
    let f64s: Vec<f64> = (0..24).map(|i| (i as f64 - 7.5) * 1.25e-3).collect();
    let f32s: Vec<f32> = f64s.iter().map(|&v| v as f32).collect();
    for shape in [&[24][..], &[2, 3, 4], &[24, 1], &[1, 1, 24]] {
        let a = npy::decode(&npy::encode(shape, &f64s).unwrap()).unwrap();
        assert_eq!(
            a,
            NpyArray {
                shape: shape.to_vec(),
                data: NpyData::F64(f64s.clone())
            }
        );
        let a = npy::decode(&npy::encode(shape, &f32s).unwrap()).unwrap();
        assert_eq!(
            a,
            NpyArray {
                shape: shape.to_vec(),
                data: NpyData::F32(f32s.clone())
            }
        );
    }
    let scalar = npy::decode(&npy::encode(&[], &[std::f64::consts::PI]).unwrap()).unwrap();
    assert_eq!(
        scalar,
        NpyArray {
            shape: vec![],
            data: NpyData::F64(vec![std::f64::consts::PI])
        }
    );
    let empty = npy::decode(&npy::encode::<f32>(&[0, 5], &[]).unwrap()).unwrap();
    assert_eq!(
        empty,
        NpyArray {
            shape: vec![0, 5],
            data: NpyData::F32(vec![])
        }
    );

    let dir = temp_dir("npy");
    npy::write(dir.join("a.npy"), &[2, 12], &f64s).unwrap();
    assert_eq!(
        npy::read(dir.join("a.npy")).unwrap().data,
        NpyData::F64(f64s)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// Build a file from a header dict with the given version.
fn with_header(version: u8, dict: &str, data: &[u8]) -> Vec<u8> {
    let mut f = b"\x93NUMPY".to_vec();
    f.extend_from_slice(&[version, 0]);
    let h = format!("{dict}\n");
    if version == 1 {
        f.extend_from_slice(&(h.len() as u16).to_le_bytes());
    } else {
        f.extend_from_slice(&(h.len() as u32).to_le_bytes());
    }
    f.extend_from_slice(h.as_bytes());
    f.extend_from_slice(data);
    f
}

#[test]
fn reader_accepts_other_spellings_and_versions() {
    let data: Vec<u8> = [1.0f32, 2.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    for (v, dict) in [
        (
            1,
            r#"{"shape": (2,), "descr": "<f4", "fortran_order": False}"#,
        ),
        (
            2,
            "{'fortran_order':False,'shape':( 1 , 2 ),'descr':'<f4',}",
        ),
        (
            3,
            "  {'descr': '<f4', 'fortran_order': False, 'shape': (2,), }   ",
        ),
    ] {
        let a = npy::decode(&with_header(v, dict, &data)).unwrap();
        assert_eq!(a.data, NpyData::F32(vec![1.0, 2.0]), "{dict}");
    }
}

#[test]
fn errors() {
    let ok = "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), }";
    let d8 = 1.0f64.to_le_bytes();
    assert!(npy::decode(&with_header(1, ok, &d8)).is_ok());

    let e = expect_err(npy::decode(b"PK\x03\x04 this is an npz"));
    assert!(
        matches!(e, IoError::BadMagic { .. }) && e.to_string().contains("PK\\x03\\x04"),
        "{e}"
    );
    let mut v4 = with_header(1, ok, &d8);
    v4[6] = 4;
    let e = expect_err(npy::decode(&v4));
    assert!(
        matches!(e, IoError::Unsupported { .. }) && e.to_string().contains("version 4.0"),
        "{e}"
    );
    for (dict, kind, needle) in [
        ("{'descr': '>f8', 'fortran_order': False, 'shape': (1,), }", "Unsupported", "'>f8'"),
        ("{'descr': '<i4', 'fortran_order': False, 'shape': (1,), }", "Unsupported", "'<i4'"),
        ("{'descr': '<f8', 'fortran_order': True, 'shape': (1,), }", "Unsupported", "fortran_order True"),
        ("{'descr': '<f8', 'shape': (1,), }", "InvalidHeader", "'fortran_order'"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': 1}", "InvalidHeader", "'x'"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (1.5,), }", "InvalidHeader", "'shape'"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (1, }", "InvalidHeader", "'shape'"),
        ("{'descr': '<f8', 'fortran_order': 0, 'shape': (1,), }", "InvalidHeader", "fortran_order"),
        ("{'descr': <f8, 'fortran_order': False, 'shape': (1,), }", "InvalidHeader", "descr"),
        ("['descr']", "InvalidHeader", "expected a dict"),
        ("{'descr': '<f8' 'fortran_order': False}", "InvalidHeader", "expected ','"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", "Truncated", "expected at least 16 more bytes, found 8"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (0,), }", "Corrupt", "expected 0 bytes"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (100000000, 100000000), }", "Truncated", "80000000000000000"),
        ("{'descr': '<f8', 'fortran_order': False, 'shape': (18446744073709551615, 18446744073709551615), }", "Truncated", "data"),
    ] {
        let e = expect_err(npy::decode(&with_header(1, dict, &d8)));
        assert!(format!("{e:?}").starts_with(kind) && e.to_string().contains(needle), "{dict}: {e}");
    }
    let e = expect_err(npy::decode(&with_header(
        1,
        "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999999,), }",
        &d8,
    )));
    assert!(matches!(e, IoError::InvalidHeader { .. }), "{e}");
    // Every prefix of a valid file is an error.
    let bytes = npy::encode(&[2, 2], &[1.0f64, 2.0, 3.0, 4.0]).unwrap();
    for n in 0..bytes.len() {
        let e = expect_err(npy::decode(&bytes[..n]));
        if n >= 6 {
            assert!(matches!(e, IoError::Truncated { .. }), "prefix {n}: {e}");
        }
    }
    // A header length pointing past the end of the file.
    let mut f = bytes.clone();
    f[8] = 0xff;
    f[9] = 0xff;
    assert!(matches!(
        expect_err(npy::decode(&f)),
        IoError::Truncated { .. }
    ));
    // Writer shape check.
    let e = expect_err(npy::encode(&[9, 3], &[0.0f64; 26]));
    assert!(
        matches!(
            e,
            IoError::ShapeMismatch {
                expected: 27,
                got: 26,
                ..
            }
        ),
        "{e}"
    );
    let e = expect_err(npy::encode(&[usize::MAX, 2], &[0.0f32; 1]));
    assert!(matches!(e, IoError::ShapeMismatch { .. }), "{e}");
}

/// Cross-check against NumPy itself: `cargo test -p ylm-io -- --ignored`, needs numpy.
#[test]
#[ignore = "needs python3 with numpy"]
fn matches_numpy_save_and_load() {
    let dir = temp_dir("npy-numpy");
    let ours = dir.join("ours.npy");
    let theirs = dir.join("theirs.npy");
    let data: Vec<f64> = (0..27).map(|i| i as f64).collect();
    npy::write(&ours, &[9, 3], &data).unwrap();
    let script = format!(
        "import numpy as np\n\
         a = np.load({ours:?})\n\
         assert a.shape == (9, 3) and a.dtype == np.float64, (a.shape, a.dtype)\n\
         assert (a.ravel() == np.arange(27)).all()\n\
         np.save({theirs:?}, np.arange(27, dtype=np.float64).reshape(9, 3))\n\
         np.save({theirs32:?}, np.arange(5, dtype=np.float32))\n",
        ours = ours.to_str().unwrap(),
        theirs = theirs.to_str().unwrap(),
        theirs32 = dir.join("theirs32.npy").to_str().unwrap(),
    );
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(&script)
        .output()
        .expect("run python3");
    assert!(
        out.status.success(),
        "python3 failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(&theirs).unwrap(),
        std::fs::read(&ours).unwrap(),
        "byte-identical to np.save"
    );
    let a = npy::read(dir.join("theirs32.npy")).unwrap();
    assert_eq!(
        a,
        NpyArray {
            shape: vec![5],
            data: NpyData::F32(vec![0.0, 1.0, 2.0, 3.0, 4.0])
        }
    );
    std::fs::remove_dir_all(dir).unwrap();
}
