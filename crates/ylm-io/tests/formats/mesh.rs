//! Mesh readers: round trips of small known meshes through files the tests write
//! themselves (by hand, not with the readers' crates), normals, cleaning, and errors.

use super::common::{expect_err, temp_dir, Rng, RNG_SEED};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use ylm_io::mesh::{decode_mesh_named, decode_mesh_named_with, read_mesh, read_mesh_with, ColourEncoding, Mesh, MeshWarnings, ReadOptions};
use ylm_io::IoError;

/// Rounding of a few f64 operations on O(1) values (normals of exactly representable
/// vertices, transforms by exactly representable matrices).
const EXACT: f64 = 1e-14;

// ---------------------------------------------------------------------------------------
// Known meshes
// ---------------------------------------------------------------------------------------

/// The unit cube [0,1]^3: vertex i = (i & 1, i >> 1 & 1, i >> 2 & 1), six quads
/// counter-clockwise seen from outside.
fn cube() -> (Vec<[f64; 3]>, Vec<[u32; 4]>) {
    let pos = (0..8).map(|i| [(i & 1) as f64, (i >> 1 & 1) as f64, (i >> 2 & 1) as f64]).collect();
    let quads = vec![[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    (pos, quads)
}

/// Fan triangulation (a, b, c), (a, c, d) of the cube's quads.
fn cube_triangles() -> Vec<[u32; 3]> {
    cube().1.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect()
}

/// A regular tetrahedron, counter-clockwise outward.
fn tetrahedron() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let pos = vec![[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
    let tris = vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
    (pos, tris)
}

/// An icosphere of radius `r` (icosahedron subdivided `level` times, midpoints pushed to the
/// sphere), counter-clockwise outward.
fn icosphere(level: usize, r: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<[f64; 3]> = [
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
        [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
        [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ]
    .to_vec();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
        [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
        [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    let unit = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / l, p[1] / l, p[2] / l]
    };
    for p in pos.iter_mut() {
        *p = unit(*p);
    }
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        for t in &tris {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
                m[k] = *mid.entry((a, b)).or_insert_with(|| {
                    let (pa, pb) = (pos[a as usize], pos[b as usize]);
                    pos.push(unit([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                    (pos.len() - 1) as u32
                });
            }
            next.extend([[t[0], m[0], m[2]], [t[1], m[1], m[0]], [t[2], m[2], m[1]], [m[0], m[1], m[2]]]);
        }
        tris = next;
    }
    (pos.into_iter().map(|p| p.map(|c| c * r)).collect(), tris)
}

/// The triangles as position triples, each rotated to start at its smallest corner, sorted:
/// equal for two meshes of the same oriented geometry whatever their vertex order.
fn geometry(m: &Mesh) -> Vec<[[i64; 3]; 3]> {
    let key = |p: [f64; 3]| p.map(|c| (c * 1e6).round() as i64);
    let mut out: Vec<[[i64; 3]; 3]> = m
        .triangles
        .iter()
        .map(|t| {
            let c = t.map(|i| key(m.positions[i as usize]));
            let r = (0..3).min_by_key(|&k| c[k]).unwrap();
            [c[r], c[(r + 1) % 3], c[(r + 2) % 3]]
        })
        .collect();
    out.sort();
    out
}

fn expected_geometry(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> Vec<[[i64; 3]; 3]> {
    geometry(&Mesh { positions: pos.to_vec(), triangles: tris.to_vec(), normals: None, colours: None, uvs: None })
}

fn assert_unit_or_zero(m: &Mesh) {
    for (v, n) in m.normals.as_ref().expect("normals").iter().enumerate() {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!(l == 0.0 || (l - 1.0).abs() < EXACT, "vertex {v}: normal {n:?} has length {l}");
    }
}

// ---------------------------------------------------------------------------------------
// Writers (by hand, from the format specifications)
// ---------------------------------------------------------------------------------------

fn obj_text(pos: &[[f64; 3]], faces: &[Vec<u32>]) -> String {
    let mut s = String::from("# test\no first\n");
    for p in pos {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for (k, f) in faces.iter().enumerate() {
        if k == faces.len() / 2 {
            s += "g second_half\nusemtl other\n"; // tobj splits models here; they must merge back
        }
        s += "f";
        for i in f {
            s += &format!(" {}", i + 1);
        }
        s += "\n";
    }
    s
}

#[derive(Clone, Copy)]
enum Ply {
    Ascii,
    Le,
    Be,
}

/// A PLY file with double positions, an extra vertex property, a uchar/int face list, and
/// an extra element, so the reader must skip what it does not use.
fn ply_bytes(pos: &[[f64; 3]], faces: &[Vec<u32>], enc: Ply) -> Vec<u8> {
    let name = match enc {
        Ply::Ascii => "ascii",
        Ply::Le => "binary_little_endian",
        Ply::Be => "binary_big_endian",
    };
    let mut out = format!(
        "ply\nformat {name} 1.0\ncomment written by the ylm-io tests\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nproperty uchar quality\n\
         element face {}\nproperty list uchar int vertex_indices\nproperty float weight\n\
         element extra 2\nproperty short a\nend_header\n",
        pos.len(),
        faces.len()
    )
    .into_bytes();
    let be = matches!(enc, Ply::Be);
    let f64b = |x: f64| if be { x.to_be_bytes() } else { x.to_le_bytes() };
    let i32b = |x: i32| if be { x.to_be_bytes() } else { x.to_le_bytes() };
    let f32b = |x: f32| if be { x.to_be_bytes() } else { x.to_le_bytes() };
    let i16b = |x: i16| if be { x.to_be_bytes() } else { x.to_le_bytes() };
    for p in pos {
        match enc {
            Ply::Ascii => out.extend(format!("{} {} {} 7\n", p[0], p[1], p[2]).bytes()),
            _ => {
                for c in p {
                    out.extend(f64b(*c));
                }
                out.push(7);
            }
        }
    }
    for f in faces {
        match enc {
            Ply::Ascii => {
                let idx: Vec<String> = f.iter().map(|i| i.to_string()).collect();
                out.extend(format!("{} {} 0.5\n", f.len(), idx.join(" ")).bytes());
            }
            _ => {
                out.push(f.len() as u8);
                for &i in f {
                    out.extend(i32b(i as i32));
                }
                out.extend(f32b(0.5));
            }
        }
    }
    for a in [3i16, -4] {
        match enc {
            Ply::Ascii => out.extend(format!("{a}\n").bytes()),
            _ => out.extend(i16b(a)),
        }
    }
    out
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn stl_ascii(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> Vec<u8> {
    let mut s = String::from("solid test\n");
    for t in tris {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for &i in t {
            let p = pos[i as usize];
            s += &format!("      vertex {:e} {:e} {:e}\n", p[0], p[1], p[2]);
        }
        s += "    endloop\n  endfacet\n";
    }
    s += "endsolid test\n";
    s.into_bytes()
}

/// Binary STL; the header starts with `solid` on purpose (as many exporters write it).
fn stl_binary(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> Vec<u8> {
    let mut out = vec![b' '; 80];
    out[..18].copy_from_slice(b"solid binary trap ");
    out.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        out.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
        for &i in t {
            out.extend(pos[i as usize].iter().flat_map(|&x| (x as f32).to_le_bytes()));
        }
        out.extend([0u8; 2]);
    }
    out
}

/// The buffer (positions f32, then u32 indices) and the glTF JSON referring to it through
/// `uri` (`None`: the GLB BIN chunk). `node` is the JSON of node 0 minus `mesh`.
fn gltf_parts(pos: &[[f64; 3]], tris: &[[u32; 3]], uri: Option<&str>, node: &str) -> (Vec<u8>, String) {
    let mut buf: Vec<u8> = pos.iter().flat_map(|p| p.iter().flat_map(|&x| (x as f32).to_le_bytes())).collect();
    let pbytes = buf.len();
    buf.extend(tris.iter().flat_map(|t| t.iter().flat_map(|i| i.to_le_bytes())));
    let ibytes = buf.len() - pbytes;
    let lo: Vec<String> = (0..3).map(|c| pos.iter().map(|p| p[c]).fold(f64::INFINITY, f64::min).to_string()).collect();
    let hi: Vec<String> = (0..3).map(|c| pos.iter().map(|p| p[c]).fold(f64::NEG_INFINITY, f64::max).to_string()).collect();
    let uri = uri.map_or(String::new(), |u| format!(",\"uri\":\"{u}\""));
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"mesh":0{node}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":4}},
                                  {{"attributes":{{"POSITION":0}},"mode":1}}]}}],
        "buffers":[{{"byteLength":{}{uri}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{pbytes}}},
                       {{"buffer":0,"byteOffset":{pbytes},"byteLength":{ibytes}}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":{},"type":"VEC3",
                       "min":[{}],"max":[{}]}},
                     {{"bufferView":1,"componentType":5125,"count":{},"type":"SCALAR"}}]}}"#,
        buf.len(),
        pos.len(),
        lo.join(","),
        hi.join(","),
        3 * tris.len()
    );
    (buf, json)
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

fn base64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn quads_as_faces(q: &[[u32; 4]]) -> Vec<Vec<u32>> {
    q.iter().map(|q| q.to_vec()).collect()
}

// ---------------------------------------------------------------------------------------
// Round trips
// ---------------------------------------------------------------------------------------

#[test]
fn obj_cube_round_trip_merges_groups_into_one_index_space() {
    let dir = temp_dir("mesh-obj");
    let (pos, quads) = cube();
    let p = write(&dir, "cube.obj", obj_text(&pos, &quads_as_faces(&quads)).as_bytes());
    let (m, w) = read_mesh(&p).unwrap();
    // The two groups share the cube's vertices: one index space, 8 vertices, not 12.
    assert_eq!(m.n_vertices(), 8, "{m:?}");
    assert_eq!(geometry(&m), expected_geometry(&pos, &cube_triangles()));
    assert!(w.is_empty(), "{:?}", w.messages());
    // Thürmer–Wüthrich: every corner normal of a cube is (p - centre)/|p - centre|.
    for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
        let d = p.map(|c| (c - 0.5) / (0.75f64).sqrt());
        for c in 0..3 {
            assert!((n[c] - d[c]).abs() < EXACT, "normal {n:?} at {p:?}, expected {d:?}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn angle_weighted_normals_do_not_depend_on_the_triangulation() {
    let (pos, quads) = cube();
    let other: Vec<[u32; 3]> = quads.iter().flat_map(|q| [[q[1], q[2], q[3]], [q[1], q[3], q[0]]]).collect();
    let a = Mesh::new(pos.clone(), cube_triangles(), None).unwrap().angle_weighted_normals().0;
    let b = Mesh::new(pos, other, None).unwrap().angle_weighted_normals().0;
    for (x, y) in a.iter().zip(&b) {
        for c in 0..3 {
            assert!((x[c] - y[c]).abs() < EXACT, "{x:?} vs {y:?}");
        }
    }
}

#[test]
fn obj_normals_kept_when_per_vertex_and_recomputed_when_per_corner() {
    let dir = temp_dir("mesh-obj-normals");
    let (pos, tris) = tetrahedron();
    // Per vertex: vn k belongs to v k, deliberately not the geometric normal (and unnormalised).
    let mut s = String::new();
    for p in &pos {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for p in &pos {
        s += &format!("vn {} {} {}\n", 2.0 * p[0], 2.0 * p[1], 0.0);
    }
    for t in &tris {
        s += &format!("f {0}//{0} {1}//{1} {2}//{2}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let (m, w) = read_mesh(write(&dir, "pv.obj", s.as_bytes())).unwrap();
    assert!(w.is_empty(), "{:?}", w.messages());
    for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
        let e = [p[0] / 2f64.sqrt(), p[1] / 2f64.sqrt(), 0.0];
        assert!((0..3).all(|c| (n[c] - e[c]).abs() < EXACT), "kept file normal {n:?}, expected {e:?}");
    }
    // Per corner (faceted): each face uses its own vn, so vertices have several normals.
    let mut s = String::new();
    for p in &pos {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for (k, t) in tris.iter().enumerate() {
        s += &format!("vn {k} 1 0\n");
        let n = k + 1;
        s += &format!("f {}//{n} {}//{n} {}//{n}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let (m, w) = read_mesh(write(&dir, "pc.obj", s.as_bytes())).unwrap();
    assert!(w.notes.iter().any(|n| n.contains("recomputed")), "{:?}", w.messages());
    for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
        // Regular tetrahedron centred at 0: the vertex normal is p/|p|.
        let e = p.map(|c| c / 3f64.sqrt());
        assert!((0..3).all(|c| (n[c] - e[c]).abs() < EXACT), "recomputed {n:?}, expected {e:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ply_ascii_binary_le_be_and_gzip_agree() {
    let dir = temp_dir("mesh-ply");
    let (pos, quads) = cube();
    let faces = quads_as_faces(&quads);
    let want = expected_geometry(&pos, &cube_triangles());
    let mut meshes = Vec::new();
    for (enc, name) in [(Ply::Ascii, "a.ply"), (Ply::Le, "le.ply"), (Ply::Be, "be.ply")] {
        let bytes = ply_bytes(&pos, &faces, enc);
        let (m, w) = read_mesh(write(&dir, name, &bytes)).unwrap();
        assert!(w.is_empty(), "{name}: {:?}", w.messages());
        assert_eq!(m.positions, pos, "{name}: PLY keeps the file's vertex order and values");
        assert_eq!(m.triangles, cube_triangles(), "{name}: fan triangulation (v0, vk, vk+1)");
        let (mg, _) = read_mesh(write(&dir, &format!("{name}.gz"), &gzip(&bytes))).unwrap();
        assert_eq!(mg, m, "{name}.gz");
        meshes.push(m);
    }
    assert_eq!(geometry(&meshes[0]), want);
    assert_eq!(meshes[0], meshes[1]);
    assert_eq!(meshes[1], meshes[2]);
    // gzip is found by its magic, whatever the name.
    let (m, _) = decode_mesh_named(&gzip(&ply_bytes(&pos, &faces, Ply::Le)), "noext", None).unwrap();
    assert_eq!(m, meshes[0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ply_reads_normals_and_float_positions() {
    let (pos, tris) = tetrahedron();
    let mut s = String::from(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\nelement face 4\n\
         property list uchar uint vertex_index\nend_header\n",
    );
    for p in &pos {
        s += &format!("{} {} {} 0 0 3\n", p[0], p[1], p[2]);
    }
    for t in &tris {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    let (m, _) = decode_mesh_named(s.as_bytes(), "t.ply", None).unwrap();
    assert_eq!(m.positions, pos);
    assert_eq!(m.normals.unwrap(), vec![[0.0, 0.0, 1.0]; 4], "file normals, normalised");
}

#[test]
fn stl_ascii_and_binary_agree() {
    let dir = temp_dir("mesh-stl");
    let (pos, tris) = icosphere(1, 2.0);
    // STL stores f32: use f32-exact positions so both encodings reproduce them exactly.
    let pos: Vec<[f64; 3]> = pos.iter().map(|p| p.map(|c| c as f32 as f64)).collect();
    // f32 positions in both (binary STL stores f32): compare after rounding to 1e-6.
    let (a, wa) = read_mesh(write(&dir, "a.stl", &stl_ascii(&pos, &tris))).unwrap();
    let (b, wb) = read_mesh(write(&dir, "b.stl", &stl_binary(&pos, &tris))).unwrap();
    assert!(wa.is_empty() && wb.is_empty(), "{:?} {:?}", wa.messages(), wb.messages());
    assert_eq!(a.n_vertices(), pos.len(), "corners welded into shared vertices");
    assert_eq!(geometry(&a), expected_geometry(&pos, &tris));
    assert_eq!(geometry(&b), geometry(&a));
    // Without the extension, the exact binary size identifies binary STL.
    let (c, _) = decode_mesh_named(&stl_binary(&pos, &tris), "blob", None).unwrap();
    assert_eq!(c, b);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gltf_json_glb_and_external_buffer_agree_with_node_transforms() {
    let dir = temp_dir("mesh-gltf");
    let (pos, tris) = tetrahedron();
    // Node 0: translate by (10, 0, 0) and mirror x (det < 0): winding must be flipped back.
    let node = r#","translation":[10,0,0],"scale":[-1,1,1]"#;
    let expect_pos: Vec<[f64; 3]> = pos.iter().map(|p| [10.0 - p[0], p[1], p[2]]).collect();
    let (buf, json_ext) = gltf_parts(&pos, &tris, Some("tet%20data.bin"), node);
    write(&dir, "tet data.bin", &buf);
    let (_, json_data) = gltf_parts(&pos, &tris, Some(&format!("data:application/octet-stream;base64,{}", base64(&buf))), node);
    let (_, json_bin) = gltf_parts(&pos, &tris, None, node);
    let mut meshes = Vec::new();
    for (name, bytes) in [
        ("ext.gltf", json_ext.into_bytes()),
        ("data.gltf", json_data.into_bytes()),
        ("bin.glb", glb(&json_bin, &buf)),
    ] {
        let (m, w) = read_mesh(write(&dir, name, &bytes)).unwrap();
        assert_eq!(m.positions, expect_pos, "{name}");
        assert!(w.notes.iter().any(|n| n.contains("not TRIANGLES")), "{name}: {:?}", w.messages());
        // Outward normals despite the mirror: n · (p - centre) > 0.
        for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
            let d = [p[0] - 10.0, p[1], p[2]];
            assert!(n[0] * d[0] + n[1] * d[1] + n[2] * d[2] > 0.99 * 3f64.sqrt(), "{name}: {n:?} at {p:?}");
        }
        meshes.push(m);
    }
    assert_eq!(meshes[0], meshes[1]);
    assert_eq!(meshes[1], meshes[2]);
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------
// Normals of a closed sphere-like mesh
// ---------------------------------------------------------------------------------------

/// Largest angle (rad) between the normals `read_mesh` gives a level-`level` icosphere,
/// written as binary PLY, and the exact sphere normal p/|p|; also checks they point out.
fn sphere_normal_error(dir: &Path, level: usize) -> f64 {
    let (pos, tris) = icosphere(level, 3.0);
    let faces: Vec<Vec<u32>> = tris.iter().map(|t| t.to_vec()).collect();
    let (m, w) = read_mesh(write(dir, &format!("s{level}.ply"), &ply_bytes(&pos, &faces, Ply::Le))).unwrap();
    assert!(w.is_empty(), "{:?}", w.messages());
    assert_unit_or_zero(&m);
    let mut worst = 0.0f64;
    for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let c = (n[0] * p[0] + n[1] * p[1] + n[2] * p[2]) / r;
        assert!(c > 0.0, "inward normal {n:?} at {p:?}");
        worst = worst.max(c.min(1.0).acos());
    }
    worst
}

/// On a general (irregular) vertex star the angle-weighted normal approximates the surface
/// normal to first order in the edge length h; only symmetric stars give O(h²). Icosphere
/// stars next to the subdivided original edges are not symmetric, so the worst error halves
/// with each subdivision (measured 1.04e-2, 5.2e-3, 2.6e-3 rad at levels 2, 3, 4): we ask
/// for a ratio below 0.6 per level, and at level 4 (2562 vertices, edges ≈ 0.06 rad) for an
/// absolute bound with a 1.5x margin over the measured value.
const SPHERE_NORMAL_ANGLE_L4: f64 = 4e-3;

#[test]
fn sphere_normals_point_outward_and_converge_to_the_analytic_normal() {
    let dir = temp_dir("mesh-sphere");
    let e: Vec<f64> = (2..=4).map(|l| sphere_normal_error(&dir, l)).collect();
    assert!(e[2] < SPHERE_NORMAL_ANGLE_L4, "level 4 worst angle {:e} rad", e[2]);
    for k in 0..2 {
        assert!(e[k + 1] < 0.6 * e[k], "not converging at first order: {e:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------
// Cleaning: degenerate, duplicate and opposite faces
// ---------------------------------------------------------------------------------------

#[test]
fn degenerate_faces_are_removed_and_duplicates_kept_without_nan() {
    // 0-1-2 a triangle; 3 on the segment 0-1 (collinear); 4 unused.
    let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.0, 0.0], [5.0, 5.0, 5.0]];
    let tris = vec![
        [0, 1, 2], // kept
        [0, 3, 1], // zero area (collinear)
        [2, 2, 1], // repeated index
        [1, 2, 0], // duplicate of 0 (same orientation, rotated)
        [0, 2, 1], // opposite of 0
    ];
    let mut m = Mesh::new(pos, tris, None).unwrap();
    let w = m.clean().unwrap();
    assert_eq!(
        w,
        MeshWarnings {
            degenerate_triangles: 2,
            duplicate_triangles: 1,
            opposite_triangles: 1,
            // Vertices 0, 1, 2: two faces up, one down → sum is not zero, no fallback needed.
            cancelled_normals: 0,
            unreferenced_vertices: 2, // 3 (only in a degenerate face) and 4
            ..Default::default()
        }
    );
    assert_eq!(m.triangles, vec![[0, 1, 2], [1, 2, 0], [0, 2, 1]]);
    assert_unit_or_zero(&m);
    let n = m.normals.as_ref().unwrap();
    assert_eq!(n[0], [0.0, 0.0, 1.0]);
    assert_eq!(n[3], [0.0; 3]);
    assert_eq!(n[4], [0.0; 3]);
    assert!(!w.messages().is_empty());
}

#[test]
fn cancelling_normals_fall_back_to_an_adjacent_face() {
    // A sheet made of a triangle and its reversed twin, plus a larger triangle facing +x
    // sharing vertex 0: at vertices 1 and 2 the sums cancel exactly.
    let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0], [0.0, -2.0, 0.0]];
    let tris = vec![[0, 1, 2], [0, 2, 1], [0, 4, 3]];
    let mut m = Mesh::new(pos, tris, None).unwrap();
    let w = m.clean().unwrap();
    assert_eq!(w.opposite_triangles, 1);
    assert_eq!(w.cancelled_normals, 2);
    let n = m.normals.as_ref().unwrap();
    // Ties (equal areas): the lowest index wins, triangle 0 (normal +z).
    assert_eq!(n[1], [0.0, 0.0, 1.0]);
    assert_eq!(n[2], [0.0, 0.0, 1.0]);
    // Vertex 0: the twins cancel, the remaining face (normal (-1, 0, 0)... from 0,4,3) decides.
    let e = [-1.0, 0.0, 0.0];
    assert!((0..3).all(|c| (n[0][c] - e[c]).abs() < EXACT), "{:?}", n[0]);
    assert_unit_or_zero(&m);
}

#[test]
fn zero_and_nan_file_normals_are_recomputed() {
    let (pos, tris) = tetrahedron();
    let normals = vec![[0.0; 3], [f64::NAN, 0.0, 0.0], [0.0, 0.0, 5.0], [1e-320, 0.0, 0.0]];
    let mut m = Mesh::new(pos, tris, Some(normals)).unwrap();
    let w = m.clean().unwrap();
    assert_eq!(w.replaced_file_normals, 2);
    assert_unit_or_zero(&m);
    let n = m.normals.unwrap();
    assert_eq!(n[2], [0.0, 0.0, 1.0]);
    assert_eq!(n[3], [1.0, 0.0, 0.0], "a subnormal but non-zero normal still has a direction");
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

#[test]
fn index_out_of_range_names_the_face_and_index() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n";
    let e = expect_err(decode_mesh_named(obj.as_bytes(), "x.obj", None));
    assert!(matches!(e, IoError::IndexOutOfRange { face: 1, index: 8, n_vertices: 3, .. }), "{e}");
    assert!(e.to_string().contains("face 1") && e.to_string().contains("vertex 8"), "{e}");

    let (pos, _) = cube();
    let faces = vec![vec![0, 1, 2], vec![3, 4, 5], vec![0, 1, 8]];
    for enc in [Ply::Ascii, Ply::Le, Ply::Be] {
        let e = expect_err(decode_mesh_named(&ply_bytes(&pos, &faces, enc), "x.ply", None));
        assert!(matches!(e, IoError::IndexOutOfRange { face: 2, index: 8, n_vertices: 8, .. }), "{e}");
    }
    let (p, t) = tetrahedron();
    let mut bad = t.clone();
    bad[3][1] = 4;
    let (buf, json) = gltf_parts(&p, &bad, None, "");
    let e = expect_err(decode_mesh_named(&glb(&json, &buf), "x.glb", None));
    assert!(matches!(e, IoError::IndexOutOfRange { face: 3, index: 4, n_vertices: 4, .. }), "{e}");

    let e = expect_err(Mesh::new(p, vec![[0, 1, 2], [0, 7, 1]], None));
    assert!(matches!(e, IoError::IndexOutOfRange { face: 1, index: 7, .. }), "{e}");
}

#[test]
fn non_finite_positions_name_the_vertex() {
    let obj = "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n";
    let e = expect_err(decode_mesh_named(obj.as_bytes(), "x.obj", None));
    assert!(matches!(e, IoError::NonFinitePosition { vertex: 1, .. }), "{e}");
    let mut pos = tetrahedron().0;
    pos[2][2] = f64::INFINITY;
    let faces = vec![vec![0, 1, 2]];
    let e = expect_err(decode_mesh_named(&ply_bytes(&pos, &faces, Ply::Be), "x.ply", None));
    assert!(matches!(e, IoError::NonFinitePosition { vertex: 2, .. }), "{e}");
    assert!(e.to_string().contains("vertex 2") && e.to_string().contains("inf"), "{e}");
}

#[test]
fn empty_meshes_are_errors() {
    for (name, bytes) in [
        ("empty.obj", b"# nothing\n".to_vec()),
        ("points.obj", b"v 0 0 0\nv 1 0 0\n".to_vec()),
        ("empty.ply", ply_bytes(&[], &[], Ply::Le)),
        ("cloud.ply", ply_bytes(&[[0.0; 3], [1.0; 3]], &[], Ply::Ascii)),
        ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n".to_vec()),
        ("empty.stl", stl_binary(&[], &[])),
    ] {
        let e = expect_err(decode_mesh_named(&bytes, name, None));
        assert!(matches!(e, IoError::EmptyMesh { .. }), "{name}: {e}");
    }
}

#[test]
fn unknown_format_and_file_errors() {
    let e = expect_err(decode_mesh_named(b"\x00\x01garbage", "mesh.xyz", None));
    assert!(matches!(e, IoError::UnknownMeshFormat { .. }), "{e}");
    assert!(e.to_string().contains("\"xyz\"") && e.to_string().contains("00 01"), "{e}");
    let e = expect_err(read_mesh("/nonexistent/ylm-io/mesh.obj"));
    assert!(matches!(e, IoError::File { .. }), "{e}");
    let dir = temp_dir("mesh-errors");
    let p = write(&dir, "bad.ply", b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n");
    let e = expect_err(read_mesh(&p));
    assert!(e.to_string().contains("bad.ply") && e.to_string().contains("'y'"), "{e}");
    // A truncated binary STL (a record missing) that does not start with "solid".
    let (pos, tris) = tetrahedron();
    let mut b = stl_binary(&pos, &tris);
    b[..5].copy_from_slice(b"HELLO");
    b.truncate(b.len() - 10);
    let e = expect_err(decode_mesh_named(&b, "x.stl", None));
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    // External glTF buffer missing.
    let (_, json) = gltf_parts(&pos, &tris, Some("missing.bin"), "");
    let e = expect_err(read_mesh(write(&dir, "m.gltf", json.as_bytes())));
    assert!(e.to_string().contains("missing.bin"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every prefix and many single-byte corruptions of a valid file of each format decode to
/// `Ok` or `Err` — never a panic, not even one caught by the readers' backstop (the panic
/// hook below sees those too).
#[test]
fn malformed_files_never_panic() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static PANICS: AtomicUsize = AtomicUsize::new(0);
    let me = std::thread::current().id();
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if std::thread::current().id() == me {
            PANICS.fetch_add(1, Ordering::SeqCst);
        }
        prev(info);
    }));

    let (pos, tris) = tetrahedron();
    let faces: Vec<Vec<u32>> = tris.iter().map(|t| t.to_vec()).collect();
    let (buf, json) = gltf_parts(&pos, &tris, None, "");
    let (_, json_data) = gltf_parts(&pos, &tris, Some(&format!("data:;base64,{}", base64(&buf))), "");
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("t.obj", obj_text(&pos, &faces).into_bytes()),
        ("t.ply", ply_bytes(&pos, &faces, Ply::Ascii)),
        ("t.ply", ply_bytes(&pos, &faces, Ply::Le)),
        ("t.ply", ply_bytes(&pos, &faces, Ply::Be)),
        ("t.ply.gz", gzip(&ply_bytes(&pos, &faces, Ply::Le))),
        ("t.stl", stl_ascii(&pos, &tris)),
        ("t.stl", stl_binary(&pos, &tris)),
        ("t.glb", glb(&json, &buf)),
        ("t.gltf", json_data.into_bytes()),
    ];
    let mut rng = Rng::new(RNG_SEED);
    let mut n = 0;
    for (name, bytes) in &files {
        for len in 0..bytes.len() {
            let _ = decode_mesh_named(&bytes[..len], name, None);
            n += 1;
        }
        for _ in 0..300 {
            let mut b = bytes.clone();
            let k = rng.below(b.len());
            b[k] = match rng.below(4) {
                0 => 0xff,
                1 => 0,
                2 => b'9',
                _ => rng.next_u64() as u8,
            };
            let _ = decode_mesh_named(&b, name, None);
            n += 1;
        }
    }
    let _ = std::panic::take_hook();
    assert_eq!(PANICS.load(Ordering::SeqCst), 0, "panics over {n} malformed inputs");
}

// ---------------------------------------------------------------------------------------
// Colours (module docs, "Colours")
// ---------------------------------------------------------------------------------------

/// The sRGB decoding (IEC 61966-2-1), written out here rather than taken from ylm-io.
fn srgb_decode(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn colours(m: &Mesh) -> &[[f64; 3]] {
    m.colours.as_deref().expect("the mesh has colours")
}

#[track_caller]
fn assert_colour(got: [f64; 3], want: [f64; 3], what: &str) {
    for c in 0..3 {
        assert!((got[c] - want[c]).abs() <= 1e-15, "{what}: colour {got:?}, expected {want:?}");
    }
}

/// Two unit squares side by side in z = 0 (x in [0, 1] and [1, 2]), sharing the edge x = 1.
const TWO_SQUARES: [[f64; 3]; 6] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]];

#[test]
fn obj_material_kd_becomes_angle_weighted_vertex_colour() {
    let dir = temp_dir("obj-mtl");
    write(&dir, "paint.mtl", b"newmtl red\nKd 0.9 0.1 0.05\n\nnewmtl white\nKd 1 1 1\nKa 20 20 20\n");
    // The left square is one quad, the right one two triangles fanned from either corner:
    // the colour must not depend on the triangulation (each right-angle corner weighs pi/2).
    for right in ["f 2 3 6\nf 2 6 5\n", "f 2 3 5\nf 3 6 5\n"] {
        let mut obj = String::from("mtllib paint.mtl\n");
        for p in TWO_SQUARES {
            obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        obj += &format!("usemtl red\nf 1 2 5 4\nusemtl white\n{right}");
        let (m, w) = read_mesh(write(&dir, "squares.obj", obj.as_bytes())).unwrap();
        assert!(w.is_empty(), "{:?}", w.messages());
        let c = colours(&m);
        let red = [0.9, 0.1, 0.05];
        let mid = [(0.9 + 1.0) / 2.0, (0.1 + 1.0) / 2.0, (0.05 + 1.0) / 2.0];
        // vertex order: tobj keeps each group's own vertices in first use order; find by position
        let at = |p: [f64; 3]| c[m.positions.iter().position(|q| *q == p).unwrap()];
        assert_colour(at([0.0, 0.0, 0.0]), red, "left edge");
        assert_colour(at([0.0, 1.0, 0.0]), red, "left edge");
        assert_colour(at([1.0, 0.0, 0.0]), mid, "shared edge");
        assert_colour(at([1.0, 1.0, 0.0]), mid, "shared edge");
        assert_colour(at([2.0, 0.0, 0.0]), [1.0; 3], "right edge");
        assert_colour(at([2.0, 1.0, 0.0]), [1.0; 3], "right edge");
    }
    // Faces without a material take DEFAULT_KD, with a note.
    let mut obj = String::from("mtllib paint.mtl\n");
    for p in TWO_SQUARES {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    obj += "f 2 3 6 5\nusemtl red\nf 1 2 5 4\n";
    let (m, w) = read_mesh(write(&dir, "partial.obj", obj.as_bytes())).unwrap();
    let at = |p: [f64; 3]| colours(&m)[m.positions.iter().position(|q| *q == p).unwrap()];
    assert_colour(at([2.0, 0.0, 0.0]), ylm_io::mesh::obj::DEFAULT_KD, "no material");
    assert!(w.messages().iter().any(|s| s.contains("2 OBJ triangles have no material colour")), "{:?}", w.messages());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn obj_without_a_readable_material_library_has_no_colours_and_says_why() {
    let dir = temp_dir("obj-no-mtl");
    let obj = "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n";
    let (m, w) = read_mesh(write(&dir, "t.obj", obj.as_bytes())).unwrap();
    assert_eq!(m.colours, None);
    assert!(w.messages().iter().any(|s| s.contains("missing.mtl")), "{:?}", w.messages());
    // From memory (no directory): the mesh is read, the library is not.
    let (m, w) = decode_mesh_named(obj.as_bytes(), "t.obj", None).unwrap();
    assert_eq!(m.colours, None);
    assert!(w.messages().iter().any(|s| s.contains("no directory")), "{:?}", w.messages());
    // No mtllib at all: no colours, no note.
    let (m, w) = decode_mesh_named(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "t.obj", None).unwrap();
    assert_eq!(m.colours, None);
    assert!(w.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn obj_vertex_colours_are_srgb_decoded_and_win_over_materials() {
    let obj = "v 0 0 0 0.5 0.25 1\nv 1 0 0 0 0.04 0.8\nv 0 1 0 1 1 1\nf 1 2 3\n";
    let (m, _) = decode_mesh_named(obj.as_bytes(), "t.obj", None).unwrap();
    let c = colours(&m);
    assert_colour(c[0], [0.5, 0.25, 1.0].map(srgb_decode), "vertex 0");
    assert_colour(c[1], [0.0, 0.04 / 12.92, srgb_decode(0.8)], "vertex 1");
    assert_colour(c[2], [1.0; 3], "vertex 2");
}

/// A PLY triangle with colour properties of type `ty` named `names`, values as written.
fn ply_coloured(ty: &str, names: [&str; 3], values: [[&str; 3]; 3]) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         property {ty} {}\nproperty {ty} {}\nproperty {ty} {}\nproperty uchar alpha\n\
         element face 1\nproperty list uchar int vertex_indices\nend_header\n",
        names[0], names[1], names[2]
    );
    for (p, c) in [[0, 0, 0], [1, 0, 0], [0, 1, 0]].iter().zip(values) {
        s += &format!("{} {} {} {} {} {} 7\n", p[0], p[1], p[2], c[0], c[1], c[2]);
    }
    s += "3 0 1 2\n";
    s.into_bytes()
}

#[test]
fn ply_colours_of_every_type_are_scaled_and_srgb_decoded() {
    let rgb = ["red", "green", "blue"];
    let (m, _) = decode_mesh_named(&ply_coloured("uchar", rgb, [["255", "128", "0"], ["10", "20", "30"], ["1", "2", "3"]]), "t.ply", None).unwrap();
    assert_colour(colours(&m)[0], [1.0, srgb_decode(128.0 / 255.0), 0.0], "uchar");
    assert_colour(colours(&m)[1], [10.0, 20.0, 30.0].map(|v| srgb_decode(v / 255.0)), "uchar");
    let (m, _) = decode_mesh_named(&ply_coloured("ushort", ["diffuse_red", "diffuse_green", "diffuse_blue"], [["65535", "32768", "0"], ["0", "0", "0"], ["1", "1", "1"]]), "t.ply", None).unwrap();
    assert_colour(colours(&m)[0], [1.0, srgb_decode(32768.0 / 65535.0), 0.0], "ushort diffuse_*");
    let (m, _) = decode_mesh_named(&ply_coloured("float", rgb, [["0.5", "0.25", "1"], ["0", "0", "0"], ["0", "0", "0"]]), "t.ply", None).unwrap();
    assert_colour(colours(&m)[0], [0.5f32 as f64, 0.25, 1.0].map(srgb_decode), "float");
    // Binary files read the same colours (the existing writer has no colours: none here).
    let (m, _) = decode_mesh_named(&ply_bytes(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[vec![0, 1, 2]], Ply::Le), "t.ply", None).unwrap();
    assert_eq!(m.colours, None);
    // Only two of the three channels: no colours.
    let two = String::from_utf8(ply_coloured("uchar", rgb, [["1", "2", "3"]; 3])).unwrap().replace("property uchar blue\n", "property uchar bleu\n");
    let (m, _) = decode_mesh_named(two.as_bytes(), "t.ply", None).unwrap();
    assert_eq!(m.colours, None);
}

#[test]
fn bad_colours_name_the_vertex() {
    let e = expect_err(decode_mesh_named(&ply_coloured("float", ["red", "green", "blue"], [["0", "0", "0"], ["0.5", "-0.25", "0"], ["0", "0", "0"]]), "t.ply", None));
    assert!(matches!(e, IoError::BadColour { vertex: 1, .. }), "{e}");
    assert!(e.to_string().contains("vertex 1") && e.to_string().contains(">= 0"), "{e}");
    let e = expect_err(decode_mesh_named(&ply_coloured("float", ["red", "green", "blue"], [["0", "0", "0"], ["0", "0", "0"], ["1e39", "0", "0"]]), "t.ply", None));
    assert!(matches!(e, IoError::BadColour { vertex: 2, .. }), "{e} (1e39 is infinite in a PLY float)");
    let e = expect_err(Mesh::new(TWO_SQUARES.to_vec(), vec![[0, 1, 4]], None).unwrap().with_colours(vec![[f64::NAN, 0.0, 0.0]; 6]));
    assert!(matches!(e, IoError::BadColour { vertex: 0, .. }), "{e}");
    let m = Mesh::new(TWO_SQUARES[..3].to_vec(), vec![[0, 1, 3]], None);
    assert!(m.is_err(), "index 3 of 3 vertices");
    let m = Mesh::new(TWO_SQUARES.to_vec(), vec![[0, 1, 4]], None).unwrap();
    let e = expect_err(m.clone().with_colours(vec![[1.0; 3]; 5]));
    assert!(matches!(e, IoError::ShapeMismatch { expected: 6, got: 5, .. }), "{e}");
    let e = expect_err(m.clone().with_colours(vec![[1.0, 1.0, f64::INFINITY]; 6]));
    assert!(matches!(e, IoError::BadColour { vertex: 0, .. }), "{e}");
    assert_eq!(m.with_colours(vec![[0.5; 3]; 6]).unwrap().colours, Some(vec![[0.5; 3]; 6]));
}

#[test]
fn gltf_colour_is_base_colour_factor_times_colour_0() {
    // Primitive 0: material 0 (factor 0.5, 0.25, 1) and COLOR_0 as normalised u8 VEC4;
    // primitive 1: no material, no COLOR_0 (the default material: colour 1).
    let pos: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let mut buf: Vec<u8> = pos.iter().flat_map(|p| p.iter().flat_map(|x| x.to_le_bytes())).collect();
    let colour_u8: [[u8; 4]; 3] = [[255, 0, 51, 7], [102, 204, 255, 7], [0, 0, 0, 7]];
    buf.extend(colour_u8.iter().flatten());
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"COLOR_0":1}},"material":0}},
                                  {{"attributes":{{"POSITION":0}}}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.5,0.25,1.0,0.5]}}}}],
        "buffers":[{{"byteLength":{}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":12}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5121,"normalized":true,"count":3,"type":"VEC4"}}]}}"#,
        buf.len()
    );
    let (m, _) = decode_mesh_named(&glb(&json, &buf), "t.glb", None).unwrap();
    let c = colours(&m);
    assert_eq!(c.len(), 6);
    let f = [0.5, 0.25, 1.0];
    for (v, k) in colour_u8.iter().enumerate() {
        assert_colour(c[v], [0, 1, 2].map(|i| f[i] * k[i] as f64 / 255.0), "primitive 0 (linear: no sRGB decoding)");
    }
    for v in 3..6 {
        assert_colour(c[v], [1.0; 3], "primitive 1 (default material)");
    }
    // Without materials or COLOR_0 there are no colours.
    let (b, j) = gltf_parts(&[TWO_SQUARES[0], TWO_SQUARES[1], TWO_SQUARES[3]], &[[0, 1, 2]], None, "");
    let (m, _) = decode_mesh_named(&glb(&j, &b), "t.glb", None).unwrap();
    assert_eq!(m.colours, None);
}

/// `ReadOptions::colours` overrides each source's usual encoding: `Linear` takes the
/// values as written, `Srgb` decodes them, in every format; `Auto` is the table.
#[test]
fn the_colour_encoding_can_be_overridden_for_files_that_break_their_formats_convention() {
    let with = |enc: ColourEncoding| ReadOptions { colours: enc };
    // PLY (sRGB by default): linear keeps k/255
    let ply = ply_coloured("uchar", ["red", "green", "blue"], [["255", "128", "0"], ["10", "20", "30"], ["1", "2", "3"]]);
    let (m, _) = decode_mesh_named_with(&ply, "t.ply", None, &with(ColourEncoding::Linear)).unwrap();
    assert_colour(colours(&m)[0], [1.0, 128.0 / 255.0, 0.0], "PLY as linear");
    let (a, _) = decode_mesh_named_with(&ply, "t.ply", None, &with(ColourEncoding::Auto)).unwrap();
    let (b, _) = decode_mesh_named_with(&ply, "t.ply", None, &with(ColourEncoding::Srgb)).unwrap();
    assert_eq!(a.colours, b.colours, "auto is sRGB for PLY");
    // OBJ vertex colours (sRGB by default) as linear
    let obj = "v 0 0 0 0.5 0.25 1\nv 1 0 0 0 0.04 0.8\nv 0 1 0 1 1 1\nf 1 2 3\n";
    let (m, _) = decode_mesh_named_with(obj.as_bytes(), "t.obj", None, &with(ColourEncoding::Linear)).unwrap();
    assert_colour(colours(&m)[1], [0.0, 0.04, 0.8], "OBJ v colours as linear");
    // OBJ Kd (linear by default) as sRGB: decoded per face before the seam's mean
    let dir = temp_dir("obj-mtl-srgb");
    write(&dir, "paint.mtl", b"newmtl red\nKd 0.9 0.1 0.05\nnewmtl white\nKd 1 1 1\n");
    let mut obj = String::from("mtllib paint.mtl\n");
    for p in TWO_SQUARES {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    obj += "usemtl red\nf 1 2 5 4\nusemtl white\nf 2 3 6 5\n";
    let path = write(&dir, "squares.obj", obj.as_bytes());
    let (m, _) = read_mesh_with(&path, &with(ColourEncoding::Srgb)).unwrap();
    let at = |p: [f64; 3]| colours(&m)[m.positions.iter().position(|q| *q == p).unwrap()];
    let red = [0.9, 0.1, 0.05].map(srgb_decode);
    assert_colour(at([0.0, 0.0, 0.0]), red, "Kd as sRGB");
    assert_colour(at([1.0, 0.0, 0.0]), red.map(|r| (r + 1.0) / 2.0), "the seam: the mean of the decoded colours");
    assert_eq!(read_mesh_with(&path, &with(ColourEncoding::Linear)).unwrap().0.colours, read_mesh(&path).unwrap().0.colours, "auto is linear for Kd");
    std::fs::remove_dir_all(&dir).unwrap();
    // glTF (linear by default) as sRGB: factor and COLOR_0 each decoded
    let pos: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let mut buf: Vec<u8> = pos.iter().flat_map(|p| p.iter().flat_map(|x| x.to_le_bytes())).collect();
    buf.extend([255u8, 0, 51, 7, 102, 204, 255, 7, 0, 0, 0, 7]);
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"COLOR_0":1}},"material":0}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.5,0.25,1.0,1.0]}}}}],"buffers":[{{"byteLength":{}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":12}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5121,"normalized":true,"count":3,"type":"VEC4"}}]}}"#,
        buf.len()
    );
    let (m, _) = decode_mesh_named_with(&glb(&json, &buf), "t.glb", None, &with(ColourEncoding::Srgb)).unwrap();
    let f = [0.5, 0.25, 1.0].map(srgb_decode);
    assert_colour(colours(&m)[1], [0, 1, 2].map(|i| f[i] * srgb_decode([102.0, 204.0, 255.0][i] / 255.0)), "glTF as sRGB");
    assert_eq!("linear".parse::<ColourEncoding>(), Ok(ColourEncoding::Linear));
    assert!("sRGB".parse::<ColourEncoding>().unwrap_err().contains("\"srgb\""));
}

#[test]
fn cleaning_keeps_colours_with_their_vertices() {
    let dir = temp_dir("colour-clean");
    // A degenerate triangle (repeated vertex) is removed; the colours stay one per vertex.
    let ply = String::from_utf8(ply_coloured("uchar", ["red", "green", "blue"], [["255", "0", "0"], ["0", "255", "0"], ["0", "0", "255"]]))
        .unwrap()
        .replace("element face 1", "element face 2")
        + "3 0 0 1\n";
    let (m, w) = read_mesh(write(&dir, "t.ply", ply.as_bytes())).unwrap();
    assert_eq!(w.degenerate_triangles, 1);
    assert_eq!(m.n_triangles(), 1);
    assert_eq!(colours(&m), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------
// Texture coordinates
// ---------------------------------------------------------------------------------------

/// OBJ `vt` stay per corner: the unit cube unfolded as a cross has 14 coordinates for its
/// 8 vertices, and each seam vertex keeps one position (8 vertices) while its faces give it
/// different (u, v). The coordinates read back exactly as written (binary fractions).
#[test]
fn obj_texture_coordinates_are_per_corner_so_seams_keep_one_vertex() {
    let (pos, quads) = cube();
    // per quad corner: (u, v) = (column, row) / 4 of a 4 × 4 grid, distinct per face
    let mut text = String::new();
    for p in &pos {
        text += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    let mut want: Vec<[[f64; 2]; 4]> = Vec::new();
    for (f, _) in quads.iter().enumerate() {
        let (u0, v0) = ((f % 3) as f64 * 0.25, (f / 3) as f64 * 0.25);
        let c = [[u0, v0], [u0 + 0.25, v0], [u0 + 0.25, v0 + 0.25], [u0, v0 + 0.25]];
        for uv in c {
            text += &format!("vt {} {}\n", uv[0], uv[1]);
        }
        want.push(c);
    }
    for (f, q) in quads.iter().enumerate() {
        text += "f";
        for (k, v) in q.iter().enumerate() {
            text += &format!(" {}/{}", v + 1, 4 * f + k + 1);
        }
        text += "\n";
    }
    let (m, w) = decode_mesh_named(text.as_bytes(), "cube.obj", None).unwrap();
    assert_eq!(m.n_vertices(), 8, "seams must not split vertices");
    let uv = m.uvs.as_ref().expect("uvs");
    assert_eq!(uv.triangles.len(), m.n_triangles());
    assert_eq!(uv.coords.len(), 24);
    // each triangle's corners map to the quad corners they came from (tobj fans (0, k, k+1))
    for (t, (tri, uvt)) in m.triangles.iter().zip(&uv.triangles).enumerate() {
        let (f, k) = (t / 2, t % 2 + 1);
        let q = quads[f];
        // (tobj renumbers vertices in order of first use: compare positions)
        assert_eq!(tri.map(|i| m.positions[i as usize]), [q[0], q[k], q[k + 1]].map(|i| pos[i as usize]), "triangle {t}");
        let got = uv.corners(t);
        assert_eq!(got, [want[f][0], want[f][k], want[f][k + 1]], "triangle {t}");
        assert_eq!(*uvt, [4 * f as u32, (4 * f + k) as u32, (4 * f + k + 1) as u32]);
    }
    assert!(w.is_empty(), "{:?}", w.messages());
    // faces without vt: no layer, a note
    let partial = text.replacen("/1 ", " ", 1).replacen("/2 ", " ", 1).replacen("/3 ", " ", 1).replacen("/4\n", "\n", 1);
    let (m, w) = decode_mesh_named(partial.as_bytes(), "cube.obj", None).unwrap();
    assert_eq!(m.uvs, None);
    assert!(w.notes.iter().any(|n| n.contains("vt")), "{:?}", w.notes);
}

/// PLY `u v` (and the other names) and glTF `TEXCOORD_0` are per vertex; glTF's v runs down
/// and is read as 1 − v. Normalised u16 coordinates scale by 65535.
#[test]
fn ply_and_gltf_texture_coordinates_per_vertex_with_gltf_v_flipped() {
    let pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let uvs = [[0.125, 0.25], [0.75, 0.5], [0.0, 1.0]];
    for names in [["u", "v"], ["s", "t"], ["texture_u", "texture_v"]] {
        let mut ply = format!(
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float {}\nproperty float {}\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            names[0], names[1]
        );
        for (p, t) in pos.iter().zip(&uvs) {
            ply += &format!("{} {} {} {} {}\n", p[0], p[1], p[2], t[0], t[1]);
        }
        ply += "3 0 1 2\n";
        let (m, _) = decode_mesh_named(ply.as_bytes(), "t.ply", None).unwrap();
        let uv = m.uvs.expect("uvs");
        assert_eq!(uv.coords, uvs.to_vec(), "{names:?}");
        assert_eq!(uv.triangles, vec![[0, 1, 2]]);
    }
    // glTF: FLOAT in primitive 0, normalised UNSIGNED_SHORT in primitive 1
    let mut buf: Vec<u8> = pos.iter().flat_map(|p| p.iter().flat_map(|&x| (x as f32).to_le_bytes())).collect();
    buf.extend(uvs.iter().flat_map(|t| t.iter().flat_map(|&x| (x as f32).to_le_bytes())));
    let u16s: [[u16; 2]; 3] = [[0, 65535], [13107, 0], [65535, 32768]];
    buf.extend(u16s.iter().flat_map(|t| t.iter().flat_map(|x| x.to_le_bytes())));
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}}}},
                                  {{"attributes":{{"POSITION":0,"TEXCOORD_0":2}}}}]}}],
        "buffers":[{{"byteLength":{}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}},
                       {{"buffer":0,"byteOffset":60,"byteLength":12}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}},
                     {{"bufferView":2,"componentType":5123,"normalized":true,"count":3,"type":"VEC2"}}]}}"#,
        buf.len()
    );
    let (m, _) = decode_mesh_named(&glb(&json, &buf), "t.glb", None).unwrap();
    let uv = m.uvs.expect("uvs");
    assert_eq!(uv.triangles, vec![[0, 1, 2], [3, 4, 5]]);
    for (k, t) in uvs.iter().enumerate() {
        assert_eq!(uv.coords[k], [t[0], 1.0 - t[1]], "float vertex {k}");
    }
    for (k, t) in u16s.iter().enumerate() {
        let want = [t[0] as f64 / 65535.0, 1.0 - t[1] as f64 / 65535.0];
        assert_eq!(uv.coords[3 + k], want, "u16 vertex {k}");
    }
    // a primitive without TEXCOORD_0: none, with a note
    let json2 = json.replacen(r#","TEXCOORD_0":2"#, "", 1);
    let (m, w) = decode_mesh_named(&glb(&json2, &buf), "t.glb", None).unwrap();
    assert_eq!(m.uvs, None);
    assert!(w.notes.iter().any(|n| n.contains("TEXCOORD_0")), "{:?}", w.notes);
}

