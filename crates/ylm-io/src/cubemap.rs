//! Cube maps stored as six face files in one directory.
//!
//! The faces are found by name and stacked, in OpenGL order +x, −x, +y, −y, +z, −z, into
//! one image of shape (6N, N, C): a vertical strip, the layout `vstrip` of
//! `ylm_core::envmap` (docs/CONVENTIONS.md, "Environment maps"), which reads each face as
//! the OpenGL / Direct3D table has it (+z is the front). The names recognised, compared
//! without case and without extension (any image format of [`crate::read_image`]):
//!
//! | +x | −x | +y | −y | +z | −z | used by |
//! |----|----|----|----|----|----|---------|
//! | `px` | `nx` | `py` | `ny` | `pz` | `nz` | three.js examples, Babylon.js |
//! | `posx` | `negx` | `posy` | `negy` | `posz` | `negz` | Humus, cmft |
//! | `right` | `left` | `top` | `bottom` | `front` | `back` | LearnOpenGL |
//!
//! A stem may carry a prefix before a final `_`, `-` or `.` (e.g. `sky_px.hdr`), as long as
//! exactly one file matches each face.

use crate::{read_image, Image, IoError};
use std::path::{Path, PathBuf};

/// The accepted face names, one row per naming scheme, faces in OpenGL order.
pub const FACE_NAMES: [[&str; 6]; 3] = [
    ["px", "nx", "py", "ny", "pz", "nz"],
    ["posx", "negx", "posy", "negy", "posz", "negz"],
    ["right", "left", "top", "bottom", "front", "back"],
];

/// Which face (OpenGL order index) a file stem names, if any.
fn face_of(stem: &str) -> Option<usize> {
    let s = stem.to_ascii_lowercase();
    let tail = s.rsplit(['_', '-', '.']).next().unwrap_or(&s);
    FACE_NAMES.iter().find_map(|names| names.iter().position(|n| *n == tail))
}

/// The six face files of a directory, in OpenGL order.
///
/// # Errors
/// [`IoError::File`] if the directory cannot be listed; [`IoError::CubeFaces`] when a face
/// is missing or named twice.
pub fn find_faces(dir: &Path) -> Result<[PathBuf; 6], IoError> {
    let entries = std::fs::read_dir(dir).map_err(|source| IoError::File { action: "list", path: dir.to_path_buf(), source })?;
    let mut found: [Vec<PathBuf>; 6] = Default::default();
    for e in entries {
        let e = e.map_err(|source| IoError::File { action: "list", path: dir.to_path_buf(), source })?;
        let p = e.path();
        if !p.is_file() {
            continue;
        }
        if let Some(f) = p.file_stem().and_then(|s| s.to_str()).and_then(face_of) {
            found[f].push(p);
        }
    }
    let label = ["+x", "-x", "+y", "-y", "+z", "-z"];
    let mut out: [PathBuf; 6] = Default::default();
    for (f, paths) in found.iter_mut().enumerate() {
        paths.sort();
        match paths.len() {
            1 => out[f] = paths.pop().expect("one"),
            0 => {
                return Err(IoError::CubeFaces {
                    dir: dir.to_path_buf(),
                    message: format!(
                        "no file for face {} (expected a name ending in {}, {} or {}, e.g. {}.hdr)",
                        label[f], FACE_NAMES[0][f], FACE_NAMES[1][f], FACE_NAMES[2][f], FACE_NAMES[0][f]
                    ),
                })
            }
            _ => {
                let names: Vec<String> = paths.iter().map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()).collect();
                return Err(IoError::CubeFaces { dir: dir.to_path_buf(), message: format!("face {} is named by {} files: {}", label[f], names.len(), names.join(", ")) });
            }
        }
    }
    Ok(out)
}

/// Stack six equal square faces (OpenGL order) into one vertical strip (6N, N, C).
///
/// # Errors
/// [`IoError::CubeFaces`] naming the first face whose size or channel count differs, or a
/// face that is not square.
pub fn stack_faces(dir: &Path, faces: [Image; 6]) -> Result<Image, IoError> {
    let (n, c) = (faces[0].width, faces[0].channels);
    let label = ["+x", "-x", "+y", "-y", "+z", "-z"];
    for (f, img) in faces.iter().enumerate() {
        if img.width != img.height || img.width != n || img.channels != c {
            return Err(IoError::CubeFaces {
                dir: dir.to_path_buf(),
                message: format!(
                    "face {} is {} × {} with {} channel(s); expected square faces all of the size and channels of face +x ({n} × {n}, {c})",
                    label[f], img.width, img.height, img.channels
                ),
            });
        }
    }
    let mut data = Vec::with_capacity(6 * n * n * c);
    for img in &faces {
        data.extend_from_slice(&img.data);
    }
    Ok(Image { width: n, height: 6 * n, channels: c, data })
}

/// Read a directory of six face files into one vertical strip (6N, N, C), faces in OpenGL
/// order (see the module docs for the names).
///
/// # Errors
/// As [`find_faces`], [`crate::read_image`] for each face, and [`stack_faces`].
pub fn read_faces(dir: &Path) -> Result<Image, IoError> {
    let paths = find_faces(dir)?;
    let mut faces: Vec<Image> = Vec::with_capacity(6);
    for p in &paths {
        faces.push(read_image(p)?);
    }
    let faces: [Image; 6] = faces.try_into().map_err(|_| IoError::CubeFaces { dir: dir.to_path_buf(), message: "expected six faces".into() })?;
    stack_faces(dir, faces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_names() {
        assert_eq!(face_of("px"), Some(0));
        assert_eq!(face_of("NegZ"), Some(5));
        assert_eq!(face_of("sky_bottom"), Some(3));
        assert_eq!(face_of("studio-front"), Some(4));
        assert_eq!(face_of("preview"), None);
        assert_eq!(face_of("pxx"), None);
    }

    #[test]
    fn reads_and_stacks_six_files_in_opengl_order() {
        let dir = std::env::temp_dir().join(format!("ylm-cubemap-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (f, name) in FACE_NAMES[2].iter().enumerate() {
            let img = Image { width: 2, height: 2, channels: 3, data: vec![f as f32; 12] };
            std::fs::write(dir.join(format!("{name}.pfm")), crate::pfm::encode(&img).unwrap()).unwrap();
        }
        std::fs::write(dir.join("notes.txt"), b"not a face").unwrap();
        let strip = read_faces(&dir).unwrap();
        assert_eq!((strip.width, strip.height, strip.channels), (2, 12, 3));
        for f in 0..6 {
            assert!(strip.data[f * 12..(f + 1) * 12].iter().all(|&v| v == f as f32));
        }
        // a second +x and a missing −z are clear errors
        std::fs::copy(dir.join("right.pfm"), dir.join("px.pfm")).unwrap();
        assert!(read_faces(&dir).unwrap_err().to_string().contains("face +x is named by 2 files"));
        std::fs::remove_file(dir.join("px.pfm")).unwrap();
        std::fs::remove_file(dir.join("back.pfm")).unwrap();
        assert!(read_faces(&dir).unwrap_err().to_string().contains("no file for face -z"));
        // a face of another size
        let small = Image { width: 1, height: 1, channels: 3, data: vec![0.0; 3] };
        std::fs::write(dir.join("back.pfm"), crate::pfm::encode(&small).unwrap()).unwrap();
        assert!(read_faces(&dir).unwrap_err().to_string().contains("face -z is 1 × 1"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
