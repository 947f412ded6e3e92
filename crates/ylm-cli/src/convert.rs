//! `ylm convert`: SH coefficients from one convention to another, losslessly.
//!
//! ```text
//! ylm convert INPUT --to SPEC [--from SPEC] [--truncate] -o OUTPUT
//! SPEC = NAME[:OPTION]...
//! ```
//!
//! | NAME | File | Options (default first) |
//! |---|---|---|
//! | `ylm` | `coefficients.json` (its `conventions` say phase, frame, quantity) | as a target: `cs`/`nocs`, `z-up`/`y-up`, a quantity (default: the source's) |
//! | `ylm-npy` | `.npy` f64 `(n,)` or `(n, C)`, ylm's index | `cs`/`nocs`, `z-up`/`y-up`, a quantity |
//! | `pyshtools` | `.npy` f64 `(2, L+1, L+1)` or `(C, 2, L+1, L+1)` `cilm` | `4pi`/`ortho`/`schmidt`/`unnorm`, `nocs`/`cs` (`csphase=1` / `-1`), a quantity |
//! | `healpy`, `ducc0` | `.npy` complex128 `(n_alm,)` or `(C, n_alm)` | a quantity |
//! | `e3nn` | `.npy` f64 `(n,)` or `(n, C)` | `integral`/`component`/`norm`, a quantity |
//! | `sphericart` | `.npy` f64 `(n,)` or `(n, C)` | a quantity |
//! | `threejs` | `sh_threejs.json` (`LightProbe` JSON) | — |
//! | `gltf` | `EXT_lights_image_based.json` (or a `.gltf` holding it) | — |
//! | `unity` | `sh_unity.cs` as `ylm light --export unity` writes it | — |
//! | `filament` | `sh.txt` as `cmgen` writes it | — |
//!
//! Quantities: `radiance`, `irradiance`, `exit_radiance` (docs/CONVENTIONS.md, "Zonal
//! kernels"). The maths is `ylm_core::convention` (peers) and `ylm_io::export` (engines).
//!
//! # Frames and quantities are carried, never dropped
//! A `.npy` records no convention, so a bare-array SPEC means the same thing read and
//! written: its options (or their defaults: ylm's CS phase, +z up, radiance) *declare* the
//! array. Writing one from a source in another frame or quantity converts exactly — the
//! +y/+z turn is an exact rotation at any degree, a quantity change multiplies band l by
//! ratios of $\hat a_l = \pi, 2\pi/3, \pi/4$ and is refused above l = 2, where
//! $\hat a_3 = 0$ makes it lossy. The engine formats fix theirs (+y up; three.js radiance,
//! glTF irradiance, Unity and Filament the exit radiance $E/\pi$, as `ylm_io::export`
//! documents) and are read back in that quantity; `--to ylm:radiance:z-up` turns a read-back
//! engine file into ylm's defaults. Every conversion is printed as a note. The l ≤ 2 engine
//! formats refuse higher degrees unless `--truncate`.
//!
//! Filament's `sh.txt` prints 15 decimals (cmgen's `%18.15f`), so it round-trips to
//! $5\times10^{-16}$ absolute; every other format keeps every bit it can hold (JSON numbers
//! in shortest round-trip form, `.npy` in f64), and the conversions are exact to rounding.

use crate::coefficients::{CoefficientsFile, INDEX};
use serde_json::{json, Map, Value};
use std::f64::consts::PI;
use std::path::Path;
use ylm_core::convention::{self as cv, E3nnNorm, PyshNorm};
use ylm_io::export::{self, Quantity, ShCoefficients, Up};
use ylm_io::npy::{self, NpyData};

/// Largest |Im a_l0| accepted from healpy / ducc0, relative to max |a_lm| of the channel
/// (a real map's `map2alm` gives exact zeros; see `ylm_core::convention::from_healpy`).
const M0_IMAG_TOL: f64 = 1e-10;

const FORMATS: &str = "ylm[:cs|nocs][:z-up|y-up][:QUANTITY], ylm-npy[:cs|nocs][:z-up|y-up][:QUANTITY], \
pyshtools[:4pi|ortho|schmidt|unnorm][:nocs|cs][:QUANTITY], healpy[:QUANTITY], ducc0[:QUANTITY], \
e3nn[:integral|component|norm][:QUANTITY], sphericart[:QUANTITY], threejs, gltf, unity, filament \
(QUANTITY = radiance, irradiance or exit_radiance)";

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Ylm,
    YlmNpy,
    Pyshtools(PyshNorm),
    Healpy,
    E3nn(E3nnNorm),
    Sphericart,
    Threejs,
    Gltf,
    Unity,
    Filament,
}

