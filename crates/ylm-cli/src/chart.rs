//! Minimal scientific line charts, rendered to SVG or to an RGB8 raster.
//!
//! A [`Figure`] is a stack of [`Panel`]s that share one x range; each panel
//! holds [`Series`] (polylines) and gets a frame, grid, "nice" ticks, a light
//! `y = 0` line and a legend (top-right, only series with non-empty labels).
//! The figure is first laid out into a list of drawing primitives, which are
//! then emitted either as SVG elements ([`Figure::to_svg`]) or rasterised with
//! coverage-based anti-aliasing ([`Figure::to_rgb`]); the raster draws text
//! with a built-in 5x7 bitmap font. Non-finite points break a polyline, and
//! every line is clipped to its plot area. Only `std` is used.

use std::fmt::Write as _;

/// One polyline: paired `x`/`y` samples (extra samples of the longer vector are ignored).
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: [u8; 3],
    /// Stroke width in pixels; widths below 1 are drawn 1 px wide with proportional opacity.
    pub width: f64,
    pub dashed: bool,
}

/// One set of axes.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// `None` = automatic from the data, padded by 5%.
    pub y_range: Option<(f64, f64)>,
    /// Relative height among the panels of a figure.
    pub height_weight: f64,
}

/// A figure: panels stacked vertically, sharing the x range.
#[derive(Clone, Debug)]
pub struct Figure {
    pub width: u32,
    pub height: u32,
    pub title: String,
    pub panels: Vec<Panel>,
}

/// A qualitative palette colour for series index `i` (matplotlib's "tab10", cycling).
pub fn palette(i: usize) -> [u8; 3] {
    const TAB10: [[u8; 3]; 10] = [
        [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
        [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
    ];
    TAB10[i % TAB10.len()]
}

/// "Nice" tick positions (1, 2, 5 × 10^k steps) covering [lo, hi], about `target` of them.
///
/// Returns the multiples of the step that lie within `[lo, hi]` (the bounds are
/// swapped if reversed). A degenerate range gives `[lo]`; non-finite bounds give `[]`.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    ticks_with_step(lo, hi, target).0
}

fn ticks_with_step(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    if !lo.is_finite() || !hi.is_finite() { return (Vec::new(), 0.0); }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let span = hi - lo;
    if span == 0.0 || !span.is_finite() { return (vec![lo], 0.0); }
    let raw = span / target.max(1) as f64;
    let e = raw.log10().floor() as i32;
    let mag = 10f64.powi(e);
    if mag == 0.0 || !mag.is_finite() { return (vec![lo, hi], span); }
    let norm = raw / mag;
    let n = if norm < 1.5 { 1.0 } else if norm < 3.0 { 2.0 } else if norm < 7.0 { 5.0 } else { 10.0 };
    let step = n * mag;
    let eps = step * 1e-9;
    let (mut k, k1) = (((lo - eps) / step).ceil(), ((hi + eps) / step).floor());
    let mut out = Vec::new();
    while k <= k1 && out.len() < 1000 {
        // k*n*10^e computed so that decimal steps come out as the nearest doubles (0.3, not 0.30000000000000004).
        let v = if e >= 0 { k * n * mag } else { k * n / 10f64.powi(-e) };
        out.push(if v.abs() < eps { 0.0 } else { v });
        k += 1.0;
    }
    (out, step)
}

fn trim_zeros(s: &str) -> String {
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { s };
    if s == "-0" { "0".into() } else { s.into() }
}

/// Compact tick label for `v` on an axis whose tick spacing is `step`: 0, 0.5, -2.5, 1e-6, 2e5.
fn fmt_tick(v: f64, step: f64) -> String {
    let a = v.abs();
    let step = if step > 0.0 && step.is_finite() { step } else if a > 0.0 { a * 1e-3 } else { 1.0 };
    if !v.is_finite() || a < step * 1e-6 { return if v.is_finite() { "0".into() } else { String::new() }; }
    if !(1e-3..1e5).contains(&a) {
        let prec = (a.log10().floor() as i32 - step.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{:.*e}", prec, v);
        s.split_once('e').map_or(s.clone(), |(m, ex)| format!("{}e{}", trim_zeros(m), ex))
    } else {
        trim_zeros(&format!("{:.*}", (-(step.log10().floor())).clamp(0.0, 10.0) as usize, v))
    }
}

// ---- Layout and drawing primitives ----

#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect { x0: f64, y0: f64, x1: f64, y1: f64 }

#[derive(Clone, Copy, Debug, PartialEq)]
enum Anchor { Start, Middle, End }

#[derive(Clone, Debug)]
enum Prim {
    /// Clip subsequent primitives to a rectangle (`None` ends clipping).
    Clip(Option<Rect>),
    Rect { r: Rect, fill: Option<[u8; 3]>, stroke: Option<[u8; 3]> },
    Line { pts: Vec<(f64, f64)>, color: [u8; 3], width: f64, dashed: bool },
    Text { x: f64, y: f64, s: String, size: f64, anchor: Anchor, color: [u8; 3], bold: bool, vertical: bool },
}

const TEXT: [u8; 3] = [34, 34, 34];
const TICK_TEXT: [u8; 3] = [68, 68, 68];
const FRAME: [u8; 3] = [90, 90, 90];
const GRID: [u8; 3] = [236, 236, 236];
const ZERO: [u8; 3] = [175, 175, 175];
const WHITE: [u8; 3] = [255, 255, 255];
const LEGEND_BORDER: [u8; 3] = [200, 200, 200];
const LEFT: f64 = 76.0;
const RIGHT: f64 = 16.0;

/// Plot area (pixel edges on half-integers, for crisp frames) and y range of one panel.
struct PanelBox { plot: Rect, ylo: f64, yhi: f64 }

struct Layout { xlo: f64, xhi: f64, panels: Vec<PanelBox> }

fn finite_points(s: &Series) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.x.iter().zip(&s.y).map(|(&x, &y)| (x, y)).filter(|(x, y)| x.is_finite() && y.is_finite())
}

fn bounds(it: impl Iterator<Item = f64>) -> (f64, f64) {
    it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)))
}

