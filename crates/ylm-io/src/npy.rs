//! NumPy `.npy` files: little-endian `f32` / `f64` / `i64` / `complex128` arrays and strings
//! in C order.
//!
//! # File layout (format version 1.0)
//!
//! ```text
//! \x93NUMPY \x01 \x00        magic and version (major, minor)
//! u16 LE HEADER_LEN          (u32 LE in versions 2.0 and 3.0)
//! {'descr': '<f8', 'fortran_order': False, 'shape': (9, 3), }   + spaces + '\n'
//! <data>                     prod(shape) values, little endian, C (row-major) order
//! ```
//!
//! The writer reproduces `numpy.save` byte for byte (NumPy >= 1.24): the header dict
//! with keys in sorted order, 21 minus the digit count of `shape[0]` spaces of growth
//! room, then spaces and `\n` up to a multiple of 64 bytes (a full extra 64 when already
//! aligned, as NumPy does). Version 2.0 is used only if the header would exceed
//! 65535 bytes.
//!
//! The reader accepts versions 1.0, 2.0 and 3.0 with `descr` `'<f4'`, `'<f8'`, `'<i8'`,
//! `'<c16'` (complex128: real then imaginary `f64` per element, healpy / ducc0 `alm`) or
//! `'<U{k}'` and `fortran_order` `False`; anything else is [`IoError::Unsupported`].
//!
//! # References
//!
//! 1. NumPy Enhancement Proposal 1, "A simple file format for NumPy arrays".
//! 2. `numpy/lib/_format_impl.py` (`_write_array_header`, `_wrap_header`).

use std::path::Path;

use crate::error::escaped_prefix;
use crate::IoError;

const FORMAT: &str = "NPY";
const MAGIC: &[u8; 6] = b"\x93NUMPY";
const ARRAY_ALIGN: usize = 64;
/// NumPy's spare room for growing `shape[0]` in place (`len(str(8 * 2**64 - 1))`).
const GROWTH_AXIS_MAX_DIGITS: usize = 21;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
    impl Sealed for i64 {}
    impl Sealed for [f64; 2] {}
}

/// An element type that `.npy` files here can hold: `f32` (`'<f4'`), `f64` (`'<f8'`),
/// `i64` (`'<i8'`, NumPy's default integer) or `[f64; 2]` (`'<c16'`, complex128 as
/// `[re, im]`, NumPy's memory layout of `np.complex128`).
pub trait Element: Copy + sealed::Sealed {
    /// The NumPy dtype descriptor, e.g. `"<f8"`.
    const DESCR: &'static str;
    /// Append the little-endian bytes of `self`.
    fn put_le(self, out: &mut Vec<u8>);
}

impl Element for f32 {
    const DESCR: &'static str = "<f4";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Element for f64 {
    const DESCR: &'static str = "<f8";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Element for i64 {
    const DESCR: &'static str = "<i8";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// complex128: the real part, then the imaginary part, each a little-endian `f64`.
///
/// ```
/// let z = [[1.0, -2.0], [0.5, 0.0]];
/// let bytes = ylm_io::npy::encode(&[2], &z).unwrap();
/// assert_eq!(ylm_io::npy::decode(&bytes).unwrap().data, ylm_io::npy::NpyData::C128(z.to_vec()));
/// ```
impl Element for [f64; 2] {
    const DESCR: &'static str = "<c16";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self[0].to_le_bytes());
        out.extend_from_slice(&self[1].to_le_bytes());
    }
}

