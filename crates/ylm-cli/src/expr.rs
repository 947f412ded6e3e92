//! A small, safe parser and evaluator for mathematical expressions, used by
//! CLI flags such as `--function "sin(3*x)*exp(-x)"`.
//!
//! Grammar (EBNF; whitespace may appear between any two tokens):
//!
//! ```text
//! expr    = term , { ("+" | "-") , term } ;
//! term    = unary , { ("*" | "/") , unary } ;
//! unary   = ("+" | "-") , unary | power ;
//! power   = primary , [ ("^" | "**") , unary ] ;      (* right associative *)
//! primary = number | constant | variable
//!         | function , "(" , [ expr , { "," , expr } ] , ")"
//!         | "(" , expr , ")" ;
//! number  = ( digits , [ "." , [ digits ] ] | "." , digits ) ,
//!           [ ("e" | "E") , [ "+" | "-" ] , digits ] ;
//! ident   = ( letter | "_" ) , { letter | digit | "_" } ;  (* ASCII, case-sensitive *)
//! constant = "pi" | "e" | "tau" ;                  (* variables shadow constants *)
//! ```
//!
//! So `-x^2` is `-(x^2)`, `2^3^2` is `2^9`, and `2^-1` is `0.5`. Implicit
//! multiplication (`3x`, `2(x+1)`) is rejected with a hint to write `*`.
//!
//! Functions: `sin cos tan asin acos atan sinh cosh tanh exp ln log log10 log2
//! sqrt cbrt abs sign floor ceil round step` (one argument), `atan2(y, x)`,
//! `pow(a, b)`, `min(a, b)`, `max(a, b)`, `hypot(a, b)` (two arguments) and
//! `clamp(x, lo, hi)`. `log` is the natural logarithm.
//!
//! Safety: the input is only ever tokenized and parsed by the hand-written
//! code below. Nothing is handed to a shell, Python or any other interpreter,
//! and the recursion depth of the parser is bounded by [`MAX_DEPTH`], so
//! adversarial input yields a [`ParseError`] rather than a stack overflow.
//! The expression is compiled to a flat postfix program (a linearised AST)
//! run on a small value stack; evaluation follows IEEE-754 `f64` semantics
//! and may yield NaN or infinities, which the caller is expected to check.

use std::fmt;

/// Maximum nesting depth (parentheses, function calls, unary signs, powers).
pub const MAX_DEPTH: usize = 200;

const CONSTANTS: &[(&str, f64)] = &[
    ("pi", std::f64::consts::PI),
    ("e", std::f64::consts::E),
    ("tau", std::f64::consts::TAU),
];

const FUNCTIONS: &[(&str, &str)] = &[
    ("sin", "sin(x)"), ("cos", "cos(x)"), ("tan", "tan(x)"), ("asin", "asin(x)"),
    ("acos", "acos(x)"), ("atan", "atan(x)"), ("sinh", "sinh(x)"), ("cosh", "cosh(x)"),
    ("tanh", "tanh(x)"), ("exp", "exp(x)"), ("ln", "ln(x)"), ("log", "log(x)"),
    ("log10", "log10(x)"), ("log2", "log2(x)"), ("sqrt", "sqrt(x)"), ("cbrt", "cbrt(x)"),
    ("abs", "abs(x)"), ("sign", "sign(x)"), ("floor", "floor(x)"), ("ceil", "ceil(x)"),
    ("round", "round(x)"), ("step", "step(x)"), ("atan2", "atan2(y, x)"),
    ("pow", "pow(a, b)"), ("min", "min(a, b)"), ("max", "max(a, b)"),
    ("hypot", "hypot(a, b)"), ("clamp", "clamp(x, lo, hi)"),
];