/// A non-empty range from data bounds, padded by `pad_frac`; empty or degenerate data get a sensible width.
fn widen(lo: f64, hi: f64, pad_frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi { return (0.0, 1.0); }
    let (span, zero_pad) = (hi - lo, if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 });
    let pad = if span == 0.0 { zero_pad } else if (span * pad_frac).is_finite() { span * pad_frac } else { 0.0 };
    (lo - pad, hi + pad)
}

fn layout(fig: &Figure) -> Layout {
    let all = fig.panels.iter().flat_map(|p| &p.series).flat_map(finite_points);
    let (xlo, xhi) = bounds(all.map(|p| p.0));
    let (xlo, xhi) = widen(xlo, xhi, 0.0);
    let top = if fig.title.is_empty() { 10.0 } else { 36.0 };
    let n = fig.panels.len();
    let head = |p: &Panel| if p.title.is_empty() { 8.0 } else { 22.0 };
    let foot = |p: &Panel| if p.x_label.is_empty() { 26.0 } else { 42.0 }; // tick labels, x label, gap
    let fixed: f64 = fig.panels.iter().map(|p| head(p) + foot(p)).sum();
    let avail = (fig.height as f64 - top - fixed).max(10.0 * n as f64);
    let weight = |p: &Panel| if p.height_weight.is_finite() && p.height_weight > 0.0 { p.height_weight } else { 1.0 };
    let wsum: f64 = fig.panels.iter().map(weight).sum();
    let x0 = LEFT + 0.5;
    let x1 = ((fig.width as f64 - RIGHT).round() + 0.5).max(x0 + 10.0);
    let mut y = top;
    let mut panels = Vec::with_capacity(n);
    for p in &fig.panels {
        y += head(p);
        let ph = avail * weight(p) / wsum;
        let plot = Rect { x0, y0: y.round() + 0.5, x1, y1: (y + ph).round() + 0.5 };
        y += ph + foot(p);
        let (ylo, yhi) = match p.y_range {
            Some((a, b)) if a.is_finite() && b.is_finite() && a != b => (a.min(b), a.max(b)),
            Some((a, b)) if a.is_finite() && a == b => widen(a, b, 0.0),
            _ => {
                let (a, b) = bounds(p.series.iter().flat_map(finite_points).map(|p| p.1));
                widen(a, b, 0.05)
            }
        };
        panels.push(PanelBox { plot, ylo, yhi });
    }
    Layout { xlo, xhi, panels }
}

/// Liang–Barsky clipping of segment `a`–`b` to `r`.
fn clip_seg(a: (f64, f64), b: (f64, f64), r: Rect) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r.x0), (dx, r.x1 - a.0), (-dy, a.1 - r.y0), (dy, r.y1 - a.1)] {
        let t = q / p;
        if p == 0.0 && q < 0.0 || p < 0.0 && t > t1 || p > 0.0 && t < t0 { return None; }
        if p < 0.0 {
            t0 = t0.max(t);
        } else if p > 0.0 {
            t1 = t1.min(t);
        }
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((if t0 > 0.0 { at(t0) } else { a }, if t1 < 1.0 { at(t1) } else { b }))
}

