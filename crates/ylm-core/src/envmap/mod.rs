//! Environment-map layouts: where each texel looks, its exact solid angle, and the
//! projection of a whole map onto SH. Pure maths on pixel arrays (no files; see `ylm-io`).
//!
//! # Frames (docs/CONVENTIONS.md, "Environment maps")
//! Every layout maps texel centres to unit directions in **ylm's frame** (+z up). The
//! layouts that come from y-up tools (OpenGL cube maps, Debevec's angular probes) are
//! defined in their native y-up frame $(x, y, z)_n$ and brought to ylm's frame by the
//! documented map $(x, y, z)_n \mapsto (x, -z, y)$, so "up" in the picture is +z here.
//! Images are row-major from the top row, channel-minor: `pixel[(row·W + col)·C + c]`.
//!
//! - **Lat-long** (equirectangular), H × W: row r at $\theta = \pi(r+\frac12)/H$ from +z,
//!   column j at $\phi = 2\pi(j+\frac12)/W$ from +x towards +y (the [`RingGrid::equirect`]
//!   grid). Texel solid angle: the exact band integral
//!   $(\cos\theta_{r} - \cos\theta_{r+1})\,2\pi/W$.
//! - **Angular map** (Debevec's light probe), square N × N: $(u, v) \in [-1, 1]^2$ with u to
//!   the right and v up, $r = \sqrt{u^2+v^2} \le 1$, native direction
//!   $(\frac uv \ldots) = (\sin(\pi r)\,u/r,\ \sin(\pi r)\,v/r,\ -\cos(\pi r))$: the centre looks
//!   along −z_n (forward), the rim is +z_n. Solid angle element
//!   $d\omega = \pi\,\frac{\sin\pi r}{r}\,du\,dv$, integrated over each texel by an 8 × 8
//!   Gauss–Legendre rule on the part inside the disc (texels outside weigh 0).
//! - **Cube crosses**, drawn as seen from inside (HDRShop, Debevec's `*_cross.hdr`), in the
//!   angular map's native frame: the centre cell looks forward along −z_n with +x_n right
//!   and +y_n up; top +y, bottom −y, left −x, right +x; the back face (+z_n) is the fourth
//!   cell of the vertical cross (3 × 4, stored upside down) or the fourth of the middle row
//!   of the horizontal cross (4 × 3). Face coordinates $(s, t) \in [-1, 1]^2$, s right, t
//!   down. Texel solid angle in closed form from the corner function
//!   $F(s, t) = \operatorname{atan2}(st, \sqrt{s^2+t^2+1})$:
//!   $\Omega = F(s_1, t_1) - F(s_0, t_1) - F(s_1, t_0) + F(s_0, t_0)$.
//! - **Cube strips and six-file cube maps** (6 × 1 horizontal strip, 1 × 6 vertical strip;
//!   six separate face images are stacked into a vertical strip by the caller): faces in
//!   OpenGL order +x, −x, +y, −y, +z, −z, each stored as the OpenGL / Direct3D table
//!   ([`Face::direction`]) has it, s right and t down. That table describes the faces seen
//!   from inside in a *left-handed* y-up frame (Direct3D's: +z forward); ylm reads it in its
//!   right-handed native frame by negating z ($z_n \to -z_n$), which makes the files
//!   exactly the cells of the cross: +x right, −x left, +y top, −y bottom, **+z the front**
//!   (the cross's centre, −z_n) and −z the back. This is what cmft, Filament's cmgen, three.js
//!   (`flipEnvMap`) and the `px/nx/py/ny/pz/nz` and `right/left/top/bottom/front/back`
//!   file sets mean.
//! - **Mirror ball** (a photographed chrome sphere, square, the disc inscribed): the same
//!   picture frame as the angular map (HDRShop converts between the two by the radial remap
//!   alone). The texel at $(u, v)$, $r \le 1$, sees the direction at angle
//!   $\theta = 2\arcsin r$ from the centre direction −z_n:
//!   $(\sin\theta\,u/r,\ \sin\theta\,v/r,\ -\cos\theta)$. Its Jacobian is constant,
//!   $d\omega = 4\,du\,dv$ ($\sin\theta\,d\theta = 4r\,dr$), so a texel weighs exactly
//!   4 × (area of the texel inside the disc), in closed form ([`disc_rect_area`]).
//!   Directions near the rim are compressed without bound (the whole back hemisphere
//!   lies in the outer ring $r > 1/\sqrt2$), which is why probes prefer the angular map.
//!
//! Every layout's weights total 4π to rounding (tested).