/// `sign(x)`: -1, 0 or 1 (0 for both signed zeros), NaN for NaN.
fn sign(x: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x.signum() }
}
/// `step(x)`: 0 for x < 0, 1 otherwise (NaN propagates).
fn step(x: f64) -> f64 {
    if x.is_nan() { x } else if x < 0.0 { 0.0 } else { 1.0 }
}
/// `clamp(x, lo, hi)`; never panics: NaN if any argument is NaN or `lo > hi`.
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x.is_nan() || lo.is_nan() || hi.is_nan() || lo > hi { f64::NAN } else { x.max(lo).min(hi) }
}

/// Instruction of the compiled postfix program.
#[derive(Debug, Clone, Copy)]
enum Op {
    Const(f64),
    Var(usize),
    Neg,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    F1(fn(f64) -> f64),
    F2(fn(f64, f64) -> f64),
    Clamp,
}

/// Returns (arity, instruction) for a known function name.
fn lookup_func(name: &str) -> Option<(usize, Op)> {
    let f1 = |f: fn(f64) -> f64| Some((1, Op::F1(f)));
    let f2 = |f: fn(f64, f64) -> f64| Some((2, Op::F2(f)));
    match name {
        "sin" => f1(f64::sin), "cos" => f1(f64::cos), "tan" => f1(f64::tan),
        "asin" => f1(f64::asin), "acos" => f1(f64::acos), "atan" => f1(f64::atan),
        "sinh" => f1(f64::sinh), "cosh" => f1(f64::cosh), "tanh" => f1(f64::tanh),
        "exp" => f1(f64::exp), "ln" | "log" => f1(f64::ln), "log10" => f1(f64::log10),
        "log2" => f1(f64::log2), "sqrt" => f1(f64::sqrt), "cbrt" => f1(f64::cbrt),
        "abs" => f1(f64::abs), "sign" => f1(sign), "floor" => f1(f64::floor),
        "ceil" => f1(f64::ceil), "round" => f1(f64::round), "step" => f1(step),
        "atan2" => f2(f64::atan2), "pow" => f2(f64::powf), "min" => f2(f64::min),
        "max" => f2(f64::max), "hypot" => f2(f64::hypot),
        "clamp" => Some((3, Op::Clamp)),
        _ => None,
    }
}

/// A parsed expression in variables (e.g. "x", or "x","y","z").
#[derive(Debug, Clone)]
pub struct Expr {
    vars: Vec<String>,
    code: Vec<Op>,
    max_stack: usize,
}