impl Kind {
    fn is_engine(self) -> bool {
        matches!(self, Kind::Threejs | Kind::Gltf | Kind::Unity | Kind::Filament)
    }
    fn is_bare(self) -> bool {
        matches!(self, Kind::YlmNpy | Kind::Pyshtools(_) | Kind::Healpy | Kind::E3nn(_) | Kind::Sphericart)
    }
    fn engine_target(self) -> &'static str {
        match self {
            Kind::Threejs => "threejs",
            Kind::Gltf => "gltf",
            Kind::Unity => "unity",
            _ => "filament",
        }
    }
}

/// A parsed SPEC: the format and the options given (None: not given).
#[derive(Clone, Debug)]
struct Spec {
    text: String,
    kind: Kind,
    cs: Option<bool>,
    up: Option<Up>,
    quantity: Option<Quantity>,
}

fn parse_quantity(s: &str) -> Option<Quantity> {
    match s {
        "radiance" => Some(Quantity::Radiance),
        "irradiance" => Some(Quantity::Irradiance),
        "exit_radiance" | "exit-radiance" => Some(Quantity::ExitRadiance),
        _ => None,
    }
}

fn up_name(up: Up) -> &'static str {
    match up {
        Up::Z => "+Z",
        Up::Y => "+Y",
    }
}

fn phase_name(cs: bool) -> &'static str {
    if cs {
        "CS phase"
    } else {
        "no CS phase"
    }
}

fn parse_spec(text: &str) -> Result<Spec, String> {
    let mut parts = text.split(':');
    let name = parts.next().unwrap_or_default().to_ascii_lowercase();
    let mut kind = match name.as_str() {
        "ylm" => Kind::Ylm,
        "ylm-npy" => Kind::YlmNpy,
        "pyshtools" => Kind::Pyshtools(PyshNorm::FourPi),
        "healpy" | "ducc0" => Kind::Healpy,
        "e3nn" => Kind::E3nn(E3nnNorm::Integral),
        "sphericart" => Kind::Sphericart,
        "threejs" => Kind::Threejs,
        "gltf" => Kind::Gltf,
        "unity" => Kind::Unity,
        "filament" => Kind::Filament,
        _ => return Err(format!("unknown format {name:?}; expected one of {FORMATS}")),
    };
    let mut spec = Spec { text: text.to_string(), kind, cs: None, up: None, quantity: None };
    let mut norm_given = false;
    for opt in parts {
        let o = opt.to_ascii_lowercase();
        let bad = || format!("format {text:?}: option {opt:?} does not apply to {name}; expected {FORMATS}");
        let once = |given: bool| if given { Err(format!("format {text:?}: option {opt:?} repeats an option already given")) } else { Ok(()) };
        match o.as_str() {
            "cs" | "nocs" if matches!(kind, Kind::Ylm | Kind::YlmNpy | Kind::Pyshtools(_)) => {
                once(spec.cs.is_some())?;
                spec.cs = Some(o == "cs");
            }
            "z-up" | "y-up" if matches!(kind, Kind::Ylm | Kind::YlmNpy) => {
                once(spec.up.is_some())?;
                spec.up = Some(if o == "z-up" { Up::Z } else { Up::Y });
            }
            "4pi" | "ortho" | "schmidt" | "unnorm" if matches!(kind, Kind::Pyshtools(_)) => {
                once(norm_given)?;
                norm_given = true;
                kind = Kind::Pyshtools(PyshNorm::parse(&o).map_err(|e| e.to_string())?);
            }
            "integral" | "component" | "norm" if matches!(kind, Kind::E3nn(_)) => {
                once(norm_given)?;
                norm_given = true;
                kind = Kind::E3nn(E3nnNorm::parse(&o).map_err(|e| e.to_string())?);
            }
            q if parse_quantity(q).is_some() && (kind == Kind::Ylm || kind.is_bare()) => {
                once(spec.quantity.is_some())?;
                spec.quantity = parse_quantity(q);
            }
            _ => return Err(bad()),
        }
    }
    spec.kind = kind;
    Ok(spec)
}