pub mod latlong;
pub mod report;
pub mod sky;

use crate::error::{CoreError, Result};
use crate::grid::RingGrid;
use crate::parallel::Threads;
use crate::sh::ShEval;
use crate::sht::ShtPlan;
use std::f64::consts::PI;

/// Native y-up direction → ylm's frame: $(x, y, z)_n \mapsto (x, -z, y)$.
#[inline]
pub fn from_y_up(d: [f64; 3]) -> [f64; 3] {
    [d[0], -d[2], d[1]]
}

/// The six cube faces in OpenGL order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    PosX,
    NegX,
    PosY,
    NegY,
    PosZ,
    NegZ,
}

impl Face {
    /// All faces in OpenGL order.
    pub const ALL: [Face; 6] = [Face::PosX, Face::NegX, Face::PosY, Face::NegY, Face::PosZ, Face::NegZ];

    /// Native (y-up) direction of face coordinates (s, t) ∈ [−1, 1]², not normalised
    /// (OpenGL 4.6 spec, table 8.19, inverted: major axis ±1, s right, t down).
    pub fn direction(self, s: f64, t: f64) -> [f64; 3] {
        match self {
            Face::PosX => [1.0, -t, -s],
            Face::NegX => [-1.0, -t, s],
            Face::PosY => [s, 1.0, t],
            Face::NegY => [s, -1.0, -t],
            Face::PosZ => [s, -t, 1.0],
            Face::NegZ => [-s, -t, -1.0],
        }
    }
}

/// How the texels of an image are laid out on the sphere.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Equirectangular, any H × W (conventionally W = 2H).
    LatLong,
    /// Debevec's angular map, square.
    Angular,
    /// Six faces in one image as a vertical cross, W : H = 3 : 4.
    VerticalCross,
    /// Six faces in one image as a horizontal cross, W : H = 4 : 3.
    HorizontalCross,
    /// Six faces side by side in OpenGL order (+x, −x, +y, −y, +z, −z), W : H = 6 : 1.
    HorizontalStrip,
    /// Six faces stacked in OpenGL order, W : H = 1 : 6 (also six face files, stacked).
    VerticalStrip,
    /// A photographed mirror ball, square (never auto-detected: a square is an angular map).
    MirrorBall,
}

impl Layout {
    /// Every layout, in the order the docs list them.
    pub const ALL: [Layout; 7] = [
        Layout::LatLong,
        Layout::Angular,
        Layout::VerticalCross,
        Layout::HorizontalCross,
        Layout::HorizontalStrip,
        Layout::VerticalStrip,
        Layout::MirrorBall,
    ];

    /// Name as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            Layout::LatLong => "latlong",
            Layout::Angular => "angular",
            Layout::VerticalCross => "vcross",
            Layout::HorizontalCross => "hcross",
            Layout::HorizontalStrip => "hstrip",
            Layout::VerticalStrip => "vstrip",
            Layout::MirrorBall => "mirrorball",
        }
    }

    /// The layout a CLI / Python name spells (the inverse of [`Layout::name`]).
    pub fn from_name(name: &str) -> Option<Layout> {
        Layout::ALL.iter().copied().find(|l| l.name() == name)
    }

    /// The layout an image of this size most likely is: 2:1 lat-long, 1:1 angular map,
    /// 3:4 vertical cross, 4:3 horizontal cross, 6:1 horizontal strip, 1:6 vertical strip.
    /// A mirror ball is square too; it must be named.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for any other aspect ratio (name it with an override).
    pub fn detect(width: usize, height: usize) -> Result<Layout> {
        if width == 0 || height == 0 {
            return Err(CoreError::InvalidArgument { name: "image", message: format!("expected a non-empty image, got {width} × {height}") });
        }
        Ok(match (width, height) {
            (w, h) if w == 2 * h => Layout::LatLong,
            (w, h) if w == h => Layout::Angular,
            (w, h) if 4 * w == 3 * h && w % 3 == 0 => Layout::VerticalCross,
            (w, h) if 3 * w == 4 * h && h % 3 == 0 => Layout::HorizontalCross,
            (w, h) if w == 6 * h => Layout::HorizontalStrip,
            (w, h) if h == 6 * w => Layout::VerticalStrip,
            _ => {
                return Err(CoreError::InvalidArgument {
                    name: "layout",
                    message: format!(
                        "cannot tell the layout of a {width} × {height} image (expected 2:1 lat-long, 1:1 angular, 3:4 vertical cross, 4:3 horizontal cross, 6:1 horizontal strip or 1:6 vertical strip); name it with --layout (latlong, angular, vcross, hcross, hstrip, vstrip, mirrorball)"
                    ),
                })
            }
        })
    }

    /// Check that an image of this size fits the layout; returns the cube face size for
    /// crosses and strips (0 otherwise).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] naming the expected proportions.
    pub fn check(self, width: usize, height: usize) -> Result<usize> {
        let bad = |want: &str| {
            Err(CoreError::InvalidArgument { name: "layout", message: format!("a {} image must be {want}, got {width} × {height}", self.name()) })
        };
        if width == 0 || height == 0 {
            return bad("non-empty");
        }
        match self {
            Layout::LatLong => Ok(0),
            Layout::Angular | Layout::MirrorBall => if width == height { Ok(0) } else { bad("square") },
            Layout::HorizontalStrip => if width == 6 * height { Ok(height) } else { bad("6n wide and n high") },
            Layout::VerticalStrip => if height == 6 * width { Ok(width) } else { bad("n wide and 6n high") },
            Layout::VerticalCross => if width % 3 == 0 && 4 * (width / 3) == height { Ok(width / 3) } else { bad("3n wide and 4n high") },
            Layout::HorizontalCross => if height % 3 == 0 && 4 * (height / 3) == width { Ok(height / 3) } else { bad("4n wide and 3n high") },
        }
    }
}