/// A parse failure with a message and the byte offset in the input where it
/// was detected. `Display` renders the column, the input and a caret.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub message: String,
    /// Byte offset in the input.
    pub position: usize,
    /// The input that failed to parse (used to draw the caret line).
    pub input: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let before = self.input.get(..self.position).map(|s| s.chars().count());
        let col = before.unwrap_or(self.position) + 1;
        write!(f, "at column {col}: {}", self.message)?;
        if !self.input.is_empty() {
            let line: String =
                self.input.chars().map(|c| if c.is_control() { ' ' } else { c }).collect();
            write!(f, "\n  {line}\n  {}^", " ".repeat(col - 1))?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok { Num(f64), Ident, Plus, Minus, Star, Slash, Caret, LParen, RParen, Comma, End }

#[derive(Debug, Clone, Copy)]
struct Token { tok: Tok, start: usize, end: usize }

fn tokenize(src: &str) -> Result<Vec<Token>, ParseError> {
    let b = src.as_bytes();
    let err = |position: usize, message: String| ParseError { message, position, input: src.to_string() };
    let digits = |mut i: usize| { while i < b.len() && b[i].is_ascii_digit() { i += 1; } i };
    let mut toks = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = src[i..].chars().next().unwrap_or('\0');
        let start = i;
        let single = match c {
            '+' => Some(Tok::Plus), '-' => Some(Tok::Minus), '/' => Some(Tok::Slash),
            '^' => Some(Tok::Caret), '(' => Some(Tok::LParen), ')' => Some(Tok::RParen),
            ',' => Some(Tok::Comma),
            '*' if b.get(i + 1) == Some(&b'*') => { i += 1; Some(Tok::Caret) }
            '*' => Some(Tok::Star),
            _ => None,
        };
        if let Some(tok) = single {
            i += 1;
            toks.push(Token { tok, start, end: i });
        } else if c.is_whitespace() {
            i += c.len_utf8();
        } else if c.is_ascii_digit() || c == '.' {
            let int_end = digits(i);
            i = int_end;
            let mut frac_digits = 0;
            if i < b.len() && b[i] == b'.' {
                let e = digits(i + 1);
                frac_digits = e - (i + 1);
                i = e;
            }
            if int_end == start && frac_digits == 0 {
                return Err(err(start, "expected digits around '.' in a number".into()));
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                let signed = j < b.len() && (b[j] == b'+' || b[j] == b'-');
                if signed { j += 1; }
                if j < b.len() && b[j].is_ascii_digit() {
                    i = digits(j);
                } else if signed {
                    return Err(err(start, format!(
                        "malformed number '{}': the exponent needs digits", &src[start..j])));
                }
                // otherwise the 'e' starts an identifier (e.g. "2e" -> implicit multiplication error)
            }
            if i < b.len() && b[i] == b'.' {
                return Err(err(start, format!(
                    "malformed number '{}.': a number has at most one '.'", &src[start..i])));
            }
            let v: f64 = src[start..i].parse()
                .map_err(|_| err(start, format!("malformed number '{}'", &src[start..i])))?;
            toks.push(Token { tok: Tok::Num(v), start, end: i });
        } else if c.is_ascii_alphabetic() || c == '_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') { i += 1; }
            toks.push(Token { tok: Tok::Ident, start, end: i });
        } else {
            return Err(err(start, format!("unexpected character '{c}'")));
        }
    }
    toks.push(Token { tok: Tok::End, start: src.len(), end: src.len() });
    Ok(toks)
}

