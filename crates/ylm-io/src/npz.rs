//! NumPy `.npz` archives: several named `.npy` arrays in one ZIP file.
//!
//! # File layout
//!
//! A ZIP archive (PKWARE APPNOTE) whose members are `NAME.npy` files in the format of
//! [`crate::npy`]. [`NpzWriter`] stores them uncompressed, as `numpy.savez` does (ZIP64
//! records where a member exceeds 4 GiB, as `numpy` does with `force_zip64`), so
//! `np.load(path)["NAME"]` reads each array; strings come back as 0-d `'<U{k}'` arrays
//! (`str(f["conventions"])`). [`read`] accepts both `numpy.savez` (stored) and
//! `numpy.savez_compressed` (deflate) archives.
//!
//! The ZIP container is the `zip` crate's; only the member contents are ours.
//!
//! # References
//! 1. NumPy, `numpy.savez` / `numpy.lib.npyio.NpzFile`.
//! 2. PKWARE, "APPNOTE.TXT — .ZIP File Format Specification", 6.3.

use std::io::{Cursor, Read, Write};
use std::path::Path;

use crate::npy::{self, Element, NpyArray};
use crate::IoError;

const FORMAT: &str = "NPZ";

/// Builds a `.npz` archive in memory, member by member, then writes it atomically.
///
/// ```
/// let mut npz = ylm_io::npz::NpzWriter::new();
/// npz.add("transfer", &[2, 4], &[0.0f64; 8]).unwrap();
/// npz.add("l_max", &[], &[1i64]).unwrap();
/// npz.add_str("conventions", "{}").unwrap();
/// let bytes = npz.to_bytes().unwrap();
/// let back = ylm_io::npz::decode(&bytes).unwrap();
/// assert_eq!(back.names(), ["transfer", "l_max", "conventions"]);
/// assert_eq!(back.get("transfer").unwrap().shape, [2, 4]);
/// ```
#[derive(Debug, Default, Clone)]
pub struct NpzWriter {
    /// (name without `.npy`, encoded `.npy` bytes), in insertion order.
    members: Vec<(String, Vec<u8>)>,
}

impl NpzWriter {
    /// An empty archive.
    pub fn new() -> NpzWriter {
        NpzWriter::default()
    }

    /// Add the array `data` of `shape` (C order) as member `name` (`name.npy`).
    ///
    /// # Errors
    /// [`IoError::ShapeMismatch`] from [`npy::encode`]; [`IoError::Corrupt`] for an empty
    /// or repeated name, or one with a path separator.
    pub fn add<T: Element>(&mut self, name: &str, shape: &[usize], data: &[T]) -> Result<&mut Self, IoError> {
        self.check_name(name)?;
        let bytes = npy::encode(shape, data)?;
        self.members.push((name.to_string(), bytes));
        Ok(self)
    }

    /// Add `text` as a 0-d string member (see [`npy::encode_str`]).
    ///
    /// # Errors
    /// As [`NpzWriter::add`] for the name.
    pub fn add_str(&mut self, name: &str, text: &str) -> Result<&mut Self, IoError> {
        self.check_name(name)?;
        self.members.push((name.to_string(), npy::encode_str(text)));
        Ok(self)
    }

    fn check_name(&self, name: &str) -> Result<(), IoError> {
        let problem = if name.is_empty() {
            Some("an empty name")
        } else if name.contains('/') || name.contains('\\') {
            Some("a path separator")
        } else if self.members.iter().any(|(n, _)| n == name) {
            Some("a name already used")
        } else {
            None
        };
        match problem {
            Some(p) => Err(IoError::Corrupt {
                format: FORMAT,
                location: format!("member {name:?}"),
                message: format!("expected a new, non-empty name without '/', found {p}"),
            }),
            None => Ok(()),
        }
    }

