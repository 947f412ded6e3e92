//! `ylm approx`: approximate a 1D function given as an expression in a basis, print the
//! coefficients and the L2 error, and draw the lecture's figure. All maths is in
//! `ylm_core::basis`; this file parses, calls and draws.

use crate::chart::{palette, Figure, Panel, Series};
use crate::expr::Expr;
use crate::output::{png_rgb, write_atomic};
use std::path::Path;
use ylm_core::basis::{AssocLegendre, BSpline, BoxBasis, Chebyshev, Legendre, Space, Tent, Tolerance};
use ylm_core::Threads;

/// The bases `--basis` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BasisKind {
    Tent,
    Box,
    Bspline,
    Legendre,
    Chebyshev,
    AssocLegendre,
}

impl BasisKind {
    pub fn label(self) -> &'static str {
        match self {
            BasisKind::Tent => "tent",
            BasisKind::Box => "box",
            BasisKind::Bspline => "cubic B-spline",
            BasisKind::Legendre => "Legendre",
            BasisKind::Chebyshev => "Chebyshev",
            BasisKind::AssocLegendre => "associated Legendre",
        }
    }
}

/// Build a basis of `n` functions on [a, b] (`m` for associated Legendre, whose domain is
/// always [-1, 1]).
pub fn make_space(kind: BasisKind, n: i64, a: f64, b: f64, m: i64) -> Result<Space, String> {
    let e = |e: ylm_core::CoreError| e.to_string();
    Ok(match kind {
        BasisKind::Tent => Space::new(Tent::uniform(n, a, b).map_err(e)?),
        BasisKind::Box => Space::new(BoxBasis::uniform(n, a, b).map_err(e)?),
        BasisKind::Bspline => Space::new(BSpline::uniform(n, a, b).map_err(e)?),
        BasisKind::Legendre => Space::new(Legendre::new(n, a, b).map_err(e)?),
        BasisKind::Chebyshev => Space::new(Chebyshev::new(n, a, b).map_err(e)?),
        BasisKind::AssocLegendre => {
            if (a, b) != (-1.0, 1.0) {
                return Err(format!("the associated Legendre basis lives on [-1, 1]; got --domain {a},{b}"));
            }
            Space::new(AssocLegendre::new(n, m).map_err(e)?)
        }
    })
}

/// Parse `--domain a,b`.
pub fn parse_domain(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(format!("--domain expects two numbers a,b (e.g. 0,2), got {s:?}"));
    }
    let num = |p: &str| p.parse::<f64>().map_err(|_| format!("--domain: {p:?} is not a number"));
    Ok((num(parts[0])?, num(parts[1])?))
}

/// The result of one approximation.
pub struct Approximation {
    pub space: Space,
    pub coeffs: Vec<f64>,
    pub absolute: f64,
    pub relative: f64,
    pub converged: bool,
}

/// Fit `expr` (in x) and measure the error.
pub fn approximate(space: Space, expr: &Expr) -> Result<Approximation, String> {
    let mut f = |p: &[f64]| -> ylm_core::Result<Vec<f64>> {
        let mut out = vec![0.0; p.len()];
        expr.eval_many(p, &mut out);
        Ok(out)
    };
    let t = Threads::All;
    let fit = space.fit_fn(&mut f, Tolerance::default(), t).map_err(|e| e.to_string())?;
    let err = space.l2_error_fn(&mut f, &fit.values, 1, Tolerance::default(), t).map_err(|e| e.to_string())?;
    Ok(Approximation {
        coeffs: fit.values,
        absolute: err.absolute[0],
        relative: err.relative[0],
        converged: fit.converged && err.converged,
        space,
    })
}

