//! Numerical tests of `ylm_io::export`: every artefact is read back and evaluated the
//! way its engine does (a small interpreter for the emitted shader subset, the engines'
//! own basis formulas written out below with their sources), then compared with ylm's
//! evaluation of the same coefficients at ~100 random directions.
//!
//! The reference ("oracle") is an independent real-SH evaluation in (θ, φ) with the
//! unnormalised associated-Legendre recurrence and trigonometric azimuth — a different
//! algorithm from the exporter's Cartesian recurrence — pinned by
//! `oracle_matches_closed_forms` to the l ≤ 2 table of `docs/CONVENTIONS.md` (both phases)
//! and to the l = 3 closed forms. (ylm-core is not a dev-dependency of ylm-io: this
//! keeps the I/O crate's tests free of the maths crate's build.)

use std::collections::HashMap;
use std::f64::consts::PI;
use ylm_io::export::{self, Quantity, ShCoefficients, Up};
use ylm_io::IoError;

/// Printed in full (shortest round-trip f64) and read back in f64: only rounding is left.
const TOL_F64: f64 = 1e-12;
/// The same code run in f32 arithmetic (every literal and operation rounded to f32), as a
/// GPU does: f32 epsilon 6e-8 times the recurrence's error growth stays far below this.
const TOL_F32: f64 = 1e-5;
/// three.js evaluates with 6-digit constants (0.282095 …), at most 2.9e-6 relative off the
/// exact ones; measured against Σ|t_k b_k| (the size of the terms), not the sum.
const TOL_THREEJS: f64 = 1e-5;
/// Number of random directions per check (plus the 6 axis directions).
const N_DIRS: usize = 100;

// ---------------------------------------------------------------------------------------
// Randomness (seeded) and directions
// ---------------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    /// SplitMix64.
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

fn directions(seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Rng(seed);
    let mut d = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    for _ in 0..N_DIRS {
        let z = rng.sym();
        let phi = 2.0 * PI * rng.uniform();
        let s = (1.0 - z * z).sqrt();
        d.push([s * phi.cos(), s * phi.sin(), z]);
    }
    d
}

fn random_coeffs(seed: u64, l_max: usize, c: usize) -> Vec<f64> {
    let mut rng = Rng(seed);
    let mut v: Vec<f64> = (0..(l_max + 1) * (l_max + 1) * c)
        .map(|_| rng.sym())
        .collect();
    for dc in v.iter_mut().take(c) {
        *dc += 3.0; // a positive DC term, as light has
    }
    v
}

fn rgb() -> Vec<String> {
    ["R", "G", "B"].map(String::from).to_vec()
}

/// max |got − want| / max |want|.
fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-300);
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max)
        / scale
}

// ---------------------------------------------------------------------------------------
// Oracle: real SH in (θ, φ), docs/CONVENTIONS.md "Definition"
// ---------------------------------------------------------------------------------------

/// All y_i at a unit vector `d` (in the basis's own frame).
fn oracle_sh(l_max: usize, cs: bool, d: [f64; 3]) -> Vec<f64> {
    let theta = d[2].clamp(-1.0, 1.0).acos();
    let phi = d[1].atan2(d[0]);
    let (x, sx) = (theta.cos(), theta.sin());
    let mut out = vec![0.0; (l_max + 1) * (l_max + 1)];
    for m in 0..=l_max {
        // P_m^m = (−1)^m (2m−1)!! sin^m θ (with the CS phase), then the l-recurrence
        let mut pmm = 1.0;
        for k in 1..=m {
            pmm *= -((2 * k - 1) as f64) * sx;
        }
        let (mut p_prev, mut p) = (0.0, pmm);
        for l in m..=l_max {
            if l == m + 1 {
                (p_prev, p) = (p, x * (2 * m + 1) as f64 * pmm);
            } else if l > m + 1 {
                let pl =
                    ((2 * l - 1) as f64 * x * p - (l + m - 1) as f64 * p_prev) / (l - m) as f64;
                (p_prev, p) = (p, pl);
            }
            // K_l^m = sqrt((2l+1)/4π (l−m)!/(l+m)!)
            let mut ratio = 1.0;
            for k in (l - m + 1)..=(l + m) {
                ratio /= k as f64;
            }
            let k = ((2 * l + 1) as f64 / (4.0 * PI) * ratio).sqrt();
            let phase = if !cs && m % 2 == 1 { -1.0 } else { 1.0 };
            let i = l * (l + 1);
            if m == 0 {
                out[i] = k * p;
            } else {
                out[i + m] = phase * 2f64.sqrt() * k * p * (m as f64 * phi).cos();
                out[i - m] = phase * 2f64.sqrt() * k * p * (m as f64 * phi).sin();
            }
        }
    }
    out
}

/// ylm's own frame map: engine (x, y, z) → ylm (x, −z, y).
fn engine_to_ylm(e: [f64; 3]) -> [f64; 3] {
    [e[0], -e[2], e[1]]
}

/// Clamped-cosine factor per degree (l ≤ 2 here).
fn a_hat(l: usize) -> f64 {
    [PI, 2.0 * PI / 3.0, PI / 4.0][l]
}

/// Degree factor from `q` to irradiance.
fn to_e(q: Quantity, l: usize) -> f64 {
    match q {
        Quantity::Radiance => a_hat(l),
        Quantity::Irradiance => 1.0,
        Quantity::ExitRadiance => PI,
    }
}

/// ylm's value of the `want` quantity at an **engine** direction `e` (+y up,
/// right-handed), for the coefficients of `sh` (l_max ≤ 2 when `want` differs).
fn reference_at_engine(sh: &ShCoefficients, want: Quantity, e: [f64; 3]) -> Vec<f64> {
    let d = match sh.up {
        Up::Y => e,
        Up::Z => engine_to_ylm(e),
    };
    let y = oracle_sh(sh.l_max, sh.cs_phase, d);
    let c = sh.channels.len();
    let mut out = vec![0.0; c];
    for (i, yi) in y.iter().enumerate() {
        let l = (i as f64).sqrt() as usize;
        let f = if sh.quantity == want {
            1.0
        } else {
            to_e(sh.quantity, l) / to_e(want, l)
        };
        for (ch, o) in out.iter_mut().enumerate() {
            *o += f * sh.coeffs[i * c + ch] * yi;
        }
    }
    out
}

/// ylm's value at a direction in the coefficients' own frame (what the shaders take).
fn reference_own_frame(coeffs: &[f64], l_max: usize, c: usize, cs: bool, d: [f64; 3]) -> Vec<f64> {
    let y = oracle_sh(l_max, cs, d);
    (0..c)
        .map(|ch| {
            y.iter()
                .enumerate()
                .map(|(i, yi)| coeffs[i * c + ch] * yi)
                .sum()
        })
        .collect()
}