/// SH coefficients with every convention needed to read them.
struct Sh {
    l_max: usize,
    channels: Vec<String>,
    /// (n, C) row-major, ylm's real orthonormal basis with `cs_phase`
    coeffs: Vec<f64>,
    cs_phase: bool,
    up: Up,
    quantity: Quantity,
    /// a coefficients.json source's `conventions` and other keys, kept
    conventions: Map<String, Value>,
    extra: Map<String, Value>,
}

impl Sh {
    fn c(&self) -> usize {
        self.channels.len()
    }
    fn describe(&self) -> String {
        format!("l_max = {}, {} channel(s), {}, {} up, {}", self.l_max, self.c(), phase_name(self.cs_phase), up_name(self.up), self.quantity.name())
    }
}

fn default_channels(c: usize) -> Vec<String> {
    if c == 3 {
        vec!["R".into(), "G".into(), "B".into()]
    } else {
        (0..c).map(|k| format!("c{k}")).collect()
    }
}

/// Guess the source format from the file name and, for JSON, its keys.
fn guess_from(input: &Path, text: Option<&str>) -> Result<String, String> {
    let ext = input.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "json" | "gltf" => {
            let v: Value = serde_json::from_str(text.unwrap_or("")).map_err(|e| format!("{}: not valid JSON: {e}", input.display()))?;
            if v.get("sh").is_some() {
                Ok("threejs".into())
            } else if v.get("lights").is_some() || v.pointer("/extensions/EXT_lights_image_based").is_some() {
                Ok("gltf".into())
            } else {
                Ok("ylm".into())
            }
        }
        "cs" => Ok("unity".into()),
        "txt" => Ok("filament".into()),
        "npy" => Err(format!(
            "{}: a .npy does not say which convention it holds: give --from ylm-npy, pyshtools[...], healpy, ducc0, e3nn[...] or sphericart",
            input.display()
        )),
        _ => Err(format!("{}: cannot tell the format from the extension {ext:?}: give --from ({FORMATS})", input.display())),
    }
}

pub fn run(input: &Path, to: &str, from: Option<&str>, truncate: bool, output: &Path) -> Result<(), String> {
    let target = parse_spec(to)?;
    let bytes = std::fs::read(input).map_err(|e| format!("cannot read {}: {e}", input.display()))?;
    let text = std::str::from_utf8(&bytes).ok();
    let from = match from {
        Some(f) => f.to_string(),
        None => guess_from(input, text)?,
    };
    let source = parse_spec(&from)?;
    let mut notes = Vec::new();
    let sh = read(input, &bytes, &source, &mut notes)?;
    let before = sh.describe();
    let out = convert(sh, &target, truncate, &mut notes)?;
    let bytes = write(&out, &target, &source, &mut notes)?;
    crate::output::write_atomic(output, &bytes)?;
    for n in &notes {
        eprintln!("ylm: note: {n}");
    }
    println!("converted {} ({before}) to {}; wrote {}", source.text, target.text, output.display());
    Ok(())
}

// -------------------------------------------------------------------------------------------
// Reading
// -------------------------------------------------------------------------------------------

fn read(input: &Path, bytes: &[u8], spec: &Spec, notes: &mut Vec<String>) -> Result<Sh, String> {
    let at = |e: String| format!("{}: {e}", input.display());
    let text = || std::str::from_utf8(bytes).map_err(|_| at("expected UTF-8 text".into()));
    match spec.kind {
        Kind::Ylm => {
            if spec.cs.is_some() || spec.up.is_some() || spec.quantity.is_some() {
                return Err(format!("--from {}: a coefficients.json states its own conventions; give just --from ylm", spec.text));
            }
            read_ylm(text()?, notes).map_err(at)
        }
        Kind::Threejs | Kind::Gltf | Kind::Unity | Kind::Filament => read_engine(text()?, spec.kind, notes).map_err(at),
        _ => {
            let a = npy::decode(bytes).map_err(|e| at(e.to_string()))?;
            read_bare(a, spec, notes).map_err(at)
        }
    }
}