/// Splits a series into contiguous finite runs (pixel coordinates), clipped to `r`.
fn series_runs(s: &Series, map: impl Fn(f64, f64) -> (f64, f64), r: Rect) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for (&x, &y) in s.x.iter().zip(&s.y) {
        let p = if x.is_finite() && y.is_finite() { map(x, y) } else { (f64::NAN, f64::NAN) };
        if p.0.is_finite() && p.1.is_finite() {
            // Far-off points are pulled in; the visible part of the line moves by < 1e-4 px.
            runs.last_mut().unwrap().push((p.0.clamp(-1e7, 1e7), p.1.clamp(-1e7, 1e7)));
        } else if !runs.last().unwrap().is_empty() {
            runs.push(Vec::new());
        }
    }
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for run in runs {
        if run.len() == 1 && run[0].0 >= r.x0 && run[0].0 <= r.x1 && run[0].1 >= r.y0 && run[0].1 <= r.y1 {
            out.push(run);
            continue;
        }
        let mut cur: Vec<(f64, f64)> = Vec::new();
        for seg in run.windows(2) {
            match clip_seg(seg[0], seg[1], r) {
                Some((a, b)) => {
                    if cur.last() != Some(&a) {
                        out.push(std::mem::take(&mut cur));
                        cur.push(a);
                    }
                    if cur.last() != Some(&b) {
                        cur.push(b);
                    }
                }
                None => out.push(std::mem::take(&mut cur)),
            }
        }
        out.push(cur);
    }
    out.retain(|r| !r.is_empty());
    out
}

fn stroke_width(w: f64) -> f64 { if w.is_finite() && w > 0.0 { w.min(100.0) } else { 1.5 } }

fn dash_pattern(w: f64) -> (f64, f64) { (3.0 * w + 4.0, 2.0 * w + 3.0) }

/// Pixel-centre coordinate for a crisp 1 px axis-aligned line.
fn crisp(v: f64) -> f64 { v.floor() + 0.5 }

fn line(pts: Vec<(f64, f64)>, color: [u8; 3]) -> Prim { Prim::Line { pts, color, width: 1.0, dashed: false } }

fn text(x: f64, y: f64, s: &str, size: f64, anchor: Anchor, color: [u8; 3]) -> Prim {
    Prim::Text { x, y, s: s.to_string(), size, anchor, color, bold: false, vertical: false }
}

fn build(fig: &Figure) -> Vec<Prim> {
    let mut out = Vec::new();
    let lay = layout(fig);
    if !fig.title.is_empty() {
        let (x, s) = (fig.width as f64 / 2.0, fig.title.clone());
        out.push(Prim::Text { x, y: 23.0, s, size: 15.0, anchor: Anchor::Middle, color: TEXT, bold: true, vertical: false });
    }
    for (p, b) in fig.panels.iter().zip(&lay.panels) {
        let r = b.plot;
        let (pw, ph) = (r.x1 - r.x0, r.y1 - r.y0);
        let mx = |x: f64| r.x0 + (x - lay.xlo) / (lay.xhi - lay.xlo) * pw;
        let my = |y: f64| r.y1 - (y - b.ylo) / (b.yhi - b.ylo) * ph;
        let (xt, xstep) = ticks_with_step(lay.xlo, lay.xhi, (pw / 80.0).clamp(2.0, 10.0) as usize);
        let (yt, ystep) = ticks_with_step(b.ylo, b.yhi, (ph / 32.0).clamp(3.0, 8.0) as usize);
        out.push(Prim::Rect { r, fill: Some(WHITE), stroke: None });
        out.push(Prim::Clip(Some(r)));
        out.extend(yt.iter().map(|&t| line(vec![(r.x0, crisp(my(t))), (r.x1, crisp(my(t)))], GRID)));
        out.extend(xt.iter().map(|&t| line(vec![(crisp(mx(t)), r.y0), (crisp(mx(t)), r.y1)], GRID)));
        if b.ylo <= 0.0 && 0.0 <= b.yhi {
            out.push(line(vec![(r.x0, crisp(my(0.0))), (r.x1, crisp(my(0.0)))], ZERO));
        }
        for s in &p.series {
            for pts in series_runs(s, |x, y| (mx(x), my(y)), r) {
                out.push(Prim::Line { pts, color: s.color, width: stroke_width(s.width), dashed: s.dashed });
            }
        }
        out.push(Prim::Clip(None));
        out.push(Prim::Rect { r, fill: None, stroke: Some(FRAME) });
        for &t in &yt {
            out.push(line(vec![(r.x0 - 4.0, crisp(my(t))), (r.x0, crisp(my(t)))], FRAME));
            out.push(text(r.x0 - 7.0, my(t) + 4.0, &fmt_tick(t, ystep), 11.0, Anchor::End, TICK_TEXT));
        }
        for &t in &xt {
            out.push(line(vec![(crisp(mx(t)), r.y1), (crisp(mx(t)), r.y1 + 4.0)], FRAME));
            out.push(text(mx(t), r.y1 + 15.0, &fmt_tick(t, xstep), 11.0, Anchor::Middle, TICK_TEXT));
        }
        let cx = (r.x0 + r.x1) / 2.0;
        if !p.title.is_empty() {
            let s = p.title.clone();
            out.push(Prim::Text { x: cx, y: r.y0 - 6.0, s, size: 13.0, anchor: Anchor::Middle, color: TEXT, bold: true, vertical: false });
        }
        if !p.x_label.is_empty() {
            out.push(text(cx, r.y1 + 31.0, &p.x_label, 12.0, Anchor::Middle, TEXT));
        }
        if !p.y_label.is_empty() {
            let (y, s) = ((r.y0 + r.y1) / 2.0, p.y_label.clone());
            out.push(Prim::Text { x: 16.0, y, s, size: 12.0, anchor: Anchor::Middle, color: TEXT, bold: false, vertical: true });
        }
        legend(p, r, &mut out);
    }
    out
}

