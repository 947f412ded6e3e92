//! `coefficients.json`: SH coefficients that carry their own conventions.
//!
//! ```json
//! {
//!   "l_max": 2,
//!   "channels": ["R", "G", "B"],
//!   "coefficients": [[r, g, b], ...],          // n = (l_max+1)² rows, index l(l+1)+m
//!   "conventions": {
//!     "normalisation": "orthonormal", "cs_phase": true, "index": "l(l+1)+m",
//!     "up": "+Z", "handedness": "right", "quantity": "radiance", "units": "...",
//!     "window": "none", "rotations": [ ... ]
//!   }
//! }
//! ```
//! Numbers are written in shortest round-trip form, so reading and writing is lossless.
//! Unknown keys (in the file and in `conventions`) are kept as they are.

use serde_json::{Map, Value};
use std::path::Path;

/// Index convention ylm writes and accepts.
pub const INDEX: &str = "l(l+1)+m";

/// A parsed `coefficients.json`.
pub struct CoefficientsFile {
    pub l_max: usize,
    pub channels: Vec<String>,
    /// (n, C) row-major
    pub coefficients: Vec<f64>,
    pub conventions: Map<String, Value>,
    /// every other top-level key, in order
    pub extra: Map<String, Value>,
}

impl CoefficientsFile {
    /// Number of channels C.
    pub fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// The Condon–Shortley phase flag of `conventions` (ylm's default `true` when absent,
    /// reported in `notes`).
    pub fn cs_phase(&self, notes: &mut Vec<String>) -> Result<bool, String> {
        match self.conventions.get("cs_phase") {
            Some(Value::Bool(b)) => Ok(*b),
            None => {
                notes.push("conventions.cs_phase is missing: assuming true (ylm's default)".into());
                Ok(true)
            }
            Some(v) => Err(format!("conventions.cs_phase: expected true or false, got {v}")),
        }
    }

    /// Read and validate a file.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parse and validate JSON text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let v: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        let Value::Object(mut obj) = v else {
            return Err("expected a JSON object with l_max, channels and coefficients".into());
        };
        let l_max = match obj.remove("l_max") {
            Some(Value::Number(n)) if n.as_u64().is_some() => n.as_u64().unwrap() as usize,
            Some(v) => return Err(format!("l_max: expected a non-negative integer, got {v}")),
            None => return Err("missing key \"l_max\"".into()),
        };
        if l_max > ylm_core::MAX_L_MAX {
            return Err(format!("l_max: expected at most {}, got {l_max}", ylm_core::MAX_L_MAX));
        }
        let rows = match obj.remove("coefficients") {
            Some(Value::Array(a)) => a,
            Some(_) => return Err("coefficients: expected an array of rows".into()),
            None => return Err("missing key \"coefficients\"".into()),
        };
        let n = (l_max + 1) * (l_max + 1);
        if rows.len() != n {
            return Err(format!("coefficients: expected {n} rows for l_max = {l_max}, got {}", rows.len()));
        }
        let channels: Vec<String> = match obj.remove("channels") {
            Some(Value::Array(a)) => a
                .into_iter()
                .map(|c| match c {
                    Value::String(s) => Ok(s),
                    v => Err(format!("channels: expected strings, got {v}")),
                })
                .collect::<Result<_, _>>()?,
            Some(v) => return Err(format!("channels: expected an array of names, got {v}")),
            None => {
                // one unnamed channel per column of the first row
                let c = match &rows[0] {
                    Value::Array(r) => r.len(),
                    _ => 1,
                };
                (0..c).map(|i| format!("c{i}")).collect()
            }
        };
        let c = channels.len();
        if c == 0 {
            return Err("channels: expected at least one channel".into());
        }
        let mut coefficients = Vec::with_capacity(n * c);
        for (i, row) in rows.iter().enumerate() {
            let vals: Vec<&Value> = match row {
                Value::Array(r) => r.iter().collect(),
                v if c == 1 => vec![v],
                v => return Err(format!("coefficients[{i}]: expected a row of {c} numbers, got {v}")),
            };
            if vals.len() != c {
                return Err(format!("coefficients[{i}]: expected {c} values (one per channel), got {}", vals.len()));
            }
            for v in vals {
                match v.as_f64() {
                    Some(x) if x.is_finite() => coefficients.push(x),
                    _ => return Err(format!("coefficients[{i}]: expected finite numbers, got {v}")),
                }
            }
        }
        let conventions = match obj.remove("conventions") {
            Some(Value::Object(m)) => m,
            Some(v) => return Err(format!("conventions: expected an object, got {v}")),
            None => Map::new(),
        };
        if let Some(idx) = conventions.get("index") {
            if idx.as_str() != Some(INDEX) {
                return Err(format!("conventions.index: ylm reads the index {INDEX:?}, got {idx}; convert the file first"));
            }
        }
        Ok(CoefficientsFile { l_max, channels, coefficients, conventions, extra: obj })
    }

    /// Serialise (keys in the documented order, then the unknown ones).
    pub fn to_json(&self) -> String {
        let c = self.n_channels();
        let mut obj = Map::new();
        obj.insert("l_max".into(), Value::from(self.l_max));
        obj.insert("channels".into(), Value::from(self.channels.clone()));
        let rows: Vec<Value> = self.coefficients.chunks_exact(c).map(|r| Value::from(r.to_vec())).collect();
        obj.insert("coefficients".into(), Value::Array(rows));
        obj.insert("conventions".into(), Value::Object(self.conventions.clone()));
        for (k, v) in &self.extra {
            obj.insert(k.clone(), v.clone());
        }
        let mut s = serde_json::to_string_pretty(&Value::Object(obj)).expect("JSON values serialise");
        s.push('\n');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_lossless() {
        let text = r#"{"l_max": 1, "channels": ["R"], "coefficients": [[0.1], [1e-300], [-2.5], [0.30000000000000004]],
            "conventions": {"cs_phase": false, "index": "l(l+1)+m", "custom": 3}, "note": "kept"}"#;
        let f = CoefficientsFile::parse(text).unwrap();
        let again = CoefficientsFile::parse(&f.to_json()).unwrap();
        assert_eq!(f.coefficients, again.coefficients);
        assert_eq!(again.conventions["custom"], Value::from(3));
        assert_eq!(again.extra["note"], Value::from("kept"));
    }

    #[test]
    fn bad_files_are_clear_errors() {
        let e = CoefficientsFile::parse(r#"{"l_max": 1, "channels": ["R"], "coefficients": [[1]]}"#).err().unwrap();
        assert!(e.contains("expected 4 rows"), "{e}");
        let e = CoefficientsFile::parse(r#"{"l_max": 0, "channels": ["R","G"], "coefficients": [[1]]}"#).err().unwrap();
        assert!(e.contains("expected 2 values"), "{e}");
        let e = CoefficientsFile::parse(r#"{"l_max": 0, "coefficients": [[1]], "conventions": {"index": "m-major"}}"#).err().unwrap();
        assert!(e.contains("index"), "{e}");
        assert!(CoefficientsFile::parse("[1,2]").is_err());
        assert!(CoefficientsFile::parse(r#"{"l_max": -1, "coefficients": []}"#).is_err());
    }
}
