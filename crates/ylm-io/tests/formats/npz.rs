//! `.npz` archives: round trips of every member type, NumPy's own archives (stored and
//! deflate, built here byte by byte with the `zip` crate as `numpy.savez` lays them out),
//! bad input.

use crate::common::{expect_err, temp_dir, Rng, RNG_SEED};
use std::io::Write;
use ylm_io::npy::{self, NpyData};
use ylm_io::npz::{self, NpzWriter};
use ylm_io::IoError;

#[test]
fn round_trip_keeps_every_member_and_its_order() {
    let mut rng = Rng::new(RNG_SEED);
    let t: Vec<f64> = (0..7 * 9).map(|_| rng.unit() - 0.5).collect();
    let f: Vec<f32> = (0..12).map(|i| i as f32 * 0.25).collect();
    let tri: Vec<i64> = vec![0, 1, 2, 2, 1, 3, -1, i64::MAX, i64::MIN];
    let text = "{\"l_max\": 2, \"up\": \"+Z\", \"note\": \"θ ∈ [0, π]\"}";
    let mut w = NpzWriter::new();
    w.add("transfer", &[7, 9], &t).unwrap();
    w.add("f32", &[3, 4], &f).unwrap();
    w.add("triangles", &[3, 3], &tri).unwrap();
    w.add("l_max", &[], &[2i64]).unwrap();
    w.add_str("conventions", text).unwrap();
    w.add_str("empty", "").unwrap();
    let dir = temp_dir("npz-round-trip");
    let path = dir.join("a.npz");
    w.write(&path).unwrap();
    let back = npz::read(&path).unwrap();
    assert_eq!(back.names(), ["transfer", "f32", "triangles", "l_max", "conventions", "empty"]);
    assert_eq!(back.get("transfer").unwrap().data, NpyData::F64(t));
    assert_eq!(back.get("f32").unwrap().shape, [3, 4]);
    assert_eq!(back.get("triangles").unwrap().data, NpyData::I64(tri));
    let l = back.get("l_max").unwrap();
    assert!(l.shape.is_empty() && l.data == NpyData::I64(vec![2]));
    assert_eq!(back.get("conventions").unwrap().data, NpyData::Str(vec![text.into()]));
    assert_eq!(back.get("empty").unwrap().data, NpyData::Str(vec![String::new()]));
    let e = expect_err(back.require("normals").map(|_| ()));
    assert!(e.to_string().contains("\"normals\"") && e.to_string().contains("transfer"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn string_members_match_numpy_layout() {
    // np.save(f, np.array("ab")): descr '<U2', shape (), 8 bytes of UTF-32LE.
    let b = npy::encode_str("ab");
    let header = std::str::from_utf8(&b[10..b.len() - 8]).unwrap();
    assert_eq!(header.trim_end(), "{'descr': '<U2', 'fortran_order': False, 'shape': (), }");
    assert_eq!(b.len() % 64, 8);
    assert_eq!(&b[b.len() - 8..], &[b'a', 0, 0, 0, b'b', 0, 0, 0]);
}

/// Archives laid out as `numpy.savez` (stored) and `numpy.savez_compressed` (deflate) do,
/// with a non-`.npy` member that must be skipped.
#[test]
fn reads_stored_and_deflated_archives() {
    for method in [zip::CompressionMethod::Stored, zip::CompressionMethod::Deflated] {
        let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default().compression_method(method);
        z.start_file("x.npy", opts).unwrap();
        z.write_all(&npy::encode(&[2, 2], &[1.0f64, 2.0, 3.0, 4.0]).unwrap()).unwrap();
        z.start_file("README.txt", opts).unwrap();
        z.write_all(b"not an array").unwrap();
        let bytes = z.finish().unwrap().into_inner();
        let back = npz::decode(&bytes).unwrap();
        assert_eq!(back.names(), ["x"], "{method:?}");
        assert_eq!(back.get("x").unwrap().data, NpyData::F64(vec![1.0, 2.0, 3.0, 4.0]));
    }
}

#[test]
fn bad_archives_are_typed_errors() {
    let e = expect_err(npz::decode(b"\x93NUMPY\x01\x00"));
    assert!(matches!(e, IoError::BadMagic { .. }) && e.to_string().contains("ZIP"), "{e}");
    let mut w = NpzWriter::new();
    w.add("a", &[4], &[1.0f64; 4]).unwrap();
    let good = w.to_bytes().unwrap();
    // Every truncation fails cleanly (no panic).
    for cut in (4..good.len()).step_by(7) {
        assert!(npz::decode(&good[..cut]).is_err(), "cut at {cut}");
    }
    // A corrupt member names itself.
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    z.start_file("bad.npy", zip::write::SimpleFileOptions::default()).unwrap();
    z.write_all(b"\x93NUMPY\x01\x00\x02").unwrap();
    let e = expect_err(npz::decode(&z.finish().unwrap().into_inner()));
    assert!(e.to_string().contains("\"bad\""), "{e}");
    // Names: empty, repeated, with a separator; shapes that do not match.
    assert!(expect_err(w.add("", &[1], &[0.0f64]).map(|_| ())).to_string().contains("empty"));
    assert!(expect_err(w.add("a", &[1], &[0.0f64]).map(|_| ())).to_string().contains("already"));
    assert!(expect_err(w.add("x/y", &[1], &[0.0f64]).map(|_| ())).to_string().contains("separator"));
    assert!(matches!(expect_err(w.add("b", &[2, 2], &[0.0f64; 3]).map(|_| ())), IoError::ShapeMismatch { .. }));
}

/// Cross-check against NumPy itself: `cargo test -p ylm-io -- --ignored`, needs numpy.
#[test]
#[ignore = "needs python3 with numpy"]
fn matches_numpy_load_and_savez() {
    let dir = temp_dir("npz-numpy");
    let ours = dir.join("ours.npz");
    let theirs = dir.join("theirs.npz");
    let mut w = NpzWriter::new();
    w.add("t", &[2, 3], &[0.0f64, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
    w.add("l_max", &[], &[4i64]).unwrap();
    w.add_str("conventions", "{\"up\": \"+Z\"}").unwrap();
    w.write(&ours).unwrap();
    let script = format!(
        "import numpy as np, json\n\
         f = np.load({ours:?})\n\
         assert f['t'].shape == (2, 3) and (f['t'].ravel() == np.arange(6)).all()\n\
         assert int(f['l_max']) == 4 and f['l_max'].dtype == np.int64\n\
         assert json.loads(str(f['conventions'])) == {{'up': '+Z'}}\n\
         np.savez_compressed({theirs:?}, a=np.arange(5, dtype=np.float32), s=np.array('ok'))\n",
        ours = ours.to_str().unwrap(),
        theirs = theirs.to_str().unwrap(),
    );
    let out = std::process::Command::new("python3").arg("-c").arg(&script).output().expect("run python3");
    assert!(out.status.success(), "python3 failed: {}", String::from_utf8_lossy(&out.stderr));
    let back = npz::read(&theirs).unwrap();
    assert_eq!(back.get("a").unwrap().data, NpyData::F32(vec![0.0, 1.0, 2.0, 3.0, 4.0]));
    assert_eq!(back.get("s").unwrap().data, NpyData::Str(vec!["ok".into()]));
    std::fs::remove_dir_all(dir).unwrap();
}