/// Exact solid angle of the cube-face texel $[s_0, s_1] \times [t_0, t_1]$ (unit-distance face).
pub fn cube_texel_solid_angle(s0: f64, s1: f64, t0: f64, t1: f64) -> f64 {
    let f = |s: f64, t: f64| (s * t).atan2((s * s + t * t + 1.0).sqrt());
    f(s1, t1) - f(s0, t1) - f(s1, t0) + f(s0, t0)
}

/// Signed area of $[0, x] \times [0, y]$ inside the unit disc (odd in x and in y).
fn disc_corner_area(x: f64, y: f64) -> f64 {
    let (sx, sy) = (x.signum(), y.signum());
    let (x, y) = (x.abs().min(1.0), y.abs().min(1.0));
    let a = if x * x + y * y <= 1.0 {
        x * y
    } else {
        // height y up to u* = √(1 − y²), then the circle: ∫ √(1−u²) du = G(u) = (u√(1−u²) + asin u)/2
        let g = |u: f64| 0.5 * (u * (1.0 - u * u).max(0.0).sqrt() + u.asin());
        let us = (1.0 - y * y).max(0.0).sqrt();
        y * us + g(x) - g(us)
    };
    sx * sy * a
}

/// Exact area of the rectangle $[u_0, u_1] \times [v_0, v_1]$ inside the unit disc, by the
/// signed corner function $F(x, y) = |[0,x]\times[0,y] \cap D|$:
/// $F(u_1,v_1) - F(u_0,v_1) - F(u_1,v_0) + F(u_0,v_0)$.
pub fn disc_rect_area(u0: f64, u1: f64, v0: f64, v1: f64) -> f64 {
    (disc_corner_area(u1, v1) - disc_corner_area(u0, v1) - disc_corner_area(u1, v0) + disc_corner_area(u0, v0)).max(0.0)
}

/// Native (y-up, right-handed) direction of face coordinates (s, t) (s right, t down) of
/// cube face `face` in a strip or six-file cube map: the OpenGL table with z negated, i.e.
/// the cross cell of that face ([`cross_direction`]).
pub fn strip_face_direction(face: Face, s: f64, t: f64) -> [f64; 3] {
    let cell = match face {
        Face::PosX => (2, 1),
        Face::NegX => (0, 1),
        Face::PosY => (1, 0),
        Face::NegY => (1, 2),
        Face::PosZ => (1, 1),
        Face::NegZ => (3, 1),
    };
    cross_direction(Layout::HorizontalCross, cell.0, cell.1, s, t).expect("every face is a cell")
}