fn read_ylm(text: &str, notes: &mut Vec<String>) -> Result<Sh, String> {
    let f = CoefficientsFile::parse(text)?;
    let cs_phase = f.cs_phase(notes)?;
    let up = match f.conventions.get("up") {
        None => {
            notes.push("conventions.up is missing: assuming +Z (ylm's default)".into());
            Up::Z
        }
        Some(v) => match v.as_str() {
            Some("+Z") => Up::Z,
            Some("+Y") => Up::Y,
            _ => return Err(format!("conventions.up: expected \"+Z\" or \"+Y\", got {v}")),
        },
    };
    let quantity = match f.conventions.get("quantity") {
        None => {
            notes.push("conventions.quantity is missing: assuming radiance".into());
            Quantity::Radiance
        }
        Some(v) => v
            .as_str()
            .and_then(parse_quantity)
            .ok_or_else(|| format!("conventions.quantity: expected \"radiance\", \"irradiance\" or \"exit_radiance\", got {v}"))?,
    };
    if let Some(h) = f.conventions.get("handedness") {
        if h.as_str() != Some("right") {
            return Err(format!("conventions.handedness: ylm convert reads right-handed frames, got {h}"));
        }
    }
    if let Some(n) = f.conventions.get("normalisation") {
        if n.as_str() != Some("orthonormal") {
            return Err(format!("conventions.normalisation: expected \"orthonormal\", got {n}"));
        }
    }
    Ok(Sh { l_max: f.l_max, channels: f.channels, coeffs: f.coefficients, cs_phase, up, quantity, conventions: f.conventions, extra: f.extra })
}

fn f64_data(a: &npy::NpyArray, what: &str) -> Result<Vec<f64>, String> {
    match &a.data {
        NpyData::F64(v) => Ok(v.clone()),
        NpyData::F32(v) => Ok(v.iter().map(|&x| x as f64).collect()),
        NpyData::C128(_) => Err(format!("{what}: expected a real float64 array, got complex128 (healpy / ducc0 alm? use --from healpy)")),
        _ => Err(format!("{what}: expected a float64 array")),
    }
}