#[test]
fn oracle_matches_closed_forms() {
    for d in directions(1) {
        let [x, y, z] = d;
        // docs/CONVENTIONS.md, "The l <= 2 polynomials" (CS phase)
        let a = (3.0 / (4.0 * PI)).sqrt();
        let b = 0.5 * (15.0 / PI).sqrt();
        let l2 = [
            0.5 * (1.0 / PI).sqrt(),
            -a * y,
            a * z,
            -a * x,
            b * x * y,
            -b * y * z,
            0.25 * (5.0 / PI).sqrt() * (3.0 * z * z - 1.0),
            -b * x * z,
            0.25 * (15.0 / PI).sqrt() * (x * x - y * y),
        ];
        // l = 3 without the CS phase (Wikipedia, "Table of spherical harmonics", real
        // spherical harmonics, l = 3; also Sloan 2013 Appendix A1 up to sign)
        let l3 = [
            0.25 * (35.0 / (2.0 * PI)).sqrt() * y * (3.0 * x * x - y * y),
            0.5 * (105.0 / PI).sqrt() * x * y * z,
            0.25 * (21.0 / (2.0 * PI)).sqrt() * y * (5.0 * z * z - 1.0),
            0.25 * (7.0 / PI).sqrt() * z * (5.0 * z * z - 3.0),
            0.25 * (21.0 / (2.0 * PI)).sqrt() * x * (5.0 * z * z - 1.0),
            0.25 * (105.0 / PI).sqrt() * z * (x * x - y * y),
            0.25 * (35.0 / (2.0 * PI)).sqrt() * x * (x * x - 3.0 * y * y),
        ];
        let cs = oracle_sh(3, true, d);
        let no = oracle_sh(3, false, d);
        for i in 0..9 {
            let l = (i as f64).sqrt() as i64;
            let m = i as i64 - l * (l + 1);
            let s = if m % 2 != 0 { -1.0 } else { 1.0 };
            assert!((cs[i] - l2[i]).abs() < 1e-14, "CS i = {i} at {d:?}");
            assert!((no[i] - s * l2[i]).abs() < 1e-14, "no CS i = {i} at {d:?}");
        }
        for (k, want) in l3.iter().enumerate() {
            let m = k as i64 - 3;
            let s = if m % 2 != 0 { -1.0 } else { 1.0 };
            assert!((no[9 + k] - want).abs() < 1e-13, "l = 3, m = {m} at {d:?}");
            assert!(
                (cs[9 + k] - s * want).abs() < 1e-13,
                "l = 3 CS, m = {m} at {d:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// A tiny interpreter for the shader subset ylm emits
// ---------------------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Id(String),
    P(char),
}

fn tokenize(src: &str) -> Vec<Tok> {
    let b: Vec<char> = src.chars().collect();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let ch = b[i];
        if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && b.get(i + 1) == Some(&'/') {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if ch.is_ascii_alphabetic() || ch == '_' {
            let st = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(Tok::Id(b[st..i].iter().collect()));
        } else if ch.is_ascii_digit() {
            let st = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == '.') {
                i += 1;
            }
            if i < b.len() && (b[i] == 'e' || b[i] == 'E') {
                i += 1;
                if i < b.len() && (b[i] == '+' || b[i] == '-') {
                    i += 1;
                }
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            let text: String = b[st..i].iter().collect();
            out.push(Tok::Num(
                text.parse()
                    .unwrap_or_else(|_| panic!("bad number {text:?}")),
            ));
        } else {
            out.push(Tok::P(ch));
            i += 1;
        }
    }
    out
}

#[derive(Clone, Debug)]
enum Val {
    /// A scalar (len 1) or vector.
    V(Vec<f64>),
    /// A constant array.
    A(Vec<Vec<f64>>),
}

struct Interp {
    vars: HashMap<String, Val>,
    f32_mode: bool,
}

impl Interp {
    fn round(&self, v: f64) -> f64 {
        if self.f32_mode {
            v as f32 as f64
        } else {
            v
        }
    }

    fn vec(&self, v: Val) -> Vec<f64> {
        match v {
            Val::V(v) => v,
            Val::A(_) => panic!("array used as a value"),
        }
    }

    fn binop(&self, a: Vec<f64>, b: Vec<f64>, op: char) -> Vec<f64> {
        let n = a.len().max(b.len());
        assert!(
            a.len() == n || a.len() == 1,
            "shape mismatch {a:?} {op} {b:?}"
        );
        assert!(
            b.len() == n || b.len() == 1,
            "shape mismatch {a:?} {op} {b:?}"
        );
        (0..n)
            .map(|k| {
                let (x, y) = (
                    a[if a.len() == 1 { 0 } else { k }],
                    b[if b.len() == 1 { 0 } else { k }],
                );
                self.round(match op {
                    '+' => x + y,
                    '-' => x - y,
                    '*' => x * y,
                    _ => unreachable!(),
                })
            })
            .collect()
    }
}

struct Parser<'t> {
    t: &'t [Tok],
    pos: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Tok> {
        self.t.get(self.pos)
    }
    fn eat(&mut self, c: char) -> bool {
        if self.peek() == Some(&Tok::P(c)) {
            self.pos += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, c: char) {
        assert!(
            self.eat(c),
            "expected {c:?} at token {} ({:?})",
            self.pos,
            self.peek()
        );
    }

    fn expr(&mut self, it: &Interp) -> Val {
        let mut v = self.term(it);
        loop {
            if self.eat('+') {
                let r = self.term(it);
                v = Val::V(it.binop(it.vec(v), it.vec(r), '+'));
            } else if self.eat('-') {
                let r = self.term(it);
                v = Val::V(it.binop(it.vec(v), it.vec(r), '-'));
            } else {
                return v;
            }
        }
    }

    fn term(&mut self, it: &Interp) -> Val {
        let mut v = self.unary(it);
        while self.eat('*') {
            let r = self.unary(it);
            v = Val::V(it.binop(it.vec(v), it.vec(r), '*'));
        }
        v
    }

    fn unary(&mut self, it: &Interp) -> Val {
        if self.eat('-') {
            let v = it.vec(self.unary(it));
            return Val::V(v.into_iter().map(|x| -x).collect());
        }
        let mut v = self.primary(it);
        loop {
            if self.eat('.') {
                let Some(Tok::Id(f)) = self.peek().cloned() else {
                    panic!("expected a component")
                };
                self.pos += 1;
                let k = "xyzw"
                    .find(f.as_str())
                    .unwrap_or_else(|| panic!("component {f}"));
                v = Val::V(vec![it.vec(v)[k]]);
            } else if self.eat('[') {
                let Some(Tok::Num(k)) = self.peek().cloned() else {
                    panic!("expected a literal index")
                };
                self.pos += 1;
                self.expect(']');
                let Val::A(a) = v else {
                    panic!("indexing a non-array")
                };
                v = Val::V(a[k as usize].clone());
            } else {
                return v;
            }
        }
    }

    fn list(&mut self, it: &Interp, close: char) -> Vec<Val> {
        let mut args = Vec::new();
        if self.eat(close) {
            return args;
        }
        loop {
            args.push(self.expr(it));
            if self.eat(close) {
                return args;
            }
            self.expect(',');
        }
    }

    fn primary(&mut self, it: &Interp) -> Val {
        match self.peek().cloned() {
            Some(Tok::Num(v)) => {
                self.pos += 1;
                Val::V(vec![it.round(v)])
            }
            Some(Tok::P('(')) => {
                self.pos += 1;
                let v = self.expr(it);
                self.expect(')');
                v
            }
            Some(Tok::P('{')) => {
                // HLSL initializer list
                self.pos += 1;
                let items = self.list(it, '}');
                Val::A(items.into_iter().map(|v| it.vec(v)).collect())
            }
            Some(Tok::Id(name)) => {
                self.pos += 1;
                let mut is_array = name == "array";
                if ["vec2", "vec3", "vec4", "array"].contains(&name.as_str()) && self.eat('<') {
                    let mut depth = 1;
                    while depth > 0 {
                        match self.peek() {
                            Some(Tok::P('<')) => depth += 1,
                            Some(Tok::P('>')) => depth -= 1,
                            None => panic!("unclosed <"),
                            _ => {}
                        }
                        self.pos += 1;
                    }
                }
                // `vec3[9](...)`: an array constructor (`K[3]` alone is indexing, below)
                if self.peek() == Some(&Tok::P('['))
                    && self.t.get(self.pos + 3) == Some(&Tok::P('('))
                {
                    self.pos += 3;
                    is_array = true;
                }
                if self.eat('(') {
                    let args = self.list(it, ')');
                    if is_array {
                        Val::A(args.into_iter().map(|v| it.vec(v)).collect())
                    } else {
                        Val::V(args.into_iter().flat_map(|v| it.vec(v)).collect())
                    }
                } else {
                    it.vars
                        .get(&name)
                        .cloned()
                        .unwrap_or_else(|| panic!("unknown variable {name}"))
                }
            }
            t => panic!("unexpected token {t:?} at {}", self.pos),
        }
    }
}

/// Split at depth-0 `;`.
fn statements(t: &[Tok]) -> Vec<&[Tok]> {
    let (mut out, mut depth, mut st) = (Vec::new(), 0i32, 0);
    for (k, tok) in t.iter().enumerate() {
        match tok {
            Tok::P('(') | Tok::P('[') | Tok::P('{') => depth += 1,
            Tok::P(')') | Tok::P(']') | Tok::P('}') => depth -= 1,
            Tok::P(';') if depth == 0 => {
                out.push(&t[st..k]);
                st = k + 1;
            }
            _ => {}
        }
    }
    assert!(t[st..].is_empty(), "trailing tokens {:?}", &t[st..]);
    out
}

/// Run one statement; `Some(value)` for `return`.
fn exec(stmt: &[Tok], it: &mut Interp) -> Option<Vec<f64>> {
    if stmt.first() == Some(&Tok::Id("return".into())) {
        let mut p = Parser {
            t: &stmt[1..],
            pos: 0,
        };
        let v = it.vec(p.expr(it));
        assert_eq!(p.pos, stmt.len() - 1, "unparsed tokens in return");
        return Some(v);
    }
    let eq = stmt
        .iter()
        .position(|t| *t == Tok::P('='))
        .expect("an assignment");
    let compound = match stmt.get(eq.wrapping_sub(1)) {
        Some(Tok::P(c)) if *c == '+' || *c == '-' => Some(*c),
        _ => None,
    };
    let mut p = Parser {
        t: &stmt[eq + 1..],
        pos: 0,
    };
    let v = p.expr(it);
    assert_eq!(p.pos, stmt.len() - eq - 1, "unparsed tokens in {stmt:?}");
    if let Some(op) = compound {
        let Tok::Id(name) = &stmt[eq - 2] else {
            panic!("compound target")
        };
        let old = it.vec(it.vars[name].clone());
        let new = it.binop(old, it.vec(v), op);
        it.vars.insert(name.clone(), Val::V(new));
    } else {
        let mut lhs = &stmt[..eq];
        if lhs.last() == Some(&Tok::P(']')) {
            lhs = &lhs[..lhs.len() - 3];
        }
        let Some(Tok::Id(name)) = lhs.last() else {
            panic!("declaration without a name: {stmt:?}")
        };
        it.vars.insert(name.clone(), v);
    }
    None
}

/// A parsed snippet: module-scope statements and the body of `ylm_sh_eval`.
struct Program {
    module: Vec<Tok>,
    body: Vec<Tok>,
}

fn parse_program(src: &str) -> Program {
    let t = tokenize(src);
    let f = t
        .iter()
        .position(|x| *x == Tok::Id("ylm_sh_eval".into()))
        .expect("ylm_sh_eval");
    let module_end = t[..f]
        .iter()
        .rposition(|x| *x == Tok::P(';'))
        .map_or(0, |k| k + 1);
    let open = f + t[f..]
        .iter()
        .position(|x| *x == Tok::P('{'))
        .expect("function body");
    let mut depth = 0;
    let mut close = open;
    for (k, tok) in t.iter().enumerate().skip(open) {
        match tok {
            Tok::P('{') => depth += 1,
            Tok::P('}') => {
                depth -= 1;
                if depth == 0 {
                    close = k;
                    break;
                }
            }
            _ => {}
        }
    }
    assert_eq!(close + 1, t.len(), "tokens after the function");
    Program {
        module: t[..module_end].to_vec(),
        body: t[open + 1..close].to_vec(),
    }
}

fn run_program(p: &Program, n: [f64; 3], f32_mode: bool) -> Vec<f64> {
    let mut it = Interp {
        vars: HashMap::new(),
        f32_mode,
    };
    for s in statements(&p.module) {
        assert!(exec(s, &mut it).is_none());
    }
    it.vars
        .insert("n".into(), Val::V(n.iter().map(|v| it.round(*v)).collect()));
    for s in statements(&p.body) {
        if let Some(v) = exec(s, &mut it) {
            return v;
        }
    }
    panic!("no return")
}

#[test]
fn interpreter_reads_the_subset() {
    let src = "// c\nconst vec3 K[2] = vec3[2](vec3(1.0, 2.0, 3.0), vec3(0.5, 0.5, 0.5));\n\
               vec3 ylm_sh_eval(vec3 n) {\n float a = 2.0 * n.y - 1e-1;\n vec3 r = K[0] * a;\n r -= K[1] * (n.x * 4.0);\n return r;\n}\n";
    let p = parse_program(src);
    let v = run_program(&p, [1.0, 2.0, 0.0], false);
    assert_eq!(v, vec![3.9 - 2.0, 7.8 - 2.0, 11.7 - 2.0]);
}

// ---------------------------------------------------------------------------------------
// Shaders
// ---------------------------------------------------------------------------------------

/// One export function, e.g. `export::glsl`.
type ExportFn = fn(&ShCoefficients) -> Result<String, IoError>;

fn shader_fn(lang: &str) -> ExportFn {
    match lang {
        "glsl" => export::glsl,
        "hlsl" => export::hlsl,
        "wgsl" => export::wgsl,
        _ => unreachable!(),
    }
}

/// Evaluate the snippet at every direction (in the coefficients' own frame) and compare.
fn check_shader(lang: &str, sh: &ShCoefficients, f32_mode: bool, tol: f64) {
    let src = shader_fn(lang)(sh).unwrap();
    let p = parse_program(&src);
    let c = sh.channels.len();
    let (mut got, mut want) = (Vec::new(), Vec::new());
    for d in directions(7 + sh.l_max as u64) {
        got.extend(run_program(&p, d, f32_mode));
        want.extend(reference_own_frame(sh.coeffs, sh.l_max, c, sh.cs_phase, d));
    }
    let e = rel_err(&got, &want);
    assert!(
        e < tol,
        "{lang} l_max = {} cs = {} f32 = {f32_mode}: error {e:e} >= {tol:e}",
        sh.l_max,
        sh.cs_phase
    );
}

#[test]
fn shaders_evaluate_to_ylm() {
    let names = rgb();
    for lang in ["glsl", "hlsl", "wgsl"] {
        for l_max in [0, 1, 2, 3, 4, 6, 8] {
            for cs in [true, false] {
                let c = random_coeffs(100 + l_max as u64, l_max, 3);
                let sh = ShCoefficients {
                    cs_phase: cs,
                    ..ShCoefficients::new(&c, l_max, &names)
                };
                check_shader(lang, &sh, false, TOL_F64);
                check_shader(lang, &sh, true, TOL_F32);
            }
        }
    }
}

#[test]
fn shaders_at_the_degree_limit_in_f32() {
    let names = rgb();
    let l_max = export::MAX_SHADER_L_MAX;
    let c = random_coeffs(5, l_max, 3);
    let sh = ShCoefficients::new(&c, l_max, &names);
    for lang in ["glsl", "wgsl"] {
        check_shader(lang, &sh, false, TOL_F64);
        check_shader(lang, &sh, true, TOL_F32);
    }
}

#[test]
fn shaders_take_one_to_four_channels() {
    for c in 1..=4 {
        let names: Vec<String> = (0..c).map(|k| format!("c{k}")).collect();
        let coeffs = random_coeffs(40 + c as u64, 3, c);
        let sh = ShCoefficients::new(&coeffs, 3, &names);
        for lang in ["glsl", "hlsl", "wgsl"] {
            check_shader(lang, &sh, false, TOL_F64);
        }
    }
}

#[test]
fn shader_tests_detect_a_wrong_phase() {
    // the comparison can fail: CS coefficients read as no-CS are far off
    let names = rgb();
    let c = random_coeffs(9, 2, 3);
    let sh = ShCoefficients::new(&c, 2, &names);
    let p = parse_program(&export::glsl(&sh).unwrap());
    let (mut got, mut wrong) = (Vec::new(), Vec::new());
    for d in directions(3) {
        got.extend(run_program(&p, d, false));
        wrong.extend(reference_own_frame(&c, 2, 3, false, d));
    }
    assert!(rel_err(&got, &wrong) > 0.05);
}

#[test]
fn shader_headers_state_the_conventions() {
    let names = rgb();
    let c = random_coeffs(2, 2, 3);
    let z = ShCoefficients {
        units: Some("W m^-2 sr^-1"),
        ..ShCoefficients::new(&c, 2, &names)
    };
    let y = ShCoefficients {
        up: Up::Y,
        cs_phase: false,
        quantity: Quantity::Irradiance,
        ..z
    };
    let g = export::glsl(&z).unwrap();
    for want in [
        "orthonormal",
        "Condon-Shortley phase: included",
        "+z up",
        "ylm_sh_eval(vec3(n.x, -n.z, n.y))",
        "Quantity: radiance",
        "Units: W m^-2 sr^-1",
        "Channels: R, G, B",
        "vec3 ylm_sh_eval(vec3 n)",
        "const vec3 YLM_SH_C[9]",
    ] {
        assert!(g.contains(want), "GLSL header lacks {want:?}:\n{g}");
    }
    let h = export::hlsl(&y).unwrap();
    for want in [
        "Condon-Shortley phase: not included",
        "+y up",
        "Quantity: irradiance",
        "float3 ylm_sh_eval(float3 n)",
        "static const float3 YLM_SH_C[9]",
    ] {
        assert!(h.contains(want), "HLSL lacks {want:?}:\n{h}");
    }
    let w = export::wgsl(&z).unwrap();
    for want in [
        "fn ylm_sh_eval(n: vec3<f32>) -> vec3<f32>",
        "const YLM_SH_C = array<vec3<f32>, 9>",
        "ylm_sh_eval(vec3<f32>(n.x, -n.z, n.y))",
    ] {
        assert!(w.contains(want), "WGSL lacks {want:?}:\n{w}");
    }
    for s in [&g, &h, &w] {
        assert!(s.is_ascii(), "shader text must be ASCII");
    }
}

/// Validate the WGSL and GLSL snippets with `naga` (wgpu's shader translator) when it is
/// installed; there is no HLSL validator here, HLSL is checked by the interpreter only.
#[test]
fn shaders_compile_with_naga_if_available() {
    if std::process::Command::new("naga")
        .arg("--help")
        .output()
        .is_err()
    {
        eprintln!("skipping: `naga` not found on PATH (cargo install naga-cli to enable)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("ylm-export-naga-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let names = rgb();
    for (l_max, c) in [(0, 3), (2, 3), (4, 3), (3, 1), (2, 4)] {
        let names: Vec<String> = if c == 3 {
            names.clone()
        } else {
            (0..c).map(|k| format!("c{k}")).collect()
        };
        let coeffs = random_coeffs(3, l_max, c);
        let sh = ShCoefficients::new(&coeffs, l_max, &names);
        let wgsl_path = dir.join(format!("sh_{l_max}_{c}.wgsl"));
        std::fs::write(&wgsl_path, export::wgsl(&sh).unwrap()).unwrap();
        let glsl_path = dir.join(format!("sh_{l_max}_{c}.frag"));
        let ty = ["float", "vec2", "vec3", "vec4"][c - 1];
        let splat = if c == 4 {
            "v".to_string()
        } else {
            format!("vec4(v{}, 1.0)", ", 0.0".repeat(3 - c))
        };
        std::fs::write(
            &glsl_path,
            format!(
                "#version 450\n{}\nlayout(location = 0) out vec4 o_color;\nvoid main() {{\n    {ty} v = ylm_sh_eval(normalize(vec3(0.3, 0.4, 0.5)));\n    o_color = {splat};\n}}\n",
                export::glsl(&sh).unwrap()
            ),
        )
        .unwrap();
        for path in [&wgsl_path, &glsl_path] {
            let mut cmd = std::process::Command::new("naga");
            if path.extension().is_some_and(|e| e == "frag") {
                cmd.args(["--input-kind", "glsl", "--shader-stage", "frag"]);
            }
            let out = cmd.arg(path).output().unwrap();
            assert!(
                out.status.success(),
                "naga rejected {}:\n{}\n{}",
                path.display(),
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------
// A minimal JSON reader (the exports are small)
// ---------------------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
enum Json {
    Num(f64),
    Str(String),
    Arr(Vec<Json>),
    Obj(Vec<(String, Json)>),
    Bool(bool),
    Null,
}

impl Json {
    fn get(&self, key: &str) -> &Json {
        let Json::Obj(m) = self else {
            panic!("not an object")
        };
        &m.iter()
            .find(|(k, _)| k == key)
            .unwrap_or_else(|| panic!("no key {key}"))
            .1
    }
    fn arr(&self) -> &[Json] {
        let Json::Arr(a) = self else {
            panic!("not an array: {self:?}")
        };
        a
    }
    fn num(&self) -> f64 {
        let Json::Num(v) = self else {
            panic!("not a number: {self:?}")
        };
        *v
    }
    fn str(&self) -> &str {
        let Json::Str(s) = self else {
            panic!("not a string: {self:?}")
        };
        s
    }
}

fn parse_json(s: &str) -> Json {
    fn ws(b: &[u8], i: &mut usize) {
        while *i < b.len() && b[*i].is_ascii_whitespace() {
            *i += 1;
        }
    }
    fn string(b: &[u8], i: &mut usize) -> String {
        assert_eq!(b[*i], b'"');
        *i += 1;
        let mut out = Vec::new();
        while b[*i] != b'"' {
            if b[*i] == b'\\' {
                *i += 1;
                match b[*i] {
                    b'n' => out.push(b'\n'),
                    b'u' => {
                        let code = u32::from_str_radix(
                            std::str::from_utf8(&b[*i + 1..*i + 5]).unwrap(),
                            16,
                        )
                        .unwrap();
                        out.extend(char::from_u32(code).unwrap().to_string().bytes());
                        *i += 4;
                    }
                    c => out.push(c),
                }
            } else {
                out.push(b[*i]);
            }
            *i += 1;
        }
        *i += 1;
        String::from_utf8(out).unwrap()
    }
    fn value(b: &[u8], i: &mut usize) -> Json {
        ws(b, i);
        let v = match b[*i] {
            b'{' => {
                *i += 1;
                let mut m = Vec::new();
                ws(b, i);
                if b[*i] == b'}' {
                    *i += 1;
                } else {
                    loop {
                        ws(b, i);
                        let k = string(b, i);
                        ws(b, i);
                        assert_eq!(b[*i], b':');
                        *i += 1;
                        m.push((k, value(b, i)));
                        ws(b, i);
                        *i += 1;
                        if b[*i - 1] == b'}' {
                            break;
                        }
                        assert_eq!(b[*i - 1], b',', "bad object");
                    }
                }
                Json::Obj(m)
            }
            b'[' => {
                *i += 1;
                let mut a = Vec::new();
                ws(b, i);
                if b[*i] == b']' {
                    *i += 1;
                } else {
                    loop {
                        a.push(value(b, i));
                        ws(b, i);
                        *i += 1;
                        if b[*i - 1] == b']' {
                            break;
                        }
                        assert_eq!(b[*i - 1], b',', "bad array");
                    }
                }
                Json::Arr(a)
            }
            b'"' => Json::Str(string(b, i)),
            b't' => {
                *i += 4;
                Json::Bool(true)
            }
            b'f' => {
                *i += 5;
                Json::Bool(false)
            }
            b'n' => {
                *i += 4;
                Json::Null
            }
            _ => {
                let st = *i;
                while *i < b.len()
                    && matches!(b[*i], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9')
                {
                    *i += 1;
                }
                let t = std::str::from_utf8(&b[st..*i]).unwrap();
                Json::Num(
                    t.parse()
                        .unwrap_or_else(|_| panic!("bad JSON number {t:?}")),
                )
            }
        };
        ws(b, i);
        v
    }
    let b = s.as_bytes();
    let mut i = 0;
    let v = value(b, &mut i);
    assert_eq!(i, b.len(), "trailing JSON");
    v
}

// ---------------------------------------------------------------------------------------
// Fixed-size targets
// ---------------------------------------------------------------------------------------

/// Every input variant the fixed-size targets must handle.
fn fixed_inputs() -> Vec<(Vec<f64>, bool, Up, Quantity)> {
    let mut v = Vec::new();
    let mut seed = 300;
    for cs in [true, false] {
        for up in [Up::Z, Up::Y] {
            for q in [
                Quantity::Radiance,
                Quantity::Irradiance,
                Quantity::ExitRadiance,
            ] {
                seed += 1;
                v.push((random_coeffs(seed, 2, 3), cs, up, q));
            }
        }
    }
    v
}

/// three.js `SphericalHarmonics3.getAt` and `getIrradianceAt`, written out from
/// mrdoob/three.js `src/math/SphericalHarmonics3.js` (its 6-digit constants and order).
fn threejs_get_at(sh9: &[[f64; 3]], n: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let [x, y, z] = n;
    let basis = [
        0.282095,
        0.488603 * y,
        0.488603 * z,
        0.488603 * x,
        1.092548 * (x * y),
        1.092548 * (y * z),
        0.315392 * (3.0 * z * z - 1.0),
        1.092548 * (x * z),
        0.546274 * (x * x - y * y),
    ];
    let irr = [
        0.886227,
        2.0 * 0.511664 * y,
        2.0 * 0.511664 * z,
        2.0 * 0.511664 * x,
        2.0 * 0.429043 * x * y,
        2.0 * 0.429043 * y * z,
        0.743125 * z * z - 0.247708,
        2.0 * 0.429043 * x * z,
        0.429043 * (x * x - y * y),
    ];
    let (mut r, mut e, mut s) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for k in 0..9 {
        for ch in 0..3 {
            r[ch] += sh9[k][ch] * basis[k];
            e[ch] += sh9[k][ch] * irr[k];
            s[ch] += (sh9[k][ch] * basis[k]).abs();
        }
    }
    (r, e, s)
}

#[test]
fn threejs_getat_equals_ylm() {
    let names = rgb();
    for (c, cs, up, q) in fixed_inputs() {
        let sh = ShCoefficients {
            cs_phase: cs,
            up,
            quantity: q,
            ..ShCoefficients::new(&c, 2, &names)
        };
        let j = parse_json(&export::threejs(&sh).unwrap());
        assert_eq!(j.get("type").str(), "LightProbe");
        assert_eq!(j.get("intensity").num(), 1.0);
        let flat: Vec<f64> = j.get("sh").arr().iter().map(Json::num).collect();
        assert_eq!(flat.len(), 27);
        let sh9: Vec<[f64; 3]> = flat.chunks(3).map(|v| [v[0], v[1], v[2]]).collect();
        let (mut worst_r, mut worst_e) = (0.0f64, 0.0f64);
        for d in directions(11) {
            let (r, e, scale) = threejs_get_at(&sh9, d);
            let want_r = reference_at_engine(&sh, Quantity::Radiance, d);
            let want_e = reference_at_engine(&sh, Quantity::Irradiance, d);
            // getIrradianceAt's constants carry their own rounding: scale by the same terms
            let scale_e: f64 = scale.iter().sum::<f64>() * PI;
            for ch in 0..3 {
                worst_r = worst_r.max((r[ch] - want_r[ch]).abs() / scale[ch]);
                worst_e = worst_e.max((e[ch] - want_e[ch]).abs() / scale_e);
            }
        }
        assert!(
            worst_r < TOL_THREEJS,
            "three.js getAt ({cs}, {up:?}, {q:?}): {worst_r:e}"
        );
        assert!(
            worst_e < TOL_THREEJS,
            "three.js getIrradianceAt ({cs}, {up:?}, {q:?}): {worst_e:e}"
        );
    }
}

#[test]
fn threejs_test_detects_a_missing_frame_change() {
    // +z-up coefficients exported as if they were +y up must fail the same comparison
    let names = rgb();
    let c = random_coeffs(77, 2, 3);
    let z = ShCoefficients::new(&c, 2, &names);
    let wrong = ShCoefficients { up: Up::Y, ..z };
    let j = parse_json(&export::threejs(&wrong).unwrap());
    let flat: Vec<f64> = j.get("sh").arr().iter().map(Json::num).collect();
    let sh9: Vec<[f64; 3]> = flat.chunks(3).map(|v| [v[0], v[1], v[2]]).collect();
    let worst = directions(11)
        .into_iter()
        .map(|d| {
            let (r, _, s) = threejs_get_at(&sh9, d);
            let w = reference_at_engine(&z, Quantity::Radiance, d);
            (0..3)
                .map(|ch| (r[ch] - w[ch]).abs() / s[ch])
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(worst > 0.05, "{worst}");
}

/// Babylon.js `SH3ylmBasisConstants` × `SH3ylmBasisTrigonometricTerms`
/// (packages/dev/core/src/Maths/sphericalPolynomial.ts), the EXT_lights_image_based loader's basis.
fn babylon_basis(n: [f64; 3]) -> [f64; 9] {
    let [x, y, z] = n;
    let k = [
        (1.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (3.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (15.0 / (4.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (5.0 / (16.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (15.0 / (16.0 * PI)).sqrt(),
    ];
    let t = [
        1.0,
        y,
        z,
        x,
        x * y,
        y * z,
        3.0 * z * z - 1.0,
        x * z,
        x * x - y * y,
    ];
    std::array::from_fn(|i| k[i] * t[i])
}

#[test]
fn gltf_irradiance_equals_ylm() {
    let names = rgb();
    for (c, cs, up, q) in fixed_inputs() {
        let sh = ShCoefficients {
            cs_phase: cs,
            up,
            quantity: q,
            ..ShCoefficients::new(&c, 2, &names)
        };
        let j = parse_json(&export::gltf(&sh).unwrap());
        let light = &j.get("lights").arr()[0];
        assert_eq!(light.get("intensity").num(), 1.0);
        let rot: Vec<f64> = light.get("rotation").arr().iter().map(Json::num).collect();
        assert_eq!(rot, [0.0, 0.0, 0.0, 1.0]);
        let coef: Vec<Vec<f64>> = light
            .get("irradianceCoefficients")
            .arr()
            .iter()
            .map(|r| r.arr().iter().map(Json::num).collect())
            .collect();
        assert_eq!(coef.len(), 9);
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for d in directions(13) {
            let b = babylon_basis(d);
            got.extend((0..3).map(|ch| coef.iter().zip(&b).map(|(r, bi)| r[ch] * bi).sum::<f64>()));
            want.extend(reference_at_engine(&sh, Quantity::Irradiance, d));
        }
        let e = rel_err(&got, &want);
        assert!(e < TOL_F64, "glTF ({cs}, {up:?}, {q:?}): {e:e}");
    }
}

/// Parse `sh[rgb, i] = <value>f;` lines of the Unity snippet.
fn parse_unity(src: &str) -> [[f64; 9]; 3] {
    let mut u = [[f64::NAN; 9]; 3];
    for line in src.lines() {
        let line = line.trim();
        let Some(rest) = line.strip_prefix("sh[") else {
            continue;
        };
        let (idx, rest) = rest.split_once("] = ").unwrap();
        let (a, b) = idx.split_once(", ").unwrap();
        let v = rest.split_once("f;").unwrap().0;
        u[a.parse::<usize>().unwrap()][b.parse::<usize>().unwrap()] = v.parse().unwrap();
    }
    assert!(
        u.iter().flatten().all(|v| v.is_finite()),
        "27 values expected"
    );
    u
}

/// Unity's shader evaluation of a `SphericalHarmonicsL2` (UnityCG.cginc `ShadeSH9` =
/// `SHEvalLinearL0L1` + `SHEvalLinearL2` on the constants of
/// `GetShaderConstantsFromNormalizedSH`, as pema99/SHTools `GetShaderCoefficients`):
/// SHA = (sh3, sh1, sh2, sh0 − sh6), SHB = (sh4, sh5, 3 sh6, sh7), SHC = sh8.
fn unity_shade_sh9(u: &[[f64; 9]; 3], n: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = n;
    std::array::from_fn(|ch| {
        let s = &u[ch];
        let sha = [s[3], s[1], s[2], s[0] - s[6]];
        let shb = [s[4], s[5], 3.0 * s[6], s[7]];
        let l01 = sha[0] * x + sha[1] * y + sha[2] * z + sha[3];
        let vb = [x * y, y * z, z * z, z * x];
        let l2 = (0..4).map(|k| shb[k] * vb[k]).sum::<f64>() + s[8] * (x * x - y * y);
        l01 + l2
    })
}

#[test]
fn unity_shadesh9_equals_ylm_exit_radiance() {
    let names = rgb();
    for (c, cs, up, q) in fixed_inputs() {
        let sh = ShCoefficients {
            cs_phase: cs,
            up,
            quantity: q,
            ..ShCoefficients::new(&c, 2, &names)
        };
        let src = export::unity(&sh).unwrap();
        assert!(
            src.contains("SphericalHarmonicsL2") && src.contains("using UnityEngine.Rendering;")
        );
        let u = parse_unity(&src);
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for d in directions(17) {
            // d is a Unity (left-handed, +y up) direction; right-handed = (x, y, −z)
            got.extend(unity_shade_sh9(&u, d));
            want.extend(reference_at_engine(
                &sh,
                Quantity::ExitRadiance,
                [d[0], d[1], -d[2]],
            ));
        }
        let e = rel_err(&got, &want);
        assert!(e < TOL_F64, "Unity ({cs}, {up:?}, {q:?}): {e:e}");
    }
}

#[test]
fn unity_ambient_light_convention() {
    // Unity's AddAmbientLight(color) adds `color` to sh[rgb, 0] and the probe then renders
    // `color`: a uniform radiance L has exit radiance L, so sh[rgb, 0] must be L.
    let names = rgb();
    let l = [0.25, 0.5, 2.0];
    let dc: Vec<f64> = l.iter().map(|v| v * (4.0 * PI).sqrt()).collect(); // c_00 = L sqrt(4π)
    let u = parse_unity(&export::unity(&ShCoefficients::new(&dc, 0, &names)).unwrap());
    for ch in 0..3 {
        assert!((u[ch][0] - l[ch]).abs() < 1e-15, "{:?}", u[ch]);
        assert!(u[ch][1..].iter().all(|v| *v == 0.0));
    }
}

/// Parse Filament's `sh.txt`, checking cmgen's exact line format.
fn parse_filament(src: &str) -> Vec<[f64; 3]> {
    let lines: Vec<&str> = src.lines().collect();
    assert_eq!(lines.len(), 9, "sh.txt has 9 lines");
    let names = [
        "L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22",
    ];
    lines
        .iter()
        .zip(names)
        .map(|(line, name)| {
            let (vals, comment) = line.split_once("); // ").unwrap();
            assert_eq!(comment, format!("{name}, irradiance, pre-scaled base"));
            let vals = vals.strip_prefix('(').unwrap();
            let f: Vec<&str> = vals.split(", ").collect();
            assert_eq!(f.len(), 3);
            let v: Vec<f64> = f.iter().map(|s| s.trim().parse().unwrap()).collect();
            for (s, x) in f.iter().zip(&v) {
                // std::fixed << std::setprecision(15) << std::setw(18)
                assert_eq!(*s, format!("{x:18.15}"), "field format");
            }
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// Filament's `Irradiance_SphericalHarmonics` before its `max(…, 0)`
/// (google/filament shaders/src/light_indirect.fs): poly = (1, y, z, x, yx, yz, 3z²−1, zx, x²−y²).
fn filament_irradiance_sh(sh: &[[f64; 3]], n: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = n;
    let p = [
        1.0,
        y,
        z,
        x,
        y * x,
        y * z,
        3.0 * z * z - 1.0,
        z * x,
        x * x - y * y,
    ];
    std::array::from_fn(|ch| (0..9).map(|i| sh[i][ch] * p[i]).sum())
}

#[test]
fn filament_sh_txt_equals_ylm_exit_radiance() {
    let names = rgb();
    for (c, cs, up, q) in fixed_inputs() {
        let sh = ShCoefficients {
            cs_phase: cs,
            up,
            quantity: q,
            ..ShCoefficients::new(&c, 2, &names)
        };
        let f = parse_filament(&export::filament(&sh).unwrap());
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for d in directions(19) {
            got.extend(filament_irradiance_sh(&f, d));
            want.extend(reference_at_engine(&sh, Quantity::ExitRadiance, d));
        }
        let e = rel_err(&got, &want);
        // %.15f keeps 5e-16 absolute: still far inside TOL_F64 for values of order 1
        assert!(e < TOL_F64, "Filament ({cs}, {up:?}, {q:?}): {e:e}");
    }
}

#[test]
fn rgb_channels_are_reordered_and_low_degrees_padded() {
    let c = random_coeffs(21, 2, 3);
    let bgr_names: Vec<String> = ["b", "g", "r"].map(String::from).to_vec();
    let bgr: Vec<f64> = c.chunks(3).flat_map(|r| [r[2], r[1], r[0]]).collect();
    let names = rgb();
    for target in ["threejs", "gltf", "unity", "filament"] {
        let a = export::export(target, &ShCoefficients::new(&c, 2, &names)).unwrap();
        let b = export::export(target, &ShCoefficients::new(&bgr, 2, &bgr_names)).unwrap();
        assert_eq!(a, b, "{target}: channel order");
        // l_max = 1 equals l_max = 2 with a zero band 2
        let mut padded = c.clone();
        padded[12..].fill(0.0);
        let a = export::export(target, &ShCoefficients::new(&c[..12], 1, &names)).unwrap();
        let b = export::export(target, &ShCoefficients::new(&padded, 2, &names)).unwrap();
        assert_eq!(a.replace("l_max = 1", "l_max = 2"), b, "{target}: padding");
    }
}

// ---------------------------------------------------------------------------------------
// The frame change
// ---------------------------------------------------------------------------------------

#[test]
fn frame_change_matches_the_hand_derived_blocks() {
    // With the CS phase, ylm (x, y, z) = engine (x, −z, y) gives
    // l = 1: d_{1,-1} = −c_{1,0}, d_{1,0} = c_{1,-1}, d_{1,1} = c_{1,1};
    // l = 2: d_{2,-2} = −c_{2,1}, d_{2,-1} = −c_{2,-1}, d_{2,0} = −c_{2,0}/2 − (√3/2) c_{2,2},
    //        d_{2,1} = c_{2,-2}, d_{2,2} = −(√3/2) c_{2,0} + c_{2,2}/2
    // (substitute into the l ≤ 2 polynomials of docs/CONVENTIONS.md and use x²+y²+z² = 1).
    let h = 3f64.sqrt() / 2.0;
    let l1 = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    #[rustfmt::skip]
    let l2 = [
        0.0, 0.0, 0.0, -1.0, 0.0,
        0.0, -1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, -0.5, 0.0, -h,
        1.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, -h, 0.0, 0.5,
    ];
    assert_eq!(export::z_up_to_y_up_band(0, true), [1.0]);
    for (l, want) in [(1, &l1[..]), (2, &l2[..])] {
        let w = 2 * l + 1;
        for cs in [true, false] {
            let got = export::z_up_to_y_up_band(l, cs);
            for r in 0..w {
                for c in 0..w {
                    // without the CS phase the block is S R S, S = diag((−1)^m)
                    let s = if !cs && (r + c) % 2 == 1 { -1.0 } else { 1.0 };
                    let (g, e) = (got[r * w + c], s * want[r * w + c]);
                    assert!(
                        (g - e).abs() < 1e-14,
                        "l = {l} cs = {cs} ({r}, {c}): {g} vs {e}"
                    );
                }
            }
        }
    }
}

#[test]
fn frame_change_is_orthogonal_and_turns_the_function() {
    for l in 0..=16 {
        let w = 2 * l + 1;
        let r = export::z_up_to_y_up_band(l, true);
        for a in 0..w {
            for b in 0..w {
                let dot: f64 = (0..w).map(|k| r[k * w + a] * r[k * w + b]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!(
                    (dot - want).abs() < 1e-12,
                    "l = {l}: (R^T R)[{a}][{b}] = {dot}"
                );
            }
        }
    }
    // Σ d y(e) = Σ c y(M e) at random directions, through a shader export of y-up
    // coefficients built band by band
    let l_max = 8;
    for cs in [true, false] {
        let c = random_coeffs(31, l_max, 1);
        let mut d = vec![0.0; c.len()];
        for l in 0..=l_max {
            let w = 2 * l + 1;
            let r = export::z_up_to_y_up_band(l, cs);
            for a in 0..w {
                d[l * l + a] = (0..w).map(|b| r[a * w + b] * c[l * l + b]).sum();
            }
        }
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for e in directions(37) {
            got.extend(reference_own_frame(&d, l_max, 1, cs, e));
            want.extend(reference_own_frame(&c, l_max, 1, cs, engine_to_ylm(e)));
        }
        let err = rel_err(&got, &want);
        assert!(err < TOL_F64, "cs = {cs}: {err:e}");
    }
}

// ---------------------------------------------------------------------------------------
// Dispatch, names and errors
// ---------------------------------------------------------------------------------------

#[test]
fn dispatch_and_file_names() {
    let names = rgb();
    let c = random_coeffs(1, 2, 3);
    let sh = ShCoefficients::new(&c, 2, &names);
    let direct: [ExportFn; 7] = [
        export::glsl,
        export::hlsl,
        export::wgsl,
        export::threejs,
        export::gltf,
        export::unity,
        export::filament,
    ];
    let files = [
        "sh.glsl",
        "sh.hlsl",
        "sh.wgsl",
        "sh_threejs.json",
        "EXT_lights_image_based.json",
        "sh_unity.cs",
        "sh.txt",
    ];
    for ((t, f), file) in export::TARGETS.iter().zip(direct).zip(files) {
        assert_eq!(export::export(t, &sh).unwrap(), f(&sh).unwrap(), "{t}");
        assert_eq!(export::file_name(t).unwrap(), file);
    }
    for bad in ["GLSL", "three.js", "usd", ""] {
        let e = export::export(bad, &sh).unwrap_err();
        assert!(matches!(e, IoError::UnknownTarget { .. }), "{e}");
        assert!(
            e.to_string()
                .contains("glsl, hlsl, wgsl, threejs, gltf, unity, filament"),
            "{e}"
        );
        assert!(matches!(
            export::file_name(bad),
            Err(IoError::UnknownTarget { .. })
        ));
    }
}

#[test]
fn fixed_targets_reject_what_they_cannot_hold() {
    let names = rgb();
    let c3 = random_coeffs(1, 3, 3);
    let l3 = ShCoefficients::new(&c3, 3, &names);
    let mono_names = vec!["Y".to_string()];
    let c1 = random_coeffs(1, 2, 1);
    let mono = ShCoefficients::new(&c1, 2, &mono_names);
    let xyz_names: Vec<String> = ["X", "Y", "Z"].map(String::from).to_vec();
    let c = random_coeffs(1, 2, 3);
    let xyz = ShCoefficients::new(&c, 2, &xyz_names);
    let rrb_names: Vec<String> = ["R", "R", "B"].map(String::from).to_vec();
    let rrb = ShCoefficients::new(&c, 2, &rrb_names);
    for t in ["threejs", "gltf", "unity", "filament"] {
        let e = export::export(t, &l3).unwrap_err();
        assert!(
            matches!(e, IoError::Export { .. })
                && e.to_string().contains("l_max <= 2")
                && e.to_string().contains("got l_max = 3"),
            "{t}: {e}"
        );
        for bad in [&mono, &xyz, &rrb] {
            let e = export::export(t, bad).unwrap_err();
            assert!(
                matches!(e, IoError::Export { .. }) && e.to_string().contains("R, G, B"),
                "{t}: {e}"
            );
        }
    }
}

#[test]
fn shape_finiteness_and_shader_limits_are_checked() {
    let names = rgb();
    let c = random_coeffs(1, 2, 3);
    let short = ShCoefficients::new(&c[..26], 2, &names);
    let mut nan = c.clone();
    nan[13] = f64::NAN;
    let nan = ShCoefficients::new(&nan, 2, &names);
    let five: Vec<String> = (0..5).map(|k| format!("c{k}")).collect();
    let c5 = random_coeffs(1, 1, 5);
    let wide = ShCoefficients::new(&c5, 1, &five);
    let big_l = export::MAX_SHADER_L_MAX + 1;
    let cbig = vec![0.0; (big_l + 1) * (big_l + 1) * 3];
    let big = ShCoefficients::new(&cbig, big_l, &names);
    let none: Vec<String> = Vec::new();
    let empty = ShCoefficients::new(&[], 0, &none);
    for t in export::TARGETS {
        let e = export::export(t, &short).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::ShapeMismatch {
                    expected: 27,
                    got: 26,
                    ..
                }
            ),
            "{t}: {e}"
        );
        let e = export::export(t, &nan).unwrap_err();
        assert!(
            e.to_string().contains("l = 2, m = -2, channel G") && e.to_string().contains("NaN"),
            "{t}: {e}"
        );
        assert!(
            matches!(export::export(t, &empty), Err(IoError::Export { .. })),
            "{t}"
        );
    }
    for t in ["glsl", "hlsl", "wgsl"] {
        let e = export::export(t, &wide).unwrap_err();
        assert!(e.to_string().contains("1 to 4 channels"), "{e}");
        let e = export::export(t, &big).unwrap_err();
        assert!(e.to_string().contains("shader limit"), "{e}");
    }
}