/// Native (y-up) direction of face coordinates (s, t) ∈ [−1, 1]² (s right, t down) in cell
/// (column, row) of a cross, as HDRShop and Debevec's `*_cross.hdr` draw them: seen from
/// inside, the centre cell looks forward along −z with +x to the right and +y up (the same
/// frame as the angular map), so neighbouring cells meet edge to edge.
fn cross_direction(layout: Layout, cx: usize, cy: usize, s: f64, t: f64) -> Option<[f64; 3]> {
    let back_row = if layout == Layout::VerticalCross { (1, 3) } else { (3, 1) };
    Some(match (cx, cy) {
        (1, 1) => [s, -t, -1.0], // front, −z
        (0, 1) => [-1.0, -t, -s], // left, −x
        (2, 1) => [1.0, -t, s],  // right, +x
        (1, 0) => [s, 1.0, -t],  // top, +y
        (1, 2) => [s, -1.0, t],  // bottom, −y
        c if c == back_row => {
            if layout == Layout::VerticalCross {
                [s, t, 1.0] // back, +z, stored upside down below the bottom face
            } else {
                [-s, -t, 1.0] // back, +z, right of the +x face
            }
        }
        _ => return None,
    })
}

/// Where each texel of a layout looks and how much solid angle it holds, one texel at a
/// time (so a projection can stream over the image without a per-texel table).
pub struct TexelMap {
    layout: Layout,
    width: usize,
    height: usize,
    /// cube face size (crosses, strips)
    face: usize,
    /// 8-point Gauss–Legendre rule (angular map Jacobian)
    gl: (Vec<f64>, Vec<f64>),
}

impl TexelMap {
    /// The map of a `width` × `height` image in `layout`.
    ///
    /// # Errors
    /// As [`Layout::check`].
    pub fn new(layout: Layout, width: usize, height: usize) -> Result<TexelMap> {
        let face = layout.check(width, height)?;
        width.checked_mul(height).ok_or_else(|| CoreError::OutputTooLarge { what: "texels", elements: width as u128 * height as u128 })?;
        Ok(TexelMap { layout, width, height, face, gl: crate::quadrature::gauss_legendre(8) })
    }