    /// The archive's bytes.
    ///
    /// # Errors
    /// [`IoError::Corrupt`] if the ZIP writer fails (it writes to memory, so only for
    /// members beyond ZIP64's limits).
    pub fn to_bytes(&self) -> Result<Vec<u8>, IoError> {
        let zip_err = |e: zip::result::ZipError| IoError::Corrupt {
            format: FORMAT,
            location: "the ZIP container".into(),
            message: e.to_string(),
        };
        let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
        for (name, bytes) in &self.members {
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored)
                .large_file(bytes.len() as u64 >= u32::MAX as u64);
            zip.start_file(format!("{name}.npy"), opts).map_err(zip_err)?;
            zip.write_all(bytes).map_err(|e| zip_err(e.into()))?;
        }
        Ok(zip.finish().map_err(zip_err)?.into_inner())
    }

    /// Write the archive with [`crate::write_atomic`]: the file is the complete archive or
    /// absent (or the old file).
    ///
    /// # Errors
    /// [`NpzWriter::to_bytes`]'s, or [`IoError::File`].
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        crate::write_atomic(path, &self.to_bytes()?)
    }
}

/// The arrays of a `.npz` archive, in archive order.
#[derive(Debug, Clone, PartialEq)]
pub struct Npz {
    /// (name without `.npy`, array).
    pub arrays: Vec<(String, NpyArray)>,
}

impl Npz {
    /// The member names, without `.npy`.
    pub fn names(&self) -> Vec<&str> {
        self.arrays.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// The array called `name`, if present.
    pub fn get(&self, name: &str) -> Option<&NpyArray> {
        self.arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a)
    }

    /// The array called `name`, or [`IoError::Corrupt`] naming what the archive holds.
    ///
    /// # Errors
    /// [`IoError::Corrupt`] when `name` is missing.
    pub fn require(&self, name: &str) -> Result<&NpyArray, IoError> {
        self.get(name).ok_or_else(|| IoError::Corrupt {
            format: FORMAT,
            location: "the member list".into(),
            message: format!("expected an array {name:?}, found only {:?}", self.names()),
        })
    }
}

/// Read a `.npz` file. See [`decode`].
///
/// # Errors
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>) -> Result<Npz, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?).map_err(|e| e.in_file(path))
}

/// Decode a `.npz` archive held in memory. Members whose names do not end in `.npy` are
/// skipped.
///
/// # Errors
/// [`IoError::BadMagic`] for a file that is not a ZIP archive; [`IoError::Corrupt`] for a
/// damaged archive or an unsupported compression method; a member's [`npy::decode`]
/// errors, with the member named.
pub fn decode(bytes: &[u8]) -> Result<Npz, IoError> {
    if !bytes.starts_with(b"PK\x03\x04") && !bytes.starts_with(b"PK\x05\x06") {
        return Err(IoError::BadMagic {
            format: FORMAT,
            expected: "\"PK\\x03\\x04\" (a ZIP archive)",
            found: crate::error::escaped_prefix(bytes, 8),
        });
    }
    let corrupt = |location: String, e: &dyn std::fmt::Display| IoError::Corrupt {
        format: FORMAT,
        location,
        message: e.to_string(),
    };
    let mut zip = zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| corrupt("the ZIP container".into(), &e))?;
    let mut arrays = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let mut file = zip.by_index(i).map_err(|e| corrupt(format!("member {i}"), &e))?;
        let full = file.name().map_err(|e| corrupt(format!("the name of member {i}"), &e))?.into_owned();
        let Some(name) = full.strip_suffix(".npy").map(str::to_string) else { continue };
        // The size comes from the archive; cap the reservation by what the bytes can hold.
        let cap = (file.size().min(bytes.len() as u64 * 1032)) as usize;
        let mut data = Vec::with_capacity(cap.min(1 << 30));
        file.read_to_end(&mut data).map_err(|e| corrupt(format!("member {name:?}"), &e))?;
        let array = npy::decode(&data).map_err(|e| IoError::Corrupt {
            format: FORMAT,
            location: format!("member {name:?}"),
            message: e.to_string(),
        })?;
        arrays.push((name, array));
    }
    Ok(Npz { arrays })
}