/// Cleaning drops the corner indices of degenerate triangles with them; bad layers are
/// errors naming the triangle or coordinate.
#[test]
fn cleaning_keeps_uvs_with_their_triangles_and_bad_layers_are_errors() {
    use ylm_io::mesh::UvLayer;
    let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0]];
    // triangle 1 is degenerate (collinear)
    let tris = vec![[0, 1, 2], [0, 1, 3], [1, 3, 2]];
    let layer = UvLayer { coords: vec![[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [1.0, 0.0]], triangles: vec![[0, 1, 2], [3, 3, 3], [1, 3, 2]] };
    let mut m = Mesh::new(pos.clone(), tris.clone(), None).unwrap().with_uvs(layer.clone()).unwrap();
    let w = m.clean().unwrap();
    assert_eq!(w.degenerate_triangles, 1);
    assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
    assert_eq!(m.uvs.as_ref().unwrap().triangles, vec![[0, 1, 2], [1, 3, 2]]);
    let base = Mesh::new(pos, tris, None).unwrap();
    let short = UvLayer { triangles: layer.triangles[..2].to_vec(), ..layer.clone() };
    let e = base.clone().with_uvs(short).unwrap_err();
    assert!(matches!(e, IoError::BadUv { .. }) && e.to_string().contains("2 triangles"), "{e}");
    let mut past = layer.clone();
    past.triangles[2] = [1, 4, 2];
    let e = base.clone().with_uvs(past).unwrap_err();
    assert!(e.to_string().contains("triangle 2") && e.to_string().contains("4 coordinates"), "{e}");
    let mut nan = layer;
    nan.coords[3] = [f64::NAN, 0.0];
    let e = base.with_uvs(nan).unwrap_err();
    assert!(e.to_string().contains("coordinate 3"), "{e}");
}