    /// Unit direction (ylm frame) and exact solid angle of the texel at (row, col); texels
    /// that belong to no direction (outside a disc, empty cross cells) weigh 0 and look
    /// along +z.
    pub fn at(&self, row: usize, col: usize) -> ([f64; 3], f64) {
        let unit = |d: [f64; 3]| {
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            [d[0] / r, d[1] / r, d[2] / r]
        };
        let (width, height) = (self.width, self.height);
        match self.layout {
            Layout::LatLong => {
                let (h, w) = (height as f64, width as f64);
                // the band integral cos θ_r − cos θ_{r+1} = 2 sin θ_c sin(π/2H), as RingGrid::equirect
                let (st, ct) = (PI * (row as f64 + 0.5) / h).sin_cos();
                let (sp, cp) = (2.0 * PI * (col as f64 + 0.5) / w).sin_cos();
                ([st * cp, st * sp, ct], 2.0 * st * (PI / (2.0 * h)).sin() * (2.0 * PI / w))
            }
            Layout::Angular => {
                let (gx, gw) = (&self.gl.0, &self.gl.1);
                let h = 2.0 / width as f64;
                let (u0, v0) = (-1.0 + col as f64 * h, 1.0 - row as f64 * h); // top-left corner
                let (uc, vc) = (u0 + 0.5 * h, v0 - 0.5 * h);
                let r = uc.hypot(vc);
                let d = if r > 1e-300 {
                    let (s, c) = (PI * r.min(1.0)).sin_cos();
                    [s * uc / r, s * vc / r, -c]
                } else {
                    [0.0, 0.0, -1.0]
                };
                // ∫∫ π sin(πr)/r over the texel ∩ disc: 8×8 Gauss–Legendre, on 16×16
                // sub-cells for texels the rim crosses (the integrand has a kink there)
                let corners = [(u0, v0), (u0 + h, v0), (u0, v0 - h), (u0 + h, v0 - h)].map(|(a, b)| a.hypot(b));
                let straddles = corners.iter().any(|&c| c > 1.0) && corners.iter().any(|&c| c < 1.0);
                let sub = if straddles { 16 } else { 1 };
                let hs = h / sub as f64;
                let mut acc = 0.0;
                for sy in 0..sub {
                    for sx in 0..sub {
                        let (cu, cv) = (u0 + (sx as f64 + 0.5) * hs, v0 - (sy as f64 + 0.5) * hs);
                        for (a, wa) in gx.iter().zip(gw) {
                            for (b, wb) in gx.iter().zip(gw) {
                                let rr = (cu + 0.5 * hs * a).hypot(cv + 0.5 * hs * b);
                                if rr <= 1.0 {
                                    let j = if rr > 1e-300 { PI * (PI * rr).sin() / rr } else { PI * PI };
                                    acc += wa * wb * j * 0.25 * hs * hs;
                                }
                            }
                        }
                    }
                }
                if acc == 0.0 {
                    return ([0.0, 0.0, 1.0], 0.0);
                }
                (from_y_up(d), acc)
            }
            Layout::MirrorBall => {
                let h = 2.0 / width as f64;
                let (u0, v1) = (-1.0 + col as f64 * h, 1.0 - row as f64 * h); // top-left corner
                let (uc, vc) = (u0 + 0.5 * h, v1 - 0.5 * h);
                let w = 4.0 * disc_rect_area(u0, u0 + h, v1 - h, v1);
                if w == 0.0 {
                    return ([0.0, 0.0, 1.0], 0.0);
                }
                let r = uc.hypot(vc);
                let d = if r <= 1e-300 {
                    [0.0, 0.0, -1.0]
                } else if r <= 1.0 {
                    let (s, c) = (2.0 * r.asin()).sin_cos();
                    [s * uc / r, s * vc / r, -c]
                } else {
                    // a rim texel whose centre lies outside the disc: the rim direction
                    [0.0, 0.0, 1.0]
                };
                (from_y_up(d), w)
            }
            Layout::HorizontalStrip | Layout::VerticalStrip => {
                let face = self.face;
                let h = 2.0 / face as f64;
                let (x, y) = (col % face, row % face);
                let f = Face::ALL[if self.layout == Layout::HorizontalStrip { col / face } else { row / face }];
                let (s0, t0) = (-1.0 + x as f64 * h, -1.0 + y as f64 * h);
                let d = strip_face_direction(f, s0 + 0.5 * h, t0 + 0.5 * h);
                (from_y_up(unit(d)), cube_texel_solid_angle(s0, s0 + h, t0, t0 + h))
            }
            Layout::VerticalCross | Layout::HorizontalCross => {
                let face = self.face;
                let h = 2.0 / face as f64;
                let (x, y) = (col % face, row % face);
                let (s0, t0) = (-1.0 + x as f64 * h, -1.0 + y as f64 * h);
                match cross_direction(self.layout, col / face, row / face, s0 + 0.5 * h, t0 + 0.5 * h) {
                    Some(d) => (from_y_up(unit(d)), cube_texel_solid_angle(s0, s0 + h, t0, t0 + h)),
                    None => ([0.0, 0.0, 1.0], 0.0),
                }
            }
        }
    }
}

/// Direction (ylm frame, unit) and exact solid angle of every texel, row-major from the
/// top; texels that belong to no direction (outside the angular disc, empty cross cells)
/// get weight 0 and direction +z ([`TexelMap::at`], all at once).
///
/// # Shapes
/// Returns (directions (H·W·3,), weights (H·W,)).
///
/// # Errors
/// As [`Layout::check`].
pub fn texels(layout: Layout, width: usize, height: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let map = TexelMap::new(layout, width, height)?;
    let n = width * height;
    let mut dirs = vec![0.0; 3 * n];
    let mut w = vec![0.0; n];
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            let (d, wt) = map.at(row, col);
            dirs[3 * i..3 * i + 3].copy_from_slice(&d);
            w[i] = wt;
        }
    }
    Ok((dirs, w))
}

/// What to do with non-finite pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NanPolicy {
    /// Fail, naming the first bad pixel.
    #[default]
    Error,
    /// Treat them as 0.
    Zero,
}