/// A 0-d NumPy string (`'<U{k}'`, UTF-32LE code points, k = the number of characters;
/// `numpy.save(f, np.array("text"))` byte for byte). `np.load(f)[()]` gives back the `str`.
///
/// ```
/// let bytes = ylm_io::npy::encode_str("{\"l_max\": 2}");
/// let back = ylm_io::npy::decode(&bytes).unwrap();
/// assert_eq!(back.data, ylm_io::npy::NpyData::Str(vec!["{\"l_max\": 2}".into()]));
/// ```
pub fn encode_str(text: &str) -> Vec<u8> {
    let chars: Vec<char> = text.chars().collect();
    // NumPy stores an empty string as '<U1' holding one NUL.
    let width = chars.len().max(1);
    let mut out = header_bytes(&format!("<U{width}"), &[], 4 * width);
    for c in &chars {
        out.extend_from_slice(&(*c as u32).to_le_bytes());
    }
    if chars.is_empty() {
        out.extend_from_slice(&[0; 4]);
    }
    out
}
/// The values of an array read from a `.npy` file, by dtype.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// `'<f4'`.
    F32(Vec<f32>),
    /// `'<f8'`.
    F64(Vec<f64>),
    /// `'<i8'`.
    I64(Vec<i64>),
    /// `'<c16'`: complex128 as `[re, im]`.
    C128(Vec<[f64; 2]>),
    /// `'<U{k}'`: fixed-width strings, trailing NULs removed.
    Str(Vec<String>),
}

/// An array read from a `.npy` file.
///
/// # Layout
///
/// `data` holds `shape.iter().product()` values in C order: the last axis is
/// contiguous. An empty `shape` is a 0-d array with one value.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// The array's shape, outermost axis first.
    pub shape: Vec<usize>,
    /// The values, C order.
    pub data: NpyData,
}

/// Encode an array as a `.npy` file.
///
/// `data` is in C order with `shape.iter().product()` values (1 for `shape = []`).
///
/// # Errors
///
/// [`IoError::ShapeMismatch`] if `data.len()` is not the product of `shape`.
///
/// # Examples
///
/// ```
/// let bytes = ylm_io::npy::encode(&[2, 3], &[0.0f64, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
/// assert_eq!(bytes.len(), 128 + 6 * 8);
/// let back = ylm_io::npy::decode(&bytes).unwrap();
/// assert_eq!(back.shape, [2, 3]);
/// ```
pub fn encode<T: Element>(shape: &[usize], data: &[T]) -> Result<Vec<u8>, IoError> {
    let what = || format!("array of shape {}", py_tuple(shape));
    let expected = shape
        .iter()
        .try_fold(1usize, |a, &n| a.checked_mul(n))
        .ok_or_else(|| IoError::ShapeMismatch {
            what: what() + " (overflows usize)",
            expected: usize::MAX,
            got: data.len(),
        })?;
    if expected != data.len() {
        return Err(IoError::ShapeMismatch {
            what: what(),
            expected,
            got: data.len(),
        });
    }
    let mut out = header_bytes(T::DESCR, shape, std::mem::size_of_val(data));
    for &v in data {
        v.put_le(&mut out);
    }
    Ok(out)
}

/// The `.npy` header (magic, version, length, dict, padding) for `descr` and `shape`, in a
/// buffer with room for `data_bytes` more.
fn header_bytes(descr: &str, shape: &[usize], data_bytes: usize) -> Vec<u8> {
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}", py_tuple(shape));
    if let Some(first) = shape.first() {
        let digits = first.to_string().len();
        header.extend(std::iter::repeat_n(' ', GROWTH_AXIS_MAX_DIGITS.saturating_sub(digits)));
    }
    let hlen = header.len() + 1; // + '\n'
    let mut version = 1u8;
    let mut prefix = MAGIC.len() + 2 + 2;
    let mut pad = ARRAY_ALIGN - (prefix + hlen) % ARRAY_ALIGN;
    if hlen + pad > u16::MAX as usize {
        version = 2;
        prefix = MAGIC.len() + 2 + 4;
        pad = ARRAY_ALIGN - (prefix + hlen) % ARRAY_ALIGN;
    }
    let mut out = Vec::with_capacity(prefix + hlen + pad + data_bytes);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[version, 0]);
    let total = hlen + pad;
    if version == 1 {
        out.extend_from_slice(&(total as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(total as u32).to_le_bytes());
    }
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    out
}