struct Parser<'a> {
    src: &'a str,
    toks: Vec<Token>,
    pos: usize,
    vars: &'a [&'a str],
    code: Vec<Op>,
    depth: usize,
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Token { self.toks[self.pos] }
    fn advance(&mut self) -> Token { let t = self.toks[self.pos]; self.pos += 1; t }
    fn text(&self, t: Token) -> &'a str { &self.src[t.start..t.end] }
    fn describe(&self, t: Token) -> String {
        if t.tok == Tok::End { "end of input".into() } else { format!("'{}'", self.text(t)) }
    }
    fn err<T>(&self, position: usize, message: String) -> Result<T, ParseError> {
        Err(ParseError { message, position, input: self.src.to_string() })
    }
    fn col(&self, pos: usize) -> usize { self.src[..pos].chars().count() + 1 }

    fn expr(&mut self) -> Result<(), ParseError> {
        self.term()?;
        loop {
            let op = match self.peek().tok { Tok::Plus => Op::Add, Tok::Minus => Op::Sub, _ => return Ok(()) };
            self.advance();
            self.term()?;
            self.code.push(op);
        }
    }

    fn term(&mut self) -> Result<(), ParseError> {
        self.unary()?;
        self.no_implicit_mul()?;
        loop {
            let op = match self.peek().tok { Tok::Star => Op::Mul, Tok::Slash => Op::Div, _ => return Ok(()) };
            self.advance();
            self.unary()?;
            self.no_implicit_mul()?;
            self.code.push(op);
        }
    }

    /// An operand directly followed by another operand is implicit multiplication.
    fn no_implicit_mul(&self) -> Result<(), ParseError> {
        let next = self.peek();
        if matches!(next.tok, Tok::Num(_) | Tok::Ident | Tok::LParen) {
            let (a, b) = (self.text(self.toks[self.pos - 1]), self.text(next));
            return self.err(next.start, format!(
                "expected an operator between '{a}' and '{b}'; write {a}*{b}"));
        }
        Ok(())
    }

    fn unary(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return self.err(self.peek().start, format!(
                "expression is nested too deeply (the limit is {MAX_DEPTH} levels)"));
        }
        let r = match self.peek().tok {
            Tok::Minus => { self.advance(); self.unary().map(|()| self.code.push(Op::Neg)) }
            Tok::Plus => { self.advance(); self.unary() }
            _ => self.power(),
        };
        self.depth -= 1;
        r
    }

    fn power(&mut self) -> Result<(), ParseError> {
        self.primary()?;
        if self.peek().tok == Tok::Caret {
            self.advance();
            self.unary()?;
            self.code.push(Op::Pow);
        }
        Ok(())
    }

    fn primary(&mut self) -> Result<(), ParseError> {
        let t = self.peek();
        match t.tok {
            Tok::Num(v) => { self.advance(); self.code.push(Op::Const(v)); Ok(()) }
            Tok::Ident => {
                self.advance();
                if self.peek().tok == Tok::LParen { self.call(t) } else { self.name(t) }
            }
            Tok::LParen => {
                self.advance();
                self.expr()?;
                let close = self.peek();
                if close.tok != Tok::RParen {
                    return self.err(close.start, format!(
                        "expected ')' to close the '(' at column {} but found {}",
                        self.col(t.start), self.describe(close)));
                }
                self.advance();
                Ok(())
            }
            _ => self.err(t.start, format!(
                "expected a number, variable, function or '(' but found {}", self.describe(t))),
        }
    }

    fn name(&mut self, t: Token) -> Result<(), ParseError> {
        let name = self.text(t);
        if let Some(i) = self.vars.iter().position(|v| *v == name) {
            self.code.push(Op::Var(i));
        } else if let Some(&(_, c)) = CONSTANTS.iter().find(|(n, _)| *n == name) {
            self.code.push(Op::Const(c));
        } else if let Some(&(_, sig)) = FUNCTIONS.iter().find(|(n, _)| *n == name) {
            return self.err(t.start, format!(
                "function '{name}' must be called with parentheses, e.g. {sig}"));
        } else {
            let allowed = if self.vars.is_empty() {
                "no variables are allowed here".to_string()
            } else {
                format!("allowed variables: {}", self.vars.join(", "))
            };
            return self.err(t.start, format!(
                "unknown variable '{name}'; {allowed} (constants: pi, e, tau)"));
        }
        Ok(())
    }

    fn call(&mut self, t: Token) -> Result<(), ParseError> {
        let name = self.text(t);
        let Some((arity, op)) = lookup_func(name) else {
            if self.vars.contains(&name) || CONSTANTS.iter().any(|(n, _)| *n == name) {
                return self.no_implicit_mul();
            }
            let known: Vec<&str> = FUNCTIONS.iter().map(|(n, _)| *n).collect();
            return self.err(t.start, format!(
                "unknown function '{name}'; known functions: {}", known.join(", ")));
        };
        let open = self.advance();
        let mut nargs = 0;
        if self.peek().tok != Tok::RParen {
            loop {
                self.expr()?;
                nargs += 1;
                if self.peek().tok != Tok::Comma { break; }
                self.advance();
            }
        }
        let close = self.peek();
        if close.tok != Tok::RParen {
            return self.err(close.start, format!(
                "expected ')' to close the '(' of '{name}' at column {} but found {}",
                self.col(open.start), self.describe(close)));
        }
        self.advance();
        if nargs != arity {
            let sig = FUNCTIONS.iter().find(|(n, _)| *n == name).map_or(name, |(_, s)| *s);
            let plural = if arity == 1 { "" } else { "s" };
            let verb = if nargs == 1 { "was" } else { "were" };
            return self.err(t.start, format!(
                "function '{name}' takes {arity} argument{plural} ({sig}) but {nargs} {verb} given"));
        }
        self.code.push(op);
        Ok(())
    }
}