fn shape_str(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!("({})", s.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// `(n,)` or `(n, C)` with n a square.
fn l_max_of_rows(shape: &[usize], what: &str) -> Result<(usize, usize), String> {
    let (n, c) = match shape {
        [n] => (*n, 1),
        [n, c] if *c > 0 => (*n, *c),
        _ => return Err(format!("{what}: expected shape (n,) or (n, C), n = (l_max+1)^2, got {}", shape_str(shape))),
    };
    let l = (n as f64).sqrt().round() as usize;
    if n == 0 || l * l != n {
        return Err(format!("{what}: expected n = (l_max+1)^2 rows (1, 4, 9, 16, ...), got shape {}", shape_str(shape)));
    }
    Ok((l - 1, c))
}

fn read_bare(a: npy::NpyArray, spec: &Spec, notes: &mut Vec<String>) -> Result<Sh, String> {
    let core = |e: ylm_core::CoreError| e.to_string();
    let quantity = spec.quantity.unwrap_or(Quantity::Radiance);
    let (l_max, c, coeffs, cs_phase, up) = match spec.kind {
        Kind::YlmNpy | Kind::Sphericart | Kind::E3nn(_) => {
            let what = spec.text.as_str();
            let (l, c) = l_max_of_rows(&a.shape, what)?;
            let v = f64_data(&a, what)?;
            match spec.kind {
                Kind::YlmNpy => {
                    let cs = spec.cs.unwrap_or(true);
                    cv::set_cs_phase(&mut v.clone(), l, c, cs, cs).map_err(core)?; // shape and finiteness
                    (l, c, v, cs, spec.up.unwrap_or(Up::Z))
                }
                Kind::Sphericart => (l, c, cv::from_sphericart(&v, l, c, false).map_err(core)?, false, Up::Z),
                Kind::E3nn(norm) => (l, c, cv::from_e3nn(&v, l, c, norm, true).map_err(core)?, true, Up::Z),
                _ => unreachable!(),
            }
        }
        Kind::Pyshtools(norm) => {
            let (c, w) = match a.shape.as_slice() {
                [2, w, w2] if w == w2 && *w > 0 => (1, *w),
                [c, 2, w, w2] if w == w2 && *w > 0 && *c > 0 => (*c, *w),
                s => return Err(format!("pyshtools cilm: expected shape (2, L+1, L+1) or (C, 2, L+1, L+1), got {}", shape_str(s))),
            };
            let v = f64_data(&a, "pyshtools cilm")?;
            let pcs = spec.cs.unwrap_or(false);
            (w - 1, c, cv::from_pyshtools(&v, w - 1, c, norm, pcs, pcs).map_err(core)?, pcs, Up::Z)
        }
        Kind::Healpy => {
            let NpyData::C128(z) = &a.data else {
                return Err(format!("{}: expected a complex128 alm array, got a real one (healpy and ducc0 alm are complex)", spec.text));
            };
            let (c, na) = match a.shape.as_slice() {
                [na] => (1, *na),
                [c, na] if *c > 0 => (*c, *na),
                s => return Err(format!("{}: expected shape (n_alm,) or (C, n_alm), got {}", spec.text, shape_str(s))),
            };
            let l = cv::l_max_of_n_alm(na).ok_or_else(|| {
                format!("{}: expected n_alm = (l_max+1)(l_max+2)/2 (1, 3, 6, 10, ...) complex values, got shape {}", spec.text, shape_str(&a.shape))
            })?;
            let flat: Vec<f64> = z.iter().flatten().copied().collect();
            (l, c, cv::from_healpy(&flat, l, c, true, M0_IMAG_TOL).map_err(core)?, true, Up::Z)
        }
        _ => unreachable!(),
    };
    if spec.quantity.is_none() {
        notes.push(format!("{}: a .npy records no quantity: read as radiance (add :irradiance or :exit_radiance to --from otherwise)", spec.text));
    }
    Ok(Sh { l_max, channels: default_channels(c), coeffs, cs_phase, up, quantity, conventions: Map::new(), extra: Map::new() })
}

/// The positive constants $K_i$ of the l ≤ 2 polynomials (1, y, z, x, xy, yz, 3z²−1, xz,
/// x²−y²), as `ylm_io::export` (docs/CONVENTIONS.md, "The l ≤ 2 polynomials").
fn basis_constants() -> [f64; 9] {
    let sp = PI.sqrt();
    let (k1, k2, k20, k22) = (3f64.sqrt() / (2.0 * sp), 15f64.sqrt() / (2.0 * sp), 5f64.sqrt() / (4.0 * sp), 15f64.sqrt() / (4.0 * sp));
    [0.5 / sp, k1, k1, k1, k2, k2, k20, k2, k22]
}

const L_OF: [i64; 9] = [0, 1, 1, 1, 2, 2, 2, 2, 2];
const M_OF: [i64; 9] = [0, -1, 0, 1, -2, -1, 0, 1, 2];

fn numbers(v: &Value, what: &str, n: usize) -> Result<Vec<f64>, String> {
    let a = v.as_array().ok_or_else(|| format!("{what}: expected an array of {n} numbers, got {v}"))?;
    if a.len() != n {
        return Err(format!("{what}: expected {n} numbers, got {}", a.len()));
    }
    a.iter()
        .enumerate()
        .map(|(k, x)| x.as_f64().filter(|f| f.is_finite()).ok_or_else(|| format!("{what}[{k}]: expected a finite number, got {x}")))
        .collect()
}

/// The engine files, read back into (9, RGB) coefficients in the engine's own frame
/// (+y up, right-handed), basis and quantity (see `ylm_io::export`).
fn read_engine(text: &str, kind: Kind, notes: &mut Vec<String>) -> Result<Sh, String> {
    let mut t = vec![0.0; 27];
    let k = basis_constants();
    let (cs_phase, quantity) = match kind {
        Kind::Threejs => {
            let v: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
            let sh = v.get("sh").ok_or("three.js LightProbe JSON: missing key \"sh\" (27 numbers)")?;
            t = numbers(sh, "sh", 27)?;
            scale_by_intensity(&mut t, &v, "three.js LightProbe", notes)?;
            (false, Quantity::Radiance)
        }
        Kind::Gltf => {
            let v: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
            let ext = v.pointer("/extensions/EXT_lights_image_based").unwrap_or(&v);
            let lights = ext.get("lights").and_then(Value::as_array).ok_or("EXT_lights_image_based: missing array \"lights\"")?;
            if lights.len() != 1 {
                return Err(format!("EXT_lights_image_based: expected exactly one light, got {}; extract the one to convert", lights.len()));
            }
            let light = &lights[0];
            if let Some(r) = light.get("rotation") {
                let q = numbers(r, "rotation", 4)?;
                if q != [0.0, 0.0, 0.0, 1.0] {
                    return Err(format!("EXT_lights_image_based: rotation {q:?} is not the identity [0, 0, 0, 1]; ylm convert reads unrotated lights only"));
                }
            }
            let rows = light.get("irradianceCoefficients").ok_or("EXT_lights_image_based: missing \"irradianceCoefficients\" (9 × [r, g, b])")?;
            let rows = rows.as_array().filter(|a| a.len() == 9).ok_or("irradianceCoefficients: expected 9 rows of [r, g, b]")?;
            for (i, row) in rows.iter().enumerate() {
                let v = numbers(row, &format!("irradianceCoefficients[{i}]"), 3)?;
                t[3 * i..3 * i + 3].copy_from_slice(&v);
            }
            scale_by_intensity(&mut t, light, "EXT_lights_image_based", notes)?;
            (true, Quantity::Irradiance)
        }
        Kind::Unity => {
            // lines `sh[rgb, i] = v f;` (ylm_io::export::unity): u = (−1)^{l+m} K_i E_i/π
            let mut seen = [false; 27];
            for (ln, line) in text.lines().enumerate() {
                let s = line.trim_start();
                let Some(rest) = s.strip_prefix("sh[") else { continue };
                let parse = || -> Option<(usize, usize, f64)> {
                    let (idx, rhs) = rest.split_once(']')?;
                    let (a, b) = idx.split_once(',')?;
                    let (rgb, i) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
                    let val = rhs.trim_start().strip_prefix('=')?.split(';').next()?.trim();
                    let val = val.strip_suffix(['f', 'F']).unwrap_or(val);
                    Some((rgb, i, val.parse().ok()?))
                };
                let (rgb, i, v) = parse().filter(|(rgb, i, v)| *rgb < 3 && *i < 9 && v.is_finite()).ok_or_else(|| {
                    format!("line {}: expected `sh[rgb, i] = value;` with rgb < 3, i < 9 and a finite value, got {:?}", ln + 1, line.trim())
                })?;
                if seen[i * 3 + rgb] {
                    return Err(format!("line {}: sh[{rgb}, {i}] is set twice", ln + 1));
                }
                seen[i * 3 + rgb] = true;
                let flip = if (L_OF[i] + M_OF[i]) % 2 != 0 { -1.0 } else { 1.0 };
                t[i * 3 + rgb] = flip * v / k[i];
            }
            if let Some(m) = seen.iter().position(|s| !s) {
                return Err(format!("Unity SphericalHarmonicsL2: sh[{}, {}] is not set; expected all 27 `sh[rgb, i] = value;` lines (ylm light --export unity)", m % 3, m / 3));
            }
            (false, Quantity::ExitRadiance)
        }
        Kind::Filament => {
            // 9 lines `(r, g, b); // L.., irradiance, pre-scaled base`: K_i × E_i/π, no CS
            let rows: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).take(9).collect();
            if rows.len() != 9 {
                return Err(format!("Filament sh.txt: expected 9 lines `(r, g, b);`, got {}", rows.len()));
            }
            for (i, line) in rows.iter().enumerate() {
                let inner = line
                    .trim()
                    .strip_prefix('(')
                    .and_then(|s| s.split_once(')'))
                    .map(|(a, _)| a)
                    .ok_or_else(|| format!("line {}: expected `(r, g, b);`, got {:?}", i + 1, line.trim()))?;
                let v: Vec<f64> = inner.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| format!("line {}: expected three numbers, got {inner:?}", i + 1))?;
                if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                    return Err(format!("line {}: expected three finite numbers, got {inner:?}", i + 1));
                }
                for rgb in 0..3 {
                    t[i * 3 + rgb] = v[rgb] / k[i];
                }
            }
            (false, Quantity::ExitRadiance)
        }
        _ => unreachable!(),
    };
    Ok(Sh { l_max: 2, channels: default_channels(3), coeffs: t, cs_phase, up: Up::Y, quantity, conventions: Map::new(), extra: Map::new() })
}