/// Encode an array (see [`encode`]) and write it with [`crate::write_atomic`].
///
/// # Errors
///
/// [`encode`]'s errors, or [`IoError::File`].
pub fn write<T: Element>(
    path: impl AsRef<Path>,
    shape: &[usize],
    data: &[T],
) -> Result<(), IoError> {
    crate::write_atomic(path, &encode(shape, data)?)
}

/// Read a `.npy` file. See [`decode`].
///
/// # Errors
///
/// [`IoError::File`] if the file cannot be read; otherwise [`decode`]'s errors wrapped in
/// [`IoError::InFile`].
pub fn read(path: impl AsRef<Path>) -> Result<NpyArray, IoError> {
    let path = path.as_ref();
    decode(&crate::read_file(path)?).map_err(|e| e.in_file(path))
}

/// Decode a `.npy` file held in memory (the subset described in [the module docs](self)).
///
/// # Errors
///
/// - [`IoError::BadMagic`]: no `\x93NUMPY` prefix.
/// - [`IoError::Unsupported`]: a version other than 1.0, 2.0, 3.0; a dtype other than
///   `'<f4'` / `'<f8'` / `'<i8'` / `'<c16'` / `'<U{k}'` (named); Fortran order.
/// - [`IoError::InvalidHeader`]: a header dict that cannot be parsed or lacks a key.
/// - [`IoError::Truncated`]: the header or the data is shorter than announced.
/// - [`IoError::Corrupt`]: bytes left over after the data.
pub fn decode(bytes: &[u8]) -> Result<NpyArray, IoError> {
    if !bytes.starts_with(MAGIC) {
        return Err(IoError::BadMagic {
            format: FORMAT,
            expected: "\"\\x93NUMPY\"",
            found: escaped_prefix(bytes, 8),
        });
    }
    let truncated = |location: &str, expected: usize, found: usize| IoError::Truncated {
        format: FORMAT,
        location: location.to_string(),
        expected: expected as u64,
        found: found as u64,
    };
    let Some(&[major, minor]) = bytes.get(6..8) else {
        return Err(truncated("the version", 2, bytes.len() - 6));
    };
    let len_size = match (major, minor) {
        (1, 0) => 2,
        (2, 0) | (3, 0) => 4,
        _ => {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: format!("format version {major}.{minor}; expected 1.0, 2.0 or 3.0"),
            })
        }
    };
    let Some(len_bytes) = bytes.get(8..8 + len_size) else {
        return Err(truncated("the header length", len_size, bytes.len() - 8));
    };
    let hlen = len_bytes
        .iter()
        .rev()
        .fold(0usize, |a, &b| a << 8 | b as usize);
    let start = 8 + len_size;
    let rest = bytes.len() - start;
    let Some(header) = bytes.get(start..start.saturating_add(hlen)) else {
        return Err(truncated("the header", hlen, rest));
    };
    let header =
        std::str::from_utf8(header).map_err(|e| bad(format!("expected UTF-8 text, found {e}")))?;
    let dict = parse_header(header)?;

    let data = &bytes[start + hlen..];
    let count = dict
        .shape
        .iter()
        .try_fold(1u128, |a, &n| a.checked_mul(n as u128))
        .unwrap_or(u128::MAX);
    let need = count.saturating_mul(dict.item_size as u128);
    let shape_s = py_tuple(&dict.shape);
    if need > data.len() as u128 {
        return Err(IoError::Truncated {
            format: FORMAT,
            location: format!("the data ({shape_s} of {})", dict.descr),
            expected: need.min(u64::MAX as u128) as u64,
            found: data.len() as u64,
        });
    }
    if need < data.len() as u128 {
        return Err(IoError::Corrupt {
            format: FORMAT,
            location: "the data".into(),
            message: format!(
                "expected {need} bytes for {shape_s} of {}, found {}",
                dict.descr,
                data.len()
            ),
        });
    }
    let data = if let Some(width) = dict.str_width {
        NpyData::Str(
            data.chunks_exact(4 * width.max(1))
                .map(|item| {
                    item.chunks_exact(4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                        .take_while(|&c| c != 0)
                        .map(|c| char::from_u32(c).unwrap_or(char::REPLACEMENT_CHARACTER))
                        .collect()
                })
                .collect(),
        )
    } else if dict.descr == "<c16" {
        NpyData::C128(
            data.chunks_exact(16)
                .map(|b| {
                    let f = |k: usize| f64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"));
                    [f(0), f(8)]
                })
                .collect(),
        )
    } else if dict.descr == "<i8" {
        NpyData::I64(
            data.chunks_exact(8)
                .map(|b| i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
                .collect(),
        )
    } else if dict.item_size == 4 {
        NpyData::F32(
            data.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        )
    } else {
        NpyData::F64(
            data.chunks_exact(8)
                .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
                .collect(),
        )
    };
    Ok(NpyArray {
        shape: dict.shape,
        data,
    })
}

fn bad(message: String) -> IoError {
    IoError::InvalidHeader {
        format: FORMAT,
        message,
    }
}

/// Python's `repr` of a tuple of ints: `()`, `(9,)`, `(9, 3)`.
fn py_tuple(shape: &[usize]) -> String {
    match shape {
        [] => "()".into(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

struct HeaderDict {
    descr: String,
    item_size: usize,
    /// `Some(k)` for `'<U{k}'`.
    str_width: Option<usize>,
    shape: Vec<usize>,
}

/// A value in the header dict.
#[derive(Debug)]
enum PyValue {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// Parse `{'descr': '<f8', 'fortran_order': False, 'shape': (9, 3), }` (keys in any order,
/// either quote style, any whitespace).
fn parse_header(text: &str) -> Result<HeaderDict, IoError> {
    let mut p = Parser {
        s: text.as_bytes(),
        i: 0,
    };
    let found = || format!("{:?}", text.trim_end());
    p.ws();
    if !p.eat(b'{') {
        return Err(bad(format!(
            "expected a dict starting with '{{', found {}",
            found()
        )));
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        p.ws();
        if p.eat(b'}') {
            break;
        }
        let key = p
            .string()
            .ok_or_else(|| bad(format!("expected a quoted key in {}", found())))?;
        p.ws();
        if !p.eat(b':') {
            return Err(bad(format!(
                "expected ':' after key '{key}' in {}",
                found()
            )));
        }
        p.ws();
        let value = p
            .value()
            .ok_or_else(|| bad(format!("cannot parse the value of '{key}' in {}", found())))?;
        match (key.as_str(), value) {
            ("descr", PyValue::Str(s)) => descr = Some(s),
            ("fortran_order", PyValue::Bool(b)) => fortran = Some(b),
            ("shape", PyValue::Tuple(t)) => shape = Some(t),
            (k @ ("descr" | "fortran_order" | "shape"), v) => {
                return Err(bad(format!(
                    "unexpected value {v:?} for '{k}' in {}",
                    found()
                )))
            }
            (k, _) => {
                return Err(bad(format!(
                    "expected only the keys 'descr', 'fortran_order', 'shape', found '{k}'"
                )))
            }
        }
        p.ws();
        if !p.eat(b',') {
            p.ws();
            if !p.eat(b'}') {
                return Err(bad(format!("expected ',' or '}}' in {}", found())));
            }
            break;
        }
    }
    let missing = |k: &str| bad(format!("expected a '{k}' key in {}", found()));
    let descr = descr.ok_or_else(|| missing("descr"))?;
    let fortran = fortran.ok_or_else(|| missing("fortran_order"))?;
    let shape = shape.ok_or_else(|| missing("shape"))?;
    let str_width = descr
        .strip_prefix("<U")
        .and_then(|k| k.parse::<usize>().ok())
        .filter(|&k| k > 0 && k <= 1 << 24);
    let item_size = match (descr.as_str(), str_width) {
        (_, Some(k)) => 4 * k,
        ("<f4", _) => 4,
        ("<f8" | "<i8", _) => 8,
        ("<c16", _) => 16,
        (other, _) => {
            return Err(IoError::Unsupported {
                format: FORMAT,
                what: format!(
                    "dtype '{other}'; expected '<f4', '<f8' (little-endian float32/float64), \
                     '<i8' (int64), '<c16' (complex128) or '<U{{k}}' (a string)"
                ),
            })
        }
    };
    if fortran {
        return Err(IoError::Unsupported {
            format: FORMAT,
            what: "fortran_order True; expected C order (save np.ascontiguousarray(a))".into(),
        });
    }
    Ok(HeaderDict {
        descr,
        item_size,
        str_width,
        shape,
    })
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn ws(&mut self) {
        while self.s.get(self.i).is_some_and(|b| b.is_ascii_whitespace()) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        let hit = self.s.get(self.i) == Some(&c);
        self.i += usize::from(hit);
        hit
    }

    fn string(&mut self) -> Option<String> {
        let q = *self.s.get(self.i).filter(|&&q| q == b'\'' || q == b'"')?;
        let start = self.i + 1;
        let len = self.s[start..].iter().position(|&b| b == q)?;
        self.i = start + len + 1;
        Some(String::from_utf8_lossy(&self.s[start..start + len]).into_owned())
    }

    fn word(&mut self, w: &[u8]) -> bool {
        let hit = self.s[self.i..].starts_with(w);
        if hit {
            self.i += w.len();
        }
        hit
    }

    fn int(&mut self) -> Option<usize> {
        let start = self.i;
        while self.s.get(self.i).is_some_and(u8::is_ascii_digit) {
            self.i += 1;
        }
        std::str::from_utf8(&self.s[start..self.i])
            .ok()?
            .parse()
            .ok()
    }

    fn value(&mut self) -> Option<PyValue> {
        if self.word(b"True") {
            return Some(PyValue::Bool(true));
        }
        if self.word(b"False") {
            return Some(PyValue::Bool(false));
        }
        if !self.eat(b'(') {
            return self.string().map(PyValue::Str);
        }
        let mut t = Vec::new();
        loop {
            self.ws();
            if self.eat(b')') {
                return Some(PyValue::Tuple(t));
            }
            t.push(self.int()?);
            self.ws();
            if !self.eat(b',') {
                self.ws();
                return self.eat(b')').then_some(PyValue::Tuple(t));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complex128_header_and_round_trip() {
        // numpy.save(f, np.zeros((2, 3), np.complex128)) writes this header
        let z: Vec<[f64; 2]> = (0..6).map(|i| [i as f64 * 0.5, -(i as f64)]).collect();
        let bytes = encode(&[2, 3], &z).unwrap();
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!(
            std::str::from_utf8(&bytes[10..10 + hlen]).unwrap().trim_end(),
            "{'descr': '<c16', 'fortran_order': False, 'shape': (2, 3), }"
        );
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(bytes.len(), 10 + hlen + 6 * 16);
        assert_eq!(&bytes[10 + hlen + 16..10 + hlen + 24], &0.5f64.to_le_bytes());
        assert_eq!(&bytes[10 + hlen + 24..10 + hlen + 32], &(-1.0f64).to_le_bytes());
        let back = decode(&bytes).unwrap();
        assert_eq!(back, NpyArray { shape: vec![2, 3], data: NpyData::C128(z) });
    }

    #[test]
    fn complex128_truncated_and_other_complex_dtypes() {
        let bytes = encode(&[2], &[[1.0, 2.0], [3.0, 4.0]]).unwrap();
        let e = decode(&bytes[..bytes.len() - 8]).unwrap_err();
        assert!(matches!(e, IoError::Truncated { .. }), "{e}");
        let mut c8 = bytes.clone();
        let at = c8.windows(5).position(|w| w == b"<c16'").unwrap();
        c8[at..at + 5].copy_from_slice(b"<c8' ");
        let e = decode(&c8).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }) && e.to_string().contains("'<c16'"), "{e}");
    }
}