/// Project an environment map onto real SH: $c_{lm,ch} = \sum_i \Omega_i\,L_{i,ch}\,y_l^m(\mathbf d_i)$,
/// each texel weighted by its exact solid angle.
///
/// Lat-long maps up to [`latlong::PIXEL_EXACT_L_MAX`] are projected **pixel-exactly**
/// ([`latlong::project_latlong`]: the integral of $y_l^m$ over every cell, streaming,
/// separable, O(L·H·W + L²·H)); above that by the ring transform ([`ShtPlan::analysis`] on
/// [`RingGrid::equirect`]) with the φ integral made exact. The other layouts are a direct
/// sum at texel centres with exact texel solid angles, O(L²·H·W), streaming: each work
/// item of 32 768 texels computes its own directions and weights ([`TexelMap`]) and a
/// partial sum, added in item order (the same bits for any thread count; memory beyond
/// the image is O(L²·(1024 + C)) per thread).
///
/// # Shapes
/// `pixels`: (H, W, C) row-major from the top, linear radiance, f32 (what the readers
/// return) or f64 (used as it is, never rounded); returns (n, C) f64, n = (l_max+1)².
///
/// # Errors
/// [`CoreError::ShapeMismatch`]; layout errors as [`Layout::check`]; a non-finite pixel under
/// [`NanPolicy::Error`] is [`CoreError::NonFinite`] with the row-major pixel index as `row`.
#[allow(clippy::too_many_arguments)]
pub fn project<T: latlong::Pixel>(
    pixels: &[T],
    width: usize,
    height: usize,
    channels: usize,
    layout: Layout,
    l_max: usize,
    cs_phase: bool,
    nan: NanPolicy,
    threads: Threads,
) -> Result<Vec<f64>> {
    crate::sh::check_l_max(l_max as i64)?;
    layout.check(width, height)?;
    let n_pix = width * height;
    if channels == 0 || pixels.len() != n_pix * channels {
        return Err(CoreError::ShapeMismatch {
            what: "environment map pixels",
            expected: format!("({height}, {width}, C) = {} values for C = {channels}", n_pix * channels),
            got: format!("{} values", pixels.len()),
        });
    }
    let value = |i: usize| -> Result<f64> {
        let v = pixels[i].to_f64();
        if v.is_finite() {
            Ok(v)
        } else {
            match nan {
                NanPolicy::Error => Err(CoreError::NonFinite { what: "pixel (row-major index)", row: i / channels }),
                NanPolicy::Zero => Ok(0.0),
            }
        }
    };
    let n = (l_max + 1) * (l_max + 1);
    if layout == Layout::LatLong {
        if l_max <= latlong::PIXEL_EXACT_L_MAX {
            return latlong::project_latlong(pixels, width, height, channels, l_max, cs_phase, nan, threads);
        }
        // high degree: the ring transform at row centres (exact band weights), with the
        // φ integral over each pixel made exact by the sinc factor per m
        let samples = (0..pixels.len()).map(value).collect::<Result<Vec<f64>>>()?;
        let plan = ShtPlan::one_shot(RingGrid::equirect(height, width)?, l_max, cs_phase)?;
        let mut out = vec![0.0; n * channels];
        plan.analysis(&samples, &mut out, channels, threads)?;
        let dphi = 2.0 * std::f64::consts::PI / width as f64;
        for l in 0..=l_max {
            for m in -(l as i64)..=(l as i64) {
                let f = latlong::sinc_factor(m.unsigned_abs() as usize, dphi);
                let i = (l as i64 * (l as i64 + 1) + m) as usize;
                out[i * channels..(i + 1) * channels].iter_mut().for_each(|v| *v *= f);
            }
        }
        return Ok(out);
    }
    // direct sum at texel centres, streaming: fixed chunks of TEXELS_PER_CHUNK texels, each
    // computing its own directions and weights and its partial (n, C) sum; the partial sums
    // are added in chunk order, so the bits do not depend on the thread count, and nothing
    // of the image's size is allocated
    let map = TexelMap::new(layout, width, height)?;
    let eval = ShEval::<f64>::new(l_max, cs_phase, false)?;
    const TEXELS_PER_BLOCK: usize = 1024;
    const BLOCKS_PER_JOB: usize = 32;
    let job = |first: usize| -> Result<Vec<f64>> {
        let mut part = vec![0.0; n * channels];
        let mut idx: Vec<(usize, f64)> = Vec::with_capacity(TEXELS_PER_BLOCK);
        let mut sel: Vec<f64> = Vec::with_capacity(3 * TEXELS_PER_BLOCK);
        let mut y = vec![0.0; TEXELS_PER_BLOCK * n];
        let last = (first + TEXELS_PER_BLOCK * BLOCKS_PER_JOB).min(n_pix);
        for start in (first..last).step_by(TEXELS_PER_BLOCK) {
            let end = (start + TEXELS_PER_BLOCK).min(last);
            idx.clear();
            sel.clear();
            for i in start..end {
                let (d, wt) = map.at(i / width, i % width);
                if wt > 0.0 {
                    idx.push((i, wt));
                    sel.extend_from_slice(&d);
                }
            }
            let k = idx.len();
            if k == 0 {
                continue;
            }
            eval.eval_xyz_into(&sel, &mut y[..k * n], None, Threads::Count(1))?;
            for (row, &(i, wt)) in idx.iter().enumerate() {
                let yr = &y[row * n..(row + 1) * n];
                for ch in 0..channels {
                    let lw = value(i * channels + ch)? * wt;
                    if lw != 0.0 {
                        for (o, yv) in part.iter_mut().skip(ch).step_by(channels).zip(yr) {
                            *o += lw * yv;
                        }
                    }
                }
            }
        }
        Ok(part)
    };
    let starts: Vec<usize> = (0..n_pix).step_by(TEXELS_PER_BLOCK * BLOCKS_PER_JOB).collect();
    let parts: Vec<Result<Vec<f64>>> = if threads.resolve() <= 1 || starts.len() == 1 {
        starts.into_iter().map(job).collect()
    } else {
        use rayon::prelude::*;
        crate::parallel::install(threads, || starts.into_par_iter().map(job).collect())
    };
    let mut out = vec![0.0; n * channels];
    for p in parts {
        for (o, v) in out.iter_mut().zip(p?) {
            *o += v;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_total_four_pi() {
        for (layout, w, h) in [
            (Layout::LatLong, 64, 32),
            (Layout::Angular, 64, 64),
            (Layout::VerticalCross, 48, 64),
            (Layout::HorizontalCross, 64, 48),
            (Layout::HorizontalStrip, 96, 16),
            (Layout::VerticalStrip, 16, 96),
            (Layout::MirrorBall, 64, 64),
            (Layout::MirrorBall, 63, 63),
        ] {
            let (_, wt) = texels(layout, w, h).unwrap();
            let total: f64 = wt.iter().sum();
            let tol = if layout == Layout::Angular { 1e-7 } else { 1e-12 };
            assert!((total - 4.0 * PI).abs() < tol, "{layout:?}: {total}");
        }
    }

    #[test]
    fn cube_faces_are_orthonormal_and_right_handed() {
        // OpenGL: face +x at (s, t) = (0, 0) looks along +x; s increases towards −z, t towards −y
        assert_eq!(Face::PosX.direction(0.0, 0.0), [1.0, 0.0, 0.0]);
        assert_eq!(Face::PosX.direction(1.0, 0.0), [1.0, 0.0, -1.0]);
        assert_eq!(Face::PosZ.direction(1.0, 1.0), [1.0, -1.0, 1.0]);
        // adjacent faces meet: the right edge of +z is the left edge of +x
        for t in [-0.5, 0.0, 0.7] {
            assert_eq!(Face::PosZ.direction(1.0, t), Face::PosX.direction(-1.0, t));
            assert_eq!(Face::NegX.direction(1.0, t), Face::PosZ.direction(-1.0, t));
            assert_eq!(Face::PosX.direction(1.0, t), Face::NegZ.direction(-1.0, t));
        }
        // the top edge of +z meets the bottom edge of +y
        for s in [-0.5, 0.3] {
            assert_eq!(Face::PosZ.direction(s, -1.0), Face::PosY.direction(s, 1.0));
        }
    }

    #[test]
    fn cross_cells_meet_edge_to_edge() {
        for layout in [Layout::VerticalCross, Layout::HorizontalCross] {
            let d = |cx, cy, s, t| cross_direction(layout, cx, cy, s, t).unwrap();
            let back = if layout == Layout::VerticalCross { (1, 3) } else { (3, 1) };
            for a in [-0.6, 0.0, 0.9] {
                assert_eq!(d(1, 1, 1.0, a), d(2, 1, -1.0, a)); // front | right
                assert_eq!(d(0, 1, 1.0, a), d(1, 1, -1.0, a)); // left | front
                assert_eq!(d(1, 0, a, 1.0), d(1, 1, a, -1.0)); // top over front
                assert_eq!(d(1, 1, a, 1.0), d(1, 2, a, -1.0)); // front over bottom
                if layout == Layout::VerticalCross {
                    assert_eq!(d(1, 2, a, 1.0), d(back.0, back.1, a, -1.0)); // bottom over back
                    assert_eq!(d(back.0, back.1, a, 1.0), d(1, 0, a, -1.0)); // back wraps to top
                } else {
                    assert_eq!(d(2, 1, 1.0, a), d(back.0, back.1, -1.0, a)); // right | back
                    assert_eq!(d(back.0, back.1, 1.0, a), d(0, 1, -1.0, a)); // back wraps to left
                }
            }
            // the front centre looks along −z_n, as the angular map's centre
            assert_eq!(d(1, 1, 0.0, 0.0), [0.0, 0.0, -1.0]);
        }
    }

    #[test]
    fn strip_faces_are_the_opengl_table_read_right_handed() {
        // the OpenGL / Direct3D table is left-handed; negating z makes it the cross's cells
        for f in Face::ALL {
            for (s, t) in [(0.0, 0.0), (0.3, -0.8), (-1.0, 1.0), (0.9, 0.2)] {
                let g = f.direction(s, t);
                assert_eq!(strip_face_direction(f, s, t), [g[0], g[1], -g[2]], "{f:?} at ({s}, {t})");
            }
        }
        // +z is the front: the centre of the cross, looking along −z_n
        assert_eq!(strip_face_direction(Face::PosZ, 0.0, 0.0), [0.0, 0.0, -1.0]);
    }

    #[test]
    fn disc_rect_area_closed_form() {
        assert!((disc_rect_area(-1.0, 1.0, -1.0, 1.0) - PI).abs() < 1e-15);
        assert!((disc_rect_area(0.0, 1.0, 0.0, 1.0) - PI / 4.0).abs() < 1e-15);
        assert!((disc_rect_area(-0.2, 0.3, 0.1, 0.4) - 0.5 * 0.3).abs() < 1e-15); // inside
        assert_eq!(disc_rect_area(0.9, 1.0, 0.9, 1.0), 0.0); // outside
        // against a fine midpoint count on a rim-crossing rectangle
        let (u0, u1, v0, v1) = (0.55, 0.8, 0.5, 0.72);
        let k = 2000;
        let mut inside = 0usize;
        for a in 0..k {
            for b in 0..k {
                let (u, v) = (u0 + (a as f64 + 0.5) * (u1 - u0) / k as f64, v0 + (b as f64 + 0.5) * (v1 - v0) / k as f64);
                inside += (u * u + v * v <= 1.0) as usize;
            }
        }
        let count = inside as f64 / (k * k) as f64 * (u1 - u0) * (v1 - v0);
        assert!((disc_rect_area(u0, u1, v0, v1) - count).abs() < 2e-6, "{} vs {count}", disc_rect_area(u0, u1, v0, v1));
    }

    #[test]
    fn mirror_ball_maps_radius_to_twice_the_arcsine() {
        let n = 101; // odd: the centre texel sits on the axis
        let (dirs, _) = texels(Layout::MirrorBall, n, n).unwrap();
        let centre = (n / 2) * n + n / 2;
        let axis = from_y_up([0.0, 0.0, -1.0]);
        for k in 0..3 {
            assert!((dirs[3 * centre + k] - axis[k]).abs() < 1e-15);
        }
        // the texel right of the centre, at u = 2·(k + ½)/n − 1: θ = 2 asin u, towards +x_n
        let col = n / 2 + 30;
        let u = -1.0 + 2.0 * (col as f64 + 0.5) / n as f64;
        let i = (n / 2) * n + col;
        let th = 2.0 * u.asin();
        let want = from_y_up([th.sin(), 0.0, -th.cos()]);
        for k in 0..3 {
            assert!((dirs[3 * i + k] - want[k]).abs() < 1e-15);
        }
    }

    #[test]
    fn cube_texel_solid_angle_closed_form() {
        // one whole face is 4π/6
        assert!((cube_texel_solid_angle(-1.0, 1.0, -1.0, 1.0) - 4.0 * PI / 6.0).abs() < 1e-15);
    }

    #[test]
    fn detect_by_aspect() {
        assert_eq!(Layout::detect(200, 100).unwrap(), Layout::LatLong);
        assert_eq!(Layout::detect(100, 100).unwrap(), Layout::Angular);
        assert_eq!(Layout::detect(300, 400).unwrap(), Layout::VerticalCross);
        assert_eq!(Layout::detect(400, 300).unwrap(), Layout::HorizontalCross);
        assert_eq!(Layout::detect(600, 100).unwrap(), Layout::HorizontalStrip);
        assert_eq!(Layout::detect(100, 600).unwrap(), Layout::VerticalStrip);
        for l in Layout::ALL {
            assert_eq!(Layout::from_name(l.name()), Some(l));
        }
        assert!(Layout::detect(123, 77).unwrap_err().to_string().contains("123 × 77"));
    }
}