fn scale_by_intensity(t: &mut [f64], obj: &Value, what: &str, notes: &mut Vec<String>) -> Result<(), String> {
    match obj.get("intensity") {
        None => Ok(()),
        Some(v) => {
            let s = v.as_f64().filter(|s| s.is_finite()).ok_or_else(|| format!("{what}: intensity: expected a finite number, got {v}"))?;
            if s != 1.0 {
                notes.push(format!("{what}: intensity {s} multiplied into the coefficients"));
                t.iter_mut().for_each(|x| *x *= s);
            }
            Ok(())
        }
    }
}

// -------------------------------------------------------------------------------------------
// Converting
// -------------------------------------------------------------------------------------------

/// Degree-l factor turning `q` into irradiance (l ≤ 2), as `ylm_io::export`.
fn to_irradiance(q: Quantity, l: usize) -> f64 {
    match q {
        Quantity::Radiance => [PI, 2.0 * PI / 3.0, PI / 4.0][l],
        Quantity::Irradiance => 1.0,
        Quantity::ExitRadiance => PI,
    }
}

/// Bring `sh` to the frame and quantity the target declares (or, for engine targets,
/// to l ≤ 2: `ylm_io::export` turns frame and quantity itself).
fn convert(mut sh: Sh, target: &Spec, truncate: bool, notes: &mut Vec<String>) -> Result<Sh, String> {
    let core = |e: ylm_core::CoreError| e.to_string();
    let c = sh.c();
    if target.kind.is_engine() {
        if sh.l_max > 2 {
            if !truncate {
                return Err(format!(
                    "{} holds l <= 2 (9 coefficients per channel), the input has l_max = {}: pass --truncate to drop bands 3..{}",
                    target.text, sh.l_max, sh.l_max
                ));
            }
            notes.push(format!("--truncate: bands 3..{} dropped for {}", sh.l_max, target.text));
            sh.coeffs.truncate(9 * c);
            sh.l_max = 2;
        }
        return Ok(sh);
    }
    // the frame and quantity the target holds
    let (up, quantity) = match target.kind {
        Kind::Ylm => (target.up.unwrap_or(sh.up), target.quantity.unwrap_or(sh.quantity)),
        Kind::YlmNpy => (target.up.unwrap_or(Up::Z), target.quantity.unwrap_or(Quantity::Radiance)),
        _ => (Up::Z, target.quantity.unwrap_or(Quantity::Radiance)),
    };
    if up != sh.up {
        sh.coeffs = match up {
            Up::Z => cv::y_up_to_z_up(&sh.coeffs, sh.l_max, c, sh.cs_phase),
            Up::Y => cv::z_up_to_y_up(&sh.coeffs, sh.l_max, c, sh.cs_phase),
        }
        .map_err(core)?;
        notes.push(format!("turned from {} up to {} up (exact rotation, band by band) for {}", up_name(sh.up), up_name(up), target.text));
        sh.up = up;
    }
    if quantity != sh.quantity {
        if sh.l_max > 2 {
            let hint = if target.kind == Kind::Ylm { "add :".to_string() + sh.quantity.name() + " to --to, or leave the quantity out" } else { format!("add :{} to --to to declare it", sh.quantity.name()) };
            return Err(format!(
                "{} holds {}, the input is {} with l_max = {}: changing the quantity divides or multiplies by the clamped-cosine factors a_l, and a_3 = a_5 = ... = 0, so it is exact only for l_max <= 2; {hint}",
                target.text,
                quantity.name(),
                sh.quantity.name(),
                sh.l_max
            ));
        }
        for l in 0..=sh.l_max {
            let f = to_irradiance(sh.quantity, l) / to_irradiance(quantity, l);
            sh.coeffs[l * l * c..(l + 1) * (l + 1) * c].iter_mut().for_each(|v| *v *= f);
        }
        notes.push(format!("converted {} to {} (exact for l <= 2: a_l = pi, 2pi/3, pi/4) for {}", sh.quantity.name(), quantity.name(), target.text));
        if let Some(Value::String(u)) = sh.conventions.get("units") {
            let u = format!("{u} (converted from {} to {})", sh.quantity.name(), quantity.name());
            sh.conventions.insert("units".into(), Value::String(u));
        }
        sh.quantity = quantity;
    }
    Ok(sh)
}