/// Legend box at the top-right inside the plot area: a line swatch and the label per labelled series.
fn legend(p: &Panel, r: Rect, out: &mut Vec<Prim>) {
    let items: Vec<&Series> = p.series.iter().filter(|s| !s.label.is_empty()).collect();
    if items.is_empty() { return; }
    let (pad, row, font) = (6.0, 15.0, 11.0);
    let tw = items.iter().map(|s| s.label.chars().count() as f64 * font * 0.6).fold(0.0, f64::max);
    let (bw, bh) = ((2.0 * pad + 28.0 + tw).round(), (2.0 * pad + row * items.len() as f64).round());
    let (bx, by) = ((r.x1 - 8.0 - bw).round() + 0.5, r.y0 + 8.0);
    out.push(Prim::Rect { r: Rect { x0: bx, y0: by, x1: bx + bw, y1: by + bh }, fill: Some(WHITE), stroke: Some(LEGEND_BORDER) });
    for (i, s) in items.iter().enumerate() {
        let cy = by + pad + row * (i as f64 + 0.5);
        let pts = vec![(bx + pad, cy), (bx + pad + 22.0, cy)];
        out.push(Prim::Line { pts, color: s.color, width: stroke_width(s.width).clamp(1.0, 4.0), dashed: s.dashed });
        out.push(text(bx + pad + 28.0, cy + 4.0, &s.label, font, Anchor::Start, TEXT));
    }
}

// ---- SVG output ----

fn num(v: f64) -> String { trim_zeros(&format!("{:.2}", v)) }

fn hex(c: [u8; 3]) -> String { format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]) }

fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"), '<' => o.push_str("&lt;"), '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"), '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' => o.push(' '), // not allowed in XML 1.0
            c => o.push(c),
        }
    }
    o
}