impl Expr {
    /// Parse `src`; `vars` are the allowed variable names (e.g. &["x"] or &["x","y","z","theta","phi"]).
    pub fn parse(src: &str, vars: &[&str]) -> Result<Expr, ParseError> {
        let toks = tokenize(src)?;
        let mut p = Parser { src, toks, pos: 0, vars, code: Vec::new(), depth: 0 };
        if p.peek().tok == Tok::End {
            return p.err(0, "empty expression".into());
        }
        p.expr()?;
        let t = p.peek();
        match t.tok {
            Tok::End => {}
            Tok::RParen => return p.err(t.start, "unmatched ')' (no '(' to close)".into()),
            Tok::Comma => return p.err(t.start, "unexpected ',' outside a function's argument list".into()),
            _ => return p.err(t.start, format!("unexpected {} after the expression", p.describe(t))),
        }
        let (mut depth, mut max_stack) = (0usize, 0usize);
        for op in &p.code {
            match op {
                Op::Const(_) | Op::Var(_) => depth += 1,
                Op::Neg | Op::F1(_) => {}
                Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Pow | Op::F2(_) => depth -= 1,
                Op::Clamp => depth -= 2,
            }
            max_stack = max_stack.max(depth);
        }
        debug_assert_eq!(depth, 1);
        Ok(Expr { vars: vars.iter().map(|v| v.to_string()).collect(), code: p.code, max_stack })
    }

    /// Evaluate with the variable values in the same order as `vars` given to parse.
    ///
    /// # Panics
    /// If `values.len() != self.vars().len()`.
    pub fn eval(&self, values: &[f64]) -> f64 {
        assert_eq!(values.len(), self.vars.len(), "Expr::eval: wrong number of variable values");
        const SMALL: usize = 32;
        if self.max_stack <= SMALL {
            self.run(values, &mut [0.0; SMALL])
        } else {
            self.run(values, &mut vec![0.0; self.max_stack])
        }
    }

