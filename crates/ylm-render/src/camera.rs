//! A pinhole camera: one primary ray per (sub)pixel.
//!
//! Image coordinates: pixel $(x, y)$ with $x$ to the right and $y$ **down** (row 0 is the
//! top row, as images are stored), sample point $(x + s_x, y + s_y)$ with $s \in [0, 1)^2$.
//! The ray through it is $\mathbf e + t\,\mathbf d$ with
//! $\mathbf d = \mathbf f + (2\frac{x+s_x}{W} - 1)\,a\tan\frac{\phi}{2}\,\mathbf r
//!  - (2\frac{y+s_y}{H} - 1)\tan\frac{\phi}{2}\,\mathbf u$, unit length, where
//! $\mathbf f, \mathbf r, \mathbf u$ are the camera's forward, right and up unit vectors,
//! $\phi$ the vertical field of view and $a = W/H$.

use crate::error::RenderError;

/// A pinhole camera in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: [f64; 3],
    /// Unit view direction.
    pub forward: [f64; 3],
    /// Unit right vector (forward × world up, normalised).
    pub right: [f64; 3],
    /// Unit up vector of the image (right × forward).
    pub up: [f64; 3],
    /// Vertical field of view in degrees.
    pub fov_y_deg: f64,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

impl Camera {
    /// A camera at `eye` looking at `target`, with `world_up` (need not be unit) giving the
    /// image's up direction.
    ///
    /// # Errors
    /// [`RenderError::InvalidArgument`] for non-finite input, `eye == target`, `world_up`
    /// parallel to the view direction, or a field of view outside (0°, 180°).
    pub fn look_at(eye: [f64; 3], target: [f64; 3], world_up: [f64; 3], fov_y_deg: f64) -> Result<Camera, RenderError> {
        let bad = |message: String| RenderError::InvalidArgument { name: "camera", message };
        if !(eye.iter().chain(&target).chain(&world_up).all(|c| c.is_finite())) {
            return Err(bad(format!("eye {eye:?}, target {target:?}, up {world_up:?}; expected finite coordinates")));
        }
        if !(fov_y_deg > 0.0 && fov_y_deg < 180.0) {
            return Err(bad(format!("field of view {fov_y_deg}°; expected a value in (0, 180)")));
        }
        let f = sub(target, eye);
        let lf = norm(f);
        if lf == 0.0 {
            return Err(bad("eye and target coincide; expected distinct points".into()));
        }
        let forward = f.map(|c| c / lf);
        let r = cross(forward, world_up);
        let lr = norm(r);
        if lr <= 1e-12 * norm(world_up) || lr == 0.0 {
            return Err(bad(format!("up {world_up:?} is parallel to the view direction {forward:?}; expected another up")));
        }
        let right = r.map(|c| c / lr);
        let up = cross(right, forward);
        Ok(Camera { eye, forward, right, up, fov_y_deg })
    }

    /// A camera looking at the centre of a bounding box `(min, max)` from far enough that
    /// the box's bounding sphere fits the vertical field of view. The eye lies in the
    /// direction (`azimuth_deg`, `elevation_deg`) from the centre: azimuth about `world_up`,
    /// counter-clockwise seen from above, from the first horizontal axis (+x when up is +z
    /// or +y); elevation above the horizon.
    ///
    /// # Errors
    /// As [`Camera::look_at`]; also an empty or non-finite box or `|elevation| ≥ 90°`.
    pub fn orbit(
        bounds: ([f64; 3], [f64; 3]),
        world_up: [f64; 3],
        azimuth_deg: f64,
        elevation_deg: f64,
        fov_y_deg: f64,
    ) -> Result<Camera, RenderError> {
        let (lo, hi) = bounds;
        if !(elevation_deg.abs() < 90.0) {
            return Err(RenderError::InvalidArgument {
                name: "camera",
                message: format!("elevation {elevation_deg}°; expected a value in (-90, 90)"),
            });
        }
        let center = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let radius = 0.5 * norm(sub(hi, lo));
        if !(radius.is_finite() && radius > 0.0) {
            return Err(RenderError::InvalidArgument { name: "camera", message: format!("bounds {bounds:?}; expected a non-empty finite box") });
        }
        let lu = norm(world_up);
        let w = world_up.map(|c| c / lu);
        let a = if w[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        // horizontal frame (h1, h2) with h1 × h2 = w
        let h2 = {
            let c = cross(w, a);
            let l = norm(c);
            c.map(|x| x / l)
        };
        let h1 = cross(h2, w);
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let dir = [0, 1, 2].map(|k| el.cos() * (az.cos() * h1[k] + az.sin() * h2[k]) + el.sin() * w[k]);
        // fit the bounding sphere in the narrower of the two fields of view (square at worst)
        let distance = 1.05 * radius / (0.5 * fov_y_deg.to_radians()).sin();
        let eye = [0, 1, 2].map(|k| center[k] + distance * dir[k]);
        Camera::look_at(eye, center, world_up, fov_y_deg)
    }

    /// The unit direction of the ray through image point `(px, py)` (pixel units, y down)
    /// of a `width × height` image.
    #[inline]
    pub fn direction(&self, px: f64, py: f64, width: usize, height: usize) -> [f64; 3] {
        let t = (0.5 * self.fov_y_deg.to_radians()).tan();
        let a = width as f64 / height as f64;
        let sx = (2.0 * px / width as f64 - 1.0) * a * t;
        let sy = (1.0 - 2.0 * py / height as f64) * t;
        let d = [0, 1, 2].map(|k| self.forward[k] + sx * self.right[k] + sy * self.up[k]);
        let l = norm(d);
        d.map(|c| c / l)
    }
}