// -------------------------------------------------------------------------------------------
// Writing
// -------------------------------------------------------------------------------------------

/// `(C, rest...)` channel-first arrays: drop the axis for one channel.
fn channel_first_shape(c: usize, rest: &[usize]) -> Vec<usize> {
    if c == 1 {
        rest.to_vec()
    } else {
        std::iter::once(c).chain(rest.iter().copied()).collect()
    }
}

fn write(sh: &Sh, target: &Spec, source: &Spec, notes: &mut Vec<String>) -> Result<Vec<u8>, String> {
    let core = |e: ylm_core::CoreError| e.to_string();
    let io = |e: ylm_io::IoError| e.to_string();
    let (l, c) = (sh.l_max, sh.c());
    let n = ylm_core::count(l);
    let rows_shape = if c == 1 { vec![n] } else { vec![n, c] };
    if target.kind.is_bare() && sh.channels.iter().enumerate().any(|(k, name)| *name != default_channels(c)[k]) {
        notes.push(format!("{}: a .npy has no channel names; the channels [{}] are in this order", target.text, sh.channels.join(", ")));
    }
    Ok(match target.kind {
        Kind::Ylm => {
            let mut coeffs = sh.coeffs.clone();
            let cs = target.cs.unwrap_or(sh.cs_phase);
            cv::set_cs_phase(&mut coeffs, l, c, sh.cs_phase, cs).map_err(core)?;
            let mut conventions = sh.conventions.clone();
            for (k, v) in [
                ("normalisation", json!("orthonormal")),
                ("cs_phase", json!(cs)),
                ("index", json!(INDEX)),
                ("up", json!(up_name(sh.up))),
                ("handedness", json!("right")),
                ("quantity", json!(sh.quantity.name())),
            ] {
                conventions.insert(k.into(), v);
            }
            if source.kind != Kind::Ylm {
                conventions.insert("converted_from".into(), json!(source.text));
            }
            let f = CoefficientsFile { l_max: l, channels: sh.channels.clone(), coefficients: coeffs, conventions, extra: sh.extra.clone() };
            f.to_json().into_bytes()
        }
        Kind::YlmNpy => {
            let mut coeffs = sh.coeffs.clone();
            cv::set_cs_phase(&mut coeffs, l, c, sh.cs_phase, target.cs.unwrap_or(true)).map_err(core)?;
            npy::encode(&rows_shape, &coeffs).map_err(io)?
        }
        Kind::Sphericart => npy::encode(&rows_shape, &cv::to_sphericart(&sh.coeffs, l, c, sh.cs_phase).map_err(core)?).map_err(io)?,
        Kind::E3nn(norm) => npy::encode(&rows_shape, &cv::to_e3nn(&sh.coeffs, l, c, sh.cs_phase, norm).map_err(core)?).map_err(io)?,
        Kind::Pyshtools(norm) => {
            let cilm = cv::to_pyshtools(&sh.coeffs, l, c, sh.cs_phase, norm, target.cs.unwrap_or(false)).map_err(core)?;
            npy::encode(&channel_first_shape(c, &[2, l + 1, l + 1]), &cilm).map_err(io)?
        }
        Kind::Healpy => {
            let alm = cv::to_healpy(&sh.coeffs, l, c, sh.cs_phase).map_err(core)?;
            let z: Vec<[f64; 2]> = alm.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
            npy::encode(&channel_first_shape(c, &[cv::n_alm(l)]), &z).map_err(io)?
        }
        Kind::Threejs | Kind::Gltf | Kind::Unity | Kind::Filament => {
            let units = sh.conventions.get("units").and_then(Value::as_str);
            let e = ShCoefficients { cs_phase: sh.cs_phase, up: sh.up, quantity: sh.quantity, units, ..ShCoefficients::new(&sh.coeffs, l, &sh.channels) };
            if sh.up == Up::Z {
                notes.push(format!("{}: turned from +Z up to the engine's +Y up (exact rotation)", target.text));
            }
            let native = match target.kind {
                Kind::Threejs => Quantity::Radiance,
                Kind::Gltf => Quantity::Irradiance,
                _ => Quantity::ExitRadiance,
            };
            if native != sh.quantity {
                notes.push(format!("{}: holds {}; converted from {} (exact for l <= 2)", target.text, native.name(), sh.quantity.name()));
            }
            export::export(target.kind.engine_target(), &e).map_err(io)?.into_bytes()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_refuse_clearly() {
        let s = parse_spec("pyshtools:ortho:cs:irradiance").unwrap();
        assert_eq!(s.kind, Kind::Pyshtools(PyshNorm::Ortho));
        assert_eq!((s.cs, s.quantity), (Some(true), Some(Quantity::Irradiance)));
        assert_eq!(parse_spec("ducc0").unwrap().kind, Kind::Healpy);
        assert_eq!(parse_spec("e3nn:norm").unwrap().kind, Kind::E3nn(E3nnNorm::Norm));
        let e = parse_spec("shtns").unwrap_err();
        assert!(e.contains("unknown format \"shtns\"") && e.contains("pyshtools"), "{e}");
        let e = parse_spec("healpy:cs").unwrap_err();
        assert!(e.contains("does not apply to healpy"), "{e}");
        assert!(parse_spec("threejs:irradiance").is_err());
        assert!(parse_spec("pyshtools:4pi:ortho").unwrap_err().contains("repeats"));
    }

    #[test]
    fn l_max_of_rows_needs_a_square() {
        assert_eq!(l_max_of_rows(&[9, 3], "x").unwrap(), (2, 3));
        assert_eq!(l_max_of_rows(&[16], "x").unwrap(), (3, 1));
        let e = l_max_of_rows(&[10, 3], "x").unwrap_err();
        assert!(e.contains("(l_max+1)^2") && e.contains("(10, 3)"), "{e}");
    }
}