fn rect_attrs(r: Rect) -> String {
    format!(r#"x="{}" y="{}" width="{}" height="{}""#, num(r.x0), num(r.y0), num(r.x1 - r.x0), num(r.y1 - r.y0))
}

impl Figure {
    /// A standalone SVG document (`<svg xmlns=... viewBox=...> ... </svg>`).
    pub fn to_svg(&self) -> String {
        let (w, h) = (self.width, self.height);
        let mut o = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"Helvetica,Arial,sans-serif\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n\
             <rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n"
        );
        let (mut clip_id, mut open) = (0usize, false);
        for prim in build(self) {
            match prim {
                Prim::Clip(c) => {
                    if std::mem::take(&mut open) { o.push_str("</g>\n"); }
                    if let Some(r) = c {
                        let a = rect_attrs(r);
                        let _ = writeln!(o, r#"<clipPath id="c{clip_id}"><rect {a}/></clipPath><g clip-path="url(#c{clip_id})">"#);
                        (clip_id, open) = (clip_id + 1, true);
                    }
                }
                Prim::Rect { r, fill, stroke } => {
                    let fill = fill.map_or("none".to_string(), hex);
                    let stroke = stroke.map_or(String::new(), |c| format!(r#" stroke="{}""#, hex(c)));
                    let _ = writeln!(o, r#"<rect {} fill="{fill}"{stroke}/>"#, rect_attrs(r));
                }
                Prim::Line { pts, color, width, dashed } => {
                    let mut coords: Vec<String> = Vec::with_capacity(pts.len());
                    for &(x, y) in &pts {
                        let p = format!("{},{}", num(x), num(y));
                        if coords.last() != Some(&p) {
                            coords.push(p);
                        }
                    }
                    if coords.len() == 1 {
                        coords.push(coords[0].clone()); // zero-length path: drawn as a round dot
                    }
                    let (da, db) = dash_pattern(width);
                    let dash = if dashed { format!(r#" stroke-dasharray="{},{}""#, num(da), num(db)) } else { String::new() };
                    let (c, sw, d) = (hex(color), num(width), coords.join(" "));
                    let _ = writeln!(o, r#"<path d="M{d}" fill="none" stroke="{c}" stroke-width="{sw}"{dash}/>"#);
                }
                Prim::Text { x, y, s, size, anchor, color, bold, vertical } => {
                    let anchor = match anchor { Anchor::Start => "", Anchor::Middle => r#" text-anchor="middle""#, Anchor::End => r#" text-anchor="end""# };
                    let bold = if bold { r#" font-weight="bold""# } else { "" };
                    let (x, y, c, fs) = (num(x), num(y), hex(color), num(size));
                    let rot = if vertical { format!(r#" transform="rotate(-90 {x} {y})""#) } else { String::new() };
                    let _ = writeln!(o, r#"<text x="{x}" y="{y}" font-size="{fs}" fill="{c}"{anchor}{bold}{rot}>{}</text>"#, escape(&s));
                }
            }
        }
        if open { o.push_str("</g>\n"); }
        o.push_str("</svg>\n");
        o
    }

    /// Rasterises the figure: `(width, height, row-major RGB8 pixels)`, `len = width * height * 3`.
    pub fn to_rgb(&self) -> (u32, u32, Vec<u8>) {
        let mut c = Canvas::new(self.width as usize, self.height as usize);
        if c.w == 0 || c.h == 0 { return (self.width, self.height, Vec::new()); }
        for prim in build(self) {
            match prim {
                Prim::Clip(r) => c.set_clip(r),
                Prim::Rect { r, fill, stroke } => {
                    if let Some(f) = fill {
                        c.fill(r.x0, r.y0, r.x1, r.y1, f);
                    }
                    if let Some(s) = stroke {
                        c.stroke(&[(r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1), (r.x0, r.y0)], s, 1.0, false);
                    }
                }
                Prim::Line { pts, color, width, dashed } => c.stroke(&pts, color, width, dashed),
                Prim::Text { x, y, s, size, anchor, color, vertical, .. } => c.text(x, y, &s, size, anchor, color, vertical),
            }
        }
        (self.width, self.height, c.px)
    }
}

// ---- Raster output ----

/// Classic 5x7 font for ASCII 0x20..=0x7E: 5 column bytes per glyph (hex), bit 0 = top row.
const FONT_HEX: [&str; 10] = [
    "000000000000005f00000007000700147f147f14242a7f2a12231308646236495522500005030000001c2241000041221c00",
    "14083e081408083e080800503000000808080808006060000020100804023e5149453e00427f400042615149462141454b31",
    "1814127f1027454545393c4a49493001710905033649494936064949291e0036360000005636000008142241001414141414",
    "00412214080201510906324979413e7e1111117e7f494949363e414141227f4141221c7f494949417f090909013e4149497a",
    "7f0808087f00417f41002040413f017f081422417f404040407f020c027f7f0408107f3e4141413e7f090909063e4151215e",
    "7f09192946464949493101017f01013f4040403f1f2040201f3f4038403f631408146307087008076151494543007f414100",
    "02040810200041417f0004020102044040404040000102040020545454787f484444383844444420384444487f3854545418",
    "087e0901020c5252523e7f0804047800447d40002040443d007f1028440000417f40007c041804787c080404783844444438",
    "7c14141408081414187c7c080404084854545420043f4440203c4040207c1c2040201c3c4030403c44281028440c5050503c",
    "4464544c44000836410000007f000000413608001008081008",
];

/// Column bytes of the glyph for `ch` (`?` for characters outside printable ASCII).
fn glyph(ch: char) -> [u8; 5] {
    let code = if (' '..='~').contains(&ch) { ch as usize } else { '?' as usize };
    let mut g = [0u8; 5];
    for (k, b) in g.iter_mut().enumerate() {
        let idx = ((code - 0x20) * 5 + k) * 2; // hex-digit offset into the concatenated table
        *b = u8::from_str_radix(&FONT_HEX[idx / 100][idx % 100..idx % 100 + 2], 16).unwrap_or(0);
    }
    g
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
    /// Per-pixel coverage of the polyline being stroked, and the pixels it touched.
    cov: Vec<f32>,
    touched: Vec<usize>,
    /// Clip in pixel indices: x0, y0, x1, y1 (exclusive).
    clip: (i64, i64, i64, i64),
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Canvas { w, h, px: vec![255; w * h * 3], cov: vec![0.0; w * h], touched: Vec::new(), clip: (0, 0, w as i64, h as i64) }
    }

    fn set_clip(&mut self, r: Option<Rect>) {
        let (w, h) = (self.w as i64, self.h as i64);
        let f = |v: f64, m: i64| v.clamp(0.0, m as f64) as i64;
        self.clip = r.map_or((0, 0, w, h), |r| (f(r.x0.floor(), w), f(r.y0.floor(), h), f(r.x1.ceil(), w), f(r.y1.ceil(), h)));
    }

    /// Pixel-index range `[a, b)` clamped to `[lo, hi)`.
    fn span(a: f64, b: f64, lo: i64, hi: i64) -> (i64, i64) {
        let c = |v: f64| v.max(lo as f64).min(hi as f64) as i64;
        (c(a), c(b))
    }

    fn fill(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3]) {
        let (cx0, cy0, cx1, cy1) = self.clip;
        let (xa, xb) = Self::span(x0.round(), x1.round(), cx0, cx1);
        let (ya, yb) = Self::span(y0.round(), y1.round(), cy0, cy1);
        for y in ya..yb {
            for x in xa..xb {
                let i = (y as usize * self.w + x as usize) * 3;
                self.px[i..i + 3].copy_from_slice(&c);
            }
        }
    }

    /// Accumulates (max) coverage of a round-capped segment of half-width `r`.
    fn add_segment(&mut self, a: (f64, f64), b: (f64, f64), r: f64) {
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) { return; }
        let (cx0, cy0, cx1, cy1) = self.clip;
        let m = r + 1.0;
        let (xa, xb) = Self::span((a.0.min(b.0) - m).floor(), (a.0.max(b.0) + m).ceil(), cx0, cx1);
        let (ya, yb) = Self::span((a.1.min(b.1) - m).floor(), (a.1.max(b.1) + m).ceil(), cy0, cy1);
        let (vx, vy) = (b.0 - a.0, b.1 - a.1);
        let len2 = vx * vx + vy * vy;
        for y in ya..yb {
            let py = y as f64 + 0.5;
            for x in xa..xb {
                let px = x as f64 + 0.5;
                let t = if len2 > 0.0 { (((px - a.0) * vx + (py - a.1) * vy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let (dx, dy) = (px - a.0 - t * vx, py - a.1 - t * vy);
                let cov = (r + 0.5 - (dx * dx + dy * dy).sqrt()).clamp(0.0, 1.0) as f32;
                let i = y as usize * self.w + x as usize;
                if cov > self.cov[i] {
                    if self.cov[i] == 0.0 { self.touched.push(i); }
                    self.cov[i] = cov;
                }
            }
        }
    }

    /// Strokes a polyline; coverage is merged over the whole polyline (clean joins), then alpha-blended once.
    fn stroke(&mut self, pts: &[(f64, f64)], color: [u8; 3], width: f64, dashed: bool) {
        let w = stroke_width(width);
        let r = w.max(1.0) / 2.0;
        if pts.len() == 1 {
            self.add_segment(pts[0], pts[0], r);
        }
        let (on, off) = dash_pattern(w);
        let mut phase = 0.0f64;
        for s in pts.windows(2) {
            let (a, b) = (s[0], s[1]);
            let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
            if !(dashed && len > 0.0 && len.is_finite()) {
                self.add_segment(a, b, r);
                continue;
            }
            let at = |t: f64| (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
            let mut t = 0.0;
            while t < len {
                let pos = phase % (on + off);
                let e = (t + if pos < on { on - pos } else { on + off - pos }).min(len);
                if e <= t { break; }
                if pos < on {
                    self.add_segment(at(t), at(e), r);
                }
                (phase, t) = (pos + e - t, e);
            }
        }
        let alpha = w.min(1.0) as f32; // sub-pixel widths: 1 px line at proportional opacity
        for k in 0..self.touched.len() {
            let i = self.touched[k];
            let a = (self.cov[i] * alpha).clamp(0.0, 1.0);
            for (ch, &c) in self.px[i * 3..i * 3 + 3].iter_mut().zip(&color) {
                *ch = (*ch as f32 + (c as f32 - *ch as f32) * a).round() as u8;
            }
            self.cov[i] = 0.0;
        }
        self.touched.clear();
    }

    /// Draws text with the 5x7 font at an integer scale; `vertical` reads bottom to top; `y` is the baseline.
    #[allow(clippy::too_many_arguments)]
    fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: Anchor, color: [u8; 3], vertical: bool) {
        let n = (s.chars().count() as f64 * 6.0 - 1.0).max(0.0);
        let k = if size >= 14.0 && 2.0 * n + 8.0 <= self.w as f64 { 2.0 } else { 1.0 }; // large titles, if they fit
        let tw = n * k;
        let u0 = match anchor { Anchor::Start => 0.0, Anchor::Middle => -(tw / 2.0).round(), Anchor::End => -tw };
        let (x, y) = (x.round(), y.round());
        for (ci, ch) in s.chars().enumerate() {
            for (gx, col) in glyph(ch).iter().enumerate() {
                for gy in (0..7).filter(|gy| col >> gy & 1 == 1) {
                    let (u, v) = (u0 + (ci as f64 * 6.0 + gx as f64) * k, (gy as f64 - 7.0) * k);
                    if vertical {
                        self.fill(x + v, y - u - k, x + v + k, y - u, color);
                    } else {
                        self.fill(x + u, y + v, x + u + k, y + v + k, color);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(label: &str, x: Vec<f64>, y: Vec<f64>, color: [u8; 3]) -> Series {
        Series { label: label.into(), x, y, color, width: 2.0, dashed: false }
    }

    fn panel(series: Vec<Series>, y_range: Option<(f64, f64)>) -> Panel {
        Panel { title: String::new(), x_label: String::new(), y_label: String::new(), series, y_range, height_weight: 1.0 }
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    #[test]
    fn ticks() {
        assert!(close(&nice_ticks(0.0, 1.0, 5), &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]));
        assert!(close(&nice_ticks(0.0, 10.0, 5), &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]));
        assert!(close(&nice_ticks(-1.0, 1.0, 4), &[-1.0, -0.5, 0.0, 0.5, 1.0]));
        assert!(close(&nice_ticks(-0.13, 0.47, 5), &[-0.1, 0.0, 0.1, 0.2, 0.3, 0.4]));
        assert_eq!(nice_ticks(1.0, 0.0, 5), nice_ticks(0.0, 1.0, 5));
        assert_eq!(nice_ticks(0.0, 1e-6, 2), vec![0.0, 5e-7, 1e-6]);
        assert_eq!(nice_ticks(0.0, 1.0, 10)[3], 0.3);
        assert_eq!(nice_ticks(2.5, 2.5, 5), vec![2.5]);
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty() && nice_ticks(0.0, f64::INFINITY, 5).is_empty());
        assert!(nice_ticks(0.0, 1.0, 0).len() >= 2);
        let t = nice_ticks(3.7, 1234.5, 6);
        assert!(t.len() >= 4 && t.len() <= 10 && t[0] >= 3.7 && *t.last().unwrap() <= 1234.5);
    }

    #[test]
    fn tick_labels() {
        let cases = [(0.0, 0.5, "0"), (0.5, 0.5, "0.5"), (1.0, 0.5, "1"), (-2.5, 0.5, "-2.5"), (1e-6, 5e-7, "1e-6")];
        let more = [(1.5e-6, 5e-7, "1.5e-6"), (2e5, 1e5, "2e5"), (1e-17, 0.2, "0"), (40.0, 20.0, "40"), (-0.25, 0.05, "-0.25")];
        for (v, step, s) in cases.into_iter().chain(more) {
            assert_eq!(fmt_tick(v, step), s);
        }
    }

    #[test]
    fn palette_distinct() {
        let c: Vec<_> = (0..10).map(palette).collect();
        assert!((0..10).all(|i| (0..i).all(|j| c[i] != c[j])));
        assert_eq!(palette(10), palette(0));
    }

    fn demo() -> Figure {
        let x: Vec<f64> = (0..=200).map(|i| i as f64 / 200.0 * 6.0).collect();
        let f: Vec<f64> = x.iter().map(|&t| t.sin()).collect();
        let mut s = vec![series("f(x) <exact> & \"more\"", x.clone(), f.clone(), palette(0))];
        s.push(Series { dashed: true, ..series("approx", x.clone(), f.iter().map(|v| v * 0.98).collect(), palette(1)) });
        for k in 0..5 {
            let y = x.iter().map(|&t| (t * k as f64).cos() * 0.2).collect();
            s.push(Series { width: 0.6, ..series("", x.clone(), y, palette(k)) });
        }
        let err = series("error", x.clone(), f.iter().map(|v| v * 0.02).collect(), palette(3));
        let p2 = Panel { x_label: "x".into(), y_label: "error".into(), height_weight: 0.5, ..panel(vec![err], None) };
        let p1 = Panel { title: "Approximation".into(), y_label: "value".into(), ..panel(s, None) };
        Figure { width: 640, height: 480, title: "sin(x) in a basis".into(), panels: vec![p1, p2] }
    }

    #[test]
    fn svg_well_formed() {
        let svg = demo().to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("f(x) &lt;exact&gt; &amp; &quot;more&quot;") && !svg.contains("<exact>"));
        for l in ["approx", "error", "Approximation", "sin(x) in a basis", "value"] {
            assert!(svg.contains(&format!(">{l}</text>")), "missing {l}");
        }
        assert_eq!(svg.matches("<g ").count(), svg.matches("</g>").count());
        assert!(svg.contains("stroke-dasharray"));
        // Legend boxes: one per panel; the unlabelled basis functions are not listed.
        assert_eq!(svg.matches(&format!(r#"stroke="{}""#, hex(LEGEND_BORDER))).count(), 2);
        let legend_texts = build(&demo()).iter().filter(|p| matches!(p, Prim::Text { anchor: Anchor::Start, .. })).count();
        assert_eq!(legend_texts, 3);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn raster_line_position() {
        // A horizontal black line at y = 0.55 in a [0, 1] range.
        let s = series("", vec![0.0, 0.25, 0.5, 0.75, 1.0], vec![0.55; 5], [0, 0, 0]);
        let fig = Figure { width: 400, height: 300, title: String::new(), panels: vec![panel(vec![s], Some((0.0, 1.0)))] };
        let (w, h, px) = fig.to_rgb();
        assert_eq!((w, h, px.len()), (400, 300, 400 * 300 * 3));
        let r = layout(&fig).panels[0].plot;
        let row = (r.y1 - 0.55 * (r.y1 - r.y0)).floor() as usize; // between grid lines
        let col = ((r.x0 + r.x1) / 2.0) as usize + 3;
        let at = |x: usize, y: usize| px[(y * 400 + x) * 3];
        assert!(at(col, row) < 60, "line pixel {}", at(col, row));
        assert!(at(col, row - 30) > 200 && at(col, row + 30) > 200);
        assert_eq!(at(2, 2), 255); // background
        assert!(at(r.x0 as usize, row + 30) < 150); // frame
        assert_eq!(at(r.x0 as usize - 2, row), 255); // clipped: nothing left of the frame
    }

    #[test]
    fn robust_inputs() {
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        let s = vec![
            series("nan", vec![0.0, 1.0, nan, 3.0, 4.0, 5.0], vec![1.0, inf, 2.0, nan, 3.0, -1e300], palette(0)),
            series("single", vec![2.0], vec![1.5], palette(1)),
            series("short", vec![0.0, 1.0, 2.0], vec![1.0], palette(2)),
            Series { width: nan, dashed: true, ..series("flat", vec![0.0, 5.0], vec![7.0, 7.0], palette(3)) },
        ];
        let flat = panel(vec![series("c", vec![1.0, 2.0], vec![3.0, 3.0], palette(4))], None);
        let bad = Panel { height_weight: nan, ..panel(vec![], Some((nan, 1.0))) };
        let panels = vec![panel(s, None), flat, bad, panel(vec![], Some((2.0, 2.0)))];
        let fig = Figure { width: 300, height: 400, title: "t".into(), panels };
        let svg = fig.to_svg();
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(svg.contains(r#"<path d="M"#));
        assert_eq!(fig.to_rgb().2.len(), 300 * 400 * 3);
        let lay = layout(&fig);
        assert!(lay.panels.iter().all(|p| p.yhi > p.ylo && p.yhi.is_finite() && p.ylo.is_finite()));
        assert!(lay.panels[1].ylo < 3.0 && lay.panels[1].yhi > 3.0);
        let all_nan = panel(vec![series("z", vec![nan; 3], vec![nan; 3], palette(0))], None);
        let fig2 = Figure { width: 50, height: 30, title: String::new(), panels: vec![all_nan.clone(), all_nan] };
        assert!(fig2.to_svg().ends_with("</svg>\n"));
        assert_eq!(fig2.to_rgb().2.len(), 50 * 30 * 3);
    }

    #[test]
    fn empty_figures() {
        let f = Figure { width: 0, height: 0, title: String::new(), panels: vec![] };
        assert!(f.to_svg().starts_with("<svg"));
        assert_eq!(f.to_rgb(), (0, 0, vec![]));
        let f = Figure { width: 120, height: 80, title: "only a title".into(), panels: vec![] };
        assert_eq!(f.to_rgb().2.len(), 120 * 80 * 3);
        let f = Figure { width: 120, height: 80, title: String::new(), panels: vec![panel(vec![], None)] };
        assert!(f.to_svg().contains("<rect"));
        assert_eq!(f.to_rgb().2.len(), 120 * 80 * 3);
    }

    #[test]
    fn font_and_clipping() {
        assert_eq!(glyph('0'), [0x3e, 0x51, 0x49, 0x45, 0x3e]);
        assert_eq!(glyph('~'), [0x10, 0x08, 0x08, 0x10, 0x08]);
        assert_eq!(glyph('\u{3b8}'), glyph('?'));
        let r = Rect { x0: 0.0, y0: 0.0, x1: 10.0, y1: 10.0 };
        assert_eq!(clip_seg((-5.0, 5.0), (15.0, 5.0), r), Some(((0.0, 5.0), (10.0, 5.0))));
        assert_eq!(clip_seg((-5.0, -5.0), (-1.0, 20.0), r), None);
        let s = series("", vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![5.0, 5.0, 50.0, 5.0, 5.0], [0; 3]);
        assert_eq!(series_runs(&s, |x, y| (x * 2.5, y), r).len(), 2); // leaves the box and comes back
    }
}
