//! `ylm rotate`: rotate the coefficients of a `coefficients.json` and record it.
//!
//! The rotation is active (the lighting turns, f'(x) = f(R⁻¹x)) in the frame the
//! coefficients' directions are written in; `--euler A,B,C` is R = Rz(A)·Ry(B)·Rz(C),
//! in degrees unless `--radians` (docs/CONVENTIONS.md, "Rotation"). Rotation acts within
//! each degree l, so it is valid for any per-degree normalisation; the phase convention
//! is read from `conventions.cs_phase`.

use crate::coefficients::CoefficientsFile;
use serde_json::{json, Value};
use std::path::Path;
use ylm_core::rotation::Rotation;
use ylm_core::Threads;

/// Parse "a,b,c[,...]" into exactly `n` finite numbers.
fn numbers(s: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|_| format!("{what}: expected {n} comma-separated numbers, got {s:?}")))
        .collect::<Result<_, _>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("{what}: expected {n} finite comma-separated numbers, got {s:?}"));
    }
    Ok(v)
}

/// How the user gave the rotation.
pub struct Spec<'a> {
    pub euler: Option<&'a str>,
    pub quaternion: Option<&'a str>,
    pub matrix: Option<&'a str>,
    pub radians: bool,
}

pub fn run(input: &Path, spec: Spec<'_>, output: &Path) -> Result<(), String> {
    let mut file = CoefficientsFile::read(input)?;
    let mut notes = Vec::new();
    let cs = file.cs_phase(&mut notes)?;
    let given = [spec.euler.is_some(), spec.quaternion.is_some(), spec.matrix.is_some()].iter().filter(|b| **b).count();
    if given != 1 {
        return Err(format!("give exactly one of --euler, --quaternion, --matrix (got {given})"));
    }
    let l = file.l_max;
    let (rot, record) = if let Some(e) = spec.euler {
        let v = numbers(e, 3, "--euler")?;
        let k = if spec.radians { 1.0 } else { std::f64::consts::PI / 180.0 };
        let r = Rotation::from_euler_zyz(v[0] * k, v[1] * k, v[2] * k, l, cs).map_err(|e| e.to_string())?;
        let unit = if spec.radians { "radians" } else { "degrees" };
        (r, json!({"euler_zyz": v, "units": unit, "convention": "active, R = Rz(a) Ry(b) Rz(c)"}))
    } else if let Some(q) = spec.quaternion {
        let v = numbers(q, 4, "--quaternion")?;
        let r = Rotation::from_quaternion([v[0], v[1], v[2], v[3]], l, cs).map_err(|e| e.to_string())?;
        (r, json!({"quaternion_wxyz": v, "convention": "active, scalar first"}))
    } else {
        let v = numbers(spec.matrix.unwrap_or_default(), 9, "--matrix")?;
        let m = [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]];
        let r = Rotation::from_matrix(m, l, cs).map_err(|e| e.to_string())?;
        (r, json!({"matrix_row_major": v, "convention": "active"}))
    };
    let c = file.n_channels();
    file.coefficients = rot.apply(&file.coefficients, c, Threads::All).map_err(|e| e.to_string())?;
    let mut record = record;
    record["matrix"] = Value::from(rot.matrix().iter().flatten().copied().collect::<Vec<f64>>());
    match file.conventions.get_mut("rotations") {
        Some(Value::Array(a)) => a.push(record),
        _ => {
            file.conventions.insert("rotations".into(), Value::Array(vec![record]));
        }
    }
    if !file.conventions.contains_key("cs_phase") {
        file.conventions.insert("cs_phase".into(), Value::Bool(cs));
    }
    crate::output::write_atomic(output, file.to_json().as_bytes())?;
    for n in notes {
        eprintln!("ylm: note: {n}");
    }
    let (a, b, g) = rot.euler_zyz();
    println!(
        "rotated l_max = {l}, {c} channel(s), by ZYZ ({:.6}°, {:.6}°, {:.6}°); wrote {}",
        a.to_degrees(),
        b.to_degrees(),
        g.to_degrees(),
        output.display()
    );
    Ok(())
}