    /// Evaluate over many points: `points` is row-major (N, vars.len()), out has length N.
    ///
    /// # Panics
    /// If `points.len() != out.len() * self.vars().len()`.
    pub fn eval_many(&self, points: &[f64], out: &mut [f64]) {
        let n = self.vars.len();
        assert_eq!(points.len(), out.len() * n, "Expr::eval_many: points must have shape (out.len(), vars.len())");
        let mut stack = vec![0.0; self.max_stack];
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.run(&points[k * n..(k + 1) * n], &mut stack);
        }
    }

    /// The variable names this expression was parsed with.
    pub fn vars(&self) -> &[String] {
        &self.vars
    }

    fn run(&self, vals: &[f64], s: &mut [f64]) -> f64 {
        let mut sp = 0;
        for op in &self.code {
            match *op {
                Op::Const(c) => { s[sp] = c; sp += 1; }
                Op::Var(i) => { s[sp] = vals[i]; sp += 1; }
                Op::Neg => s[sp - 1] = -s[sp - 1],
                Op::Add => { sp -= 1; s[sp - 1] += s[sp]; }
                Op::Sub => { sp -= 1; s[sp - 1] -= s[sp]; }
                Op::Mul => { sp -= 1; s[sp - 1] *= s[sp]; }
                Op::Div => { sp -= 1; s[sp - 1] /= s[sp]; }
                Op::Pow => { sp -= 1; s[sp - 1] = s[sp - 1].powf(s[sp]); }
                Op::F1(f) => s[sp - 1] = f(s[sp - 1]),
                Op::F2(f) => { sp -= 1; s[sp - 1] = f(s[sp - 1], s[sp]); }
                Op::Clamp => { sp -= 2; s[sp - 1] = clamp(s[sp - 1], s[sp], s[sp + 1]); }
            }
        }
        s[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    type F1 = fn(f64) -> f64;
    type F2 = fn(f64, f64) -> f64;

    fn ev(src: &str, vars: &[&str], vals: &[f64]) -> f64 {
        Expr::parse(src, vars).unwrap_or_else(|e| panic!("{src}: {e}")).eval(vals)
    }
    fn c(src: &str) -> f64 { ev(src, &[], &[]) }
    fn err(src: &str, vars: &[&str]) -> ParseError {
        match Expr::parse(src, vars) { Ok(_) => panic!("{src:?} parsed"), Err(e) => e }
    }
    fn check_err(src: &str, vars: &[&str], pos: usize, parts: &[&str]) {
        let e = err(src, vars);
        assert_eq!(e.position, pos, "{src:?}: {e}");
        for p in parts { assert!(e.message.contains(p), "{src:?}: {:?} lacks {p:?}", e.message); }
    }

    #[test]
    fn precedence_and_associativity() {
        assert_eq!(c("2^3^2"), 512.0);
        assert_eq!(c("2**3**2"), 512.0);
        assert_eq!(c("-2^2"), -4.0);
        assert_eq!(c("(-2)^2"), 4.0);
        assert_eq!(c("2^-1"), 0.5);
        assert_eq!(c("2**-1"), 0.5);
        assert_eq!(c("2^-2^2"), 1.0 / 16.0);
        assert_eq!(c("2*3+4"), 10.0);
        assert_eq!(c("2+3*4"), 14.0);
        assert_eq!(c("(1+2)*3"), 9.0);
        assert_eq!(c("8/4/2"), 1.0);
        assert_eq!(c("10-4-3"), 3.0);
        assert_eq!(c("2*-3"), -6.0);
        assert_eq!(c("2--3"), 5.0);
        assert_eq!(c("+-+3"), -3.0);
        assert_eq!(c("3*2^2"), 12.0);
        assert_eq!(c("-3^2*2"), -18.0);
        assert_eq!(ev("-x^2", &["x"], &[3.0]), -9.0);
        assert_eq!(c(" \t 1 +\n 2 "), 3.0);
        assert_eq!(c("((((7))))"), 7.0);
    }

    #[test]
    fn numbers_and_constants() {
        assert_eq!(c("1e-3"), 1e-3);
        assert_eq!(c("1E3"), 1000.0);
        assert_eq!(c("2.5e+2"), 250.0);
        assert_eq!(c(".5"), 0.5);
        assert_eq!(c("5."), 5.0);
        assert_eq!(c("007"), 7.0);
        assert!(c("1e400").is_infinite());
        assert_eq!(c("pi"), std::f64::consts::PI);
        assert_eq!(c("e"), std::f64::consts::E);
        assert_eq!(c("tau"), std::f64::consts::TAU);
        assert_eq!(c("2*e"), 2.0 * std::f64::consts::E);
        assert_eq!(ev("e", &["e"], &[4.0]), 4.0); // variables shadow constants
    }

    #[test]
    fn functions_match_std() {
        let x = 0.3_f64;
        let one: &[(&str, F1)] = &[
            ("sin", f64::sin), ("cos", f64::cos), ("tan", f64::tan), ("asin", f64::asin),
            ("acos", f64::acos), ("atan", f64::atan), ("sinh", f64::sinh), ("cosh", f64::cosh),
            ("tanh", f64::tanh), ("exp", f64::exp), ("ln", f64::ln), ("log", f64::ln),
            ("log10", f64::log10), ("log2", f64::log2), ("sqrt", f64::sqrt), ("cbrt", f64::cbrt),
            ("abs", f64::abs), ("floor", f64::floor), ("ceil", f64::ceil), ("round", f64::round),
        ];
        for &(name, f) in one {
            for v in [x, -1.7, 2.5] {
                let got = ev(&format!("{name}(x)"), &["x"], &[v]);
                let want = f(v);
                assert!(got == want || (got.is_nan() && want.is_nan()), "{name}({v}) = {got}, want {want}");
            }
        }
        let two: &[(&str, F2)] = &[
            ("atan2", f64::atan2), ("pow", f64::powf), ("min", f64::min), ("max", f64::max),
            ("hypot", f64::hypot),
        ];
        for &(name, f) in two {
            for (a, b) in [(0.3, -1.2), (-2.0, 3.0), (4.0, 0.5)] {
                assert_eq!(ev(&format!("{name}(a, b)"), &["a", "b"], &[a, b]), f(a, b), "{name}");
            }
        }
        assert_eq!(c("round(2.5)"), 3.0);
        assert_eq!(c("round(-2.5)"), -3.0);
        assert_eq!((c("sign(-3)"), c("sign(0)"), c("sign(2)")), (-1.0, 0.0, 1.0));
        assert!(c("sign(0/0)").is_nan());
        assert_eq!((c("step(-0.1)"), c("step(0)"), c("step(5)")), (0.0, 1.0, 1.0));
        assert_eq!((c("clamp(5, 0, 1)"), c("clamp(-5, 0, 1)"), c("clamp(0.5, 0, 1)")), (1.0, 0.0, 0.5));
        assert!(c("clamp(0.5, 1, 0)").is_nan()); // lo > hi: NaN, no panic
        assert!(c("ln(-1)").is_nan());
        assert_eq!(c("1/0"), f64::INFINITY);
        assert_eq!(c("max(min(3, 4), 2) + hypot(3, 4)"), 8.0);
    }

    #[test]
    fn variables_and_example() {
        let f = Expr::parse("sin(3*x)*exp(-x)", &["x"]).unwrap();
        assert_eq!(f.vars(), &["x".to_string()]);
        for x in [0.0, 0.25, 1.0, -2.0] {
            assert_eq!(f.eval(&[x]), (3.0 * x).sin() * (-x).exp());
        }
        let vars = ["x", "y", "z", "theta", "phi"];
        let g = Expr::parse("x*y - z/2 + cos(theta)*sin(phi) + x_1", &["x", "y", "z", "theta", "phi", "x_1"]).unwrap();
        let v = [1.0, 2.0, 3.0, 0.4, 0.9, 10.0];
        assert_eq!(g.eval(&v), 1.0 * 2.0 - 3.0 / 2.0 + 0.4f64.cos() * 0.9f64.sin() + 10.0);
        assert_eq!(ev("phi - theta", &vars, &[0.0, 0.0, 0.0, 1.0, 3.0]), 2.0);
        assert_eq!(ev("X", &["x", "X"], &[1.0, 2.0]), 2.0); // case-sensitive
    }

    #[test]
    fn eval_many_matches_eval() {
        let f = Expr::parse("x^2 + y*clamp(x, -1, 1) - atan2(y, x)", &["x", "y"]).unwrap();
        let pts: Vec<f64> = (0..20).map(|i| i as f64 * 0.37 - 3.0).collect();
        let mut out = vec![0.0; 10];
        f.eval_many(&pts, &mut out);
        for k in 0..10 {
            assert_eq!(out[k], f.eval(&pts[2 * k..2 * k + 2]));
        }
        let k = Expr::parse("2*pi", &[]).unwrap();
        let mut out = [0.0; 3];
        k.eval_many(&[], &mut out);
        assert_eq!(out, [std::f64::consts::TAU; 3]);
        // A deep (but allowed) expression needs a larger stack than eval's fixed buffer.
        let deep = (0..100).map(|i| format!("({i}+")).collect::<String>() + "x" + &")".repeat(100);
        let d = Expr::parse(&deep, &["x"]).unwrap();
        assert_eq!(d.eval(&[1.0]), 4951.0);
        let mut out = [0.0; 2];
        d.eval_many(&[1.0, 2.0], &mut out);
        assert_eq!(out, [4951.0, 4952.0]);
    }

    #[test]
    fn error_cases() {
        check_err("", &["x"], 0, &["empty expression"]);
        check_err("   ", &["x"], 0, &["empty expression"]);
        check_err("sin(x", &["x"], 5, &["expected ')'", "end of input"]);
        check_err("(x+1", &["x"], 4, &["expected ')' to close the '(' at column 1", "end of input"]);
        check_err("(x+1,2)", &["x"], 4, &["expected ')'", "found ','"]);
        check_err("x+1)", &["x"], 3, &["unmatched ')'"]);
        check_err("1,2", &[], 1, &["unexpected ','"]);
        check_err("3x", &["x"], 1, &["expected an operator between '3' and 'x'; write 3*x"]);
        check_err("2 (x+1)", &["x"], 2, &["between '2' and '('"]);
        check_err("x(2)", &["x"], 1, &["between 'x' and '('"]);
        check_err("sin(x)cos(x)", &["x"], 6, &["between ')' and 'cos'"]);
        check_err("2^3x", &["x"], 3, &["between '3' and 'x'"]);
        check_err("2e", &[], 1, &["between '2' and 'e'; write 2*e"]);
        check_err("foo(x)", &["x"], 0, &["unknown function 'foo'", "sin", "clamp"]);
        check_err("x + y", &["x", "z"], 4, &["unknown variable 'y'", "allowed variables: x, z"]);
        check_err("y", &[], 0, &["unknown variable 'y'", "no variables"]);
        check_err("Sin(x)", &["x"], 0, &["unknown function 'Sin'"]);
        check_err("2*sin", &[], 2, &["'sin' must be called with parentheses", "sin(x)"]);
        check_err("atan2(1)", &[], 0, &["'atan2' takes 2 arguments", "atan2(y, x)", "1 was given"]);
        check_err("sin(1, 2)", &[], 0, &["'sin' takes 1 argument (", "2 were given"]);
        check_err("sin()", &[], 0, &["0 were given"]);
        check_err("clamp(1, 2)", &[], 0, &["takes 3 arguments"]);
        check_err("x+", &["x"], 2, &["expected a number, variable, function or '('", "end of input"]);
        check_err("x+*2", &["x"], 2, &["found '*'"]);
        check_err("()", &[], 1, &["found ')'"]);
        check_err("1 # 2", &[], 2, &["unexpected character '#'"]);
        check_err("x + ü", &["x"], 4, &["unexpected character 'ü'"]);
        check_err("1.2.3", &[], 0, &["malformed number", "at most one '.'"]);
        check_err("1e+", &[], 0, &["exponent needs digits"]);
        check_err(".", &[], 0, &["expected digits"]);
        check_err("2* *3", &[], 3, &["found '*'"]);
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let ok = "(".repeat(150) + "x" + &")".repeat(150);
        assert_eq!(ev(&ok, &["x"], &[2.0]), 2.0);
        let parens = "(".repeat(300) + "x" + &")".repeat(300);
        check_err(&parens, &["x"], MAX_DEPTH, &["nested too deeply"]);
        let calls = "sin(".repeat(100_000) + "x" + &")".repeat(100_000);
        check_err(&calls, &["x"], 4 * MAX_DEPTH, &["nested too deeply"]);
        check_err(&("-".repeat(100_000) + "x"), &["x"], MAX_DEPTH, &["nested too deeply"]);
        assert!(err(&("2^".repeat(100_000) + "2"), &[]).message.contains("nested too deeply"));
    }

    #[test]
    fn display_shows_column_and_caret() {
        let e = err("sin(x", &["x"]);
        assert_eq!(e.to_string(),
            "at column 6: expected ')' to close the '(' of 'sin' at column 4 but found end of input\n  sin(x\n       ^");
        let e = err("\u{a0}y", &["x"]); // non-ASCII whitespace: byte offset 2, column 2
        assert_eq!(e.position, 2);
        assert!(e.to_string().starts_with("at column 2: unknown variable 'y'"));
        assert!(e.to_string().ends_with("\n   ^"));
        assert_eq!(err("", &[]).to_string(), "at column 1: empty expression");
        let boxed: Box<dyn std::error::Error> = Box::new(err("3x", &["x"]));
        assert!(boxed.to_string().contains("write 3*x"));
    }
}