/// The lecture's figure: G, its approximation, the scaled basis functions cᵢBᵢ, and the
/// error panel below.
pub fn figure(ap: &Approximation, expr: &Expr, src: &str, title: &str, width: u32, height: u32) -> Result<Figure, String> {
    let (a, b) = match ap.space.basis().domain() {
        ylm_core::basis::Domain::Interval { a, b } => (a, b),
        ylm_core::basis::Domain::Sphere => return Err("the sphere has no line plot".into()),
    };
    let m = 800;
    let x: Vec<f64> = (0..=m).map(|i| a + (b - a) * i as f64 / m as f64).collect();
    let mut g = vec![0.0; x.len()];
    expr.eval_many(&x, &mut g);
    let t = Threads::All;
    let approx = ap.space.synthesis(&ap.coeffs, 1, &x, t).map_err(|e| e.to_string())?;
    let vals = ap.space.eval(&x, t).map_err(|e| e.to_string())?;
    let n = ap.space.n();
    let mut series = Vec::new();
    for i in 0..n {
        series.push(Series {
            label: if i == 0 { "c_i B_i".into() } else { String::new() },
            x: x.clone(),
            y: vals.chunks_exact(n).map(|r| r[i] * ap.coeffs[i]).collect(),
            color: [150, 150, 150],
            width: 0.9,
            dashed: false,
        });
    }
    series.push(Series { label: format!("G = {src}"), x: x.clone(), y: g.clone(), color: [0, 0, 0], width: 2.2, dashed: false });
    series.push(Series { label: "sum c_i B_i".into(), x: x.clone(), y: approx.clone(), color: palette(3), width: 1.8, dashed: true });
    let err: Vec<f64> = g.iter().zip(&approx).map(|(g, a)| g - a).collect();
    Ok(Figure {
        width,
        height,
        title: title.to_string(),
        panels: vec![
            Panel { title: String::new(), x_label: String::new(), y_label: String::new(), series, y_range: None, height_weight: 3.0 },
            Panel {
                title: String::new(),
                x_label: "x".into(),
                y_label: "error".into(),
                series: vec![Series { label: "G - sum c_i B_i".into(), x, y: err, color: palette(0), width: 1.4, dashed: false }],
                y_range: None,
                height_weight: 1.2,
            },
        ],
    })
}

/// Write a figure as PNG or SVG, chosen by the file extension.
pub fn write_figure(fig: &Figure, path: &Path) -> Result<(), String> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => write_atomic(path, fig.to_svg().as_bytes()),
        Some("png") => {
            let (w, h, rgb) = fig.to_rgb();
            write_atomic(path, &png_rgb(w, h, &rgb)?)
        }
        _ => Err(format!("{}: the output must end in .png or .svg", path.display())),
    }
}

/// `ylm approx`.
pub fn run(kind: BasisKind, n: i64, function: &str, domain: &str, m: i64, output: &Path) -> Result<(), String> {
    if !matches!(output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref(), Some("png" | "svg")) {
        return Err(format!("{}: the output must end in .png or .svg", output.display()));
    }
    let expr = Expr::parse(function, &["x"]).map_err(|e| format!("--function: {e}"))?;
    let (a, b) = parse_domain(domain)?;
    let space = make_space(kind, n, a, b, m)?;
    let ap = approximate(space, &expr)?;
    println!("basis: {} (n = {}, domain [{a}, {b}]{})", kind.label(), ap.space.n(), if ap.space.basis().is_orthonormal() { ", orthonormal" } else { "" });
    if !ap.space.basis().is_orthonormal() {
        let g = ap.space.gram().map_err(|e| e.to_string())?;
        println!("Gram matrix condition number: {:.6e}", g.condition_number());
    }
    println!("coefficients:");
    for (i, c) in ap.coeffs.iter().enumerate() {
        println!("  c[{i}] = {c:.17e}");
    }
    println!("L2 error: {:.10e} (relative {:.10e})", ap.absolute, ap.relative);
    if !ap.converged {
        eprintln!("ylm: warning: the adaptive quadrature did not reach its tolerance; the function may be discontinuous or singular");
    }
    let fig = figure(&ap, &expr, function, &format!("{} basis, n = {}", kind.label(), ap.space.n()), 900, 600)?;
    write_figure(&fig, output)?;
    println!("wrote {}", output.display());
    Ok(())
}
