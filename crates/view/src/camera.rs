//! The perspective camera of the replay page and the animation (the page's
//! script implements the same formulas, `src/page/replay.js`).
//!
//! An orbit camera looks at `target` from azimuth a and elevation e at
//! distance d: `eye = target + d (cos e cos a, cos e sin a, sin e)`, z up.
//! With the forward axis `f = (target - eye) / d`, right `r = f × z / |f × z|`
//! and up `u = r × f`, a point p has camera coordinates
//! `(x, y, z) = ((p - eye)·r, (p - eye)·u, (p - eye)·f)` and lands on the
//! screen (w × h pixels, vertical field of view φ) at
//! `(w/2 + F x / z, h/2 - F y / z)`, `F = (min(w, h) / 2) / tan(φ / 2)`.
//! A sphere of radius ρ at depth z is drawn as a disc of radius `F ρ / z`
//! (exact for its centre's projection to first order in ρ / z), and discs are
//! painted far to near (painter's algorithm), which is exact for spheres that
//! do not intersect — and the swarm's never come closer than dlow.
//! [`Camera::fit`] places the eye so that a sphere of radius R around the
//! target fills the shorter side: `d = R / sin(φ / 2)`.

/// An orbit camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Point looked at, m.
    pub target: [f64; 3],
    /// Azimuth a, rad (0: looking from +x).
    pub azimuth: f64,
    /// Elevation e, rad (clamped to ±89°).
    pub elevation: f64,
    /// Distance d from the target, m.
    pub distance: f64,
    /// Vertical field of view φ, rad.
    pub fov: f64,
}

/// A point on the screen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projected {
    /// Pixel column.
    pub x: f64,
    /// Pixel row (down).
    pub y: f64,
    /// Depth z along the view axis, m.
    pub depth: f64,
    /// Pixels per metre at that depth, `F / z`.
    pub px_per_m: f64,
}

/// Default field of view of the page and the animation: 40°.
pub const FOV: f64 = 40.0 * std::f64::consts::PI / 180.0;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Camera {
    /// The camera that shows the sphere `(center, radius)` whole from
    /// azimuth `az` and elevation `el`.
    pub fn fit(center: [f64; 3], radius: f64, az: f64, el: f64) -> Camera {
        Camera {
            target: center,
            azimuth: az,
            elevation: el,
            distance: radius.max(1e-6) / (FOV / 2.0).sin(),
            fov: FOV,
        }
    }

    /// Eye position and the (right, up, forward) basis.
    fn basis(&self) -> ([f64; 3], [f64; 3], [f64; 3], [f64; 3]) {
        let lim = 89f64.to_radians();
        let e = self.elevation.clamp(-lim, lim);
        let (sa, ca) = self.azimuth.sin_cos();
        let (se, ce) = e.sin_cos();
        let back = [ce * ca, ce * sa, se];
        let eye = std::array::from_fn(|k| self.target[k] + self.distance * back[k]);
        let f = [-back[0], -back[1], -back[2]];
        // r = f × z, normalised: (f_y, -f_x, 0) / |.|
        let rl = (f[0] * f[0] + f[1] * f[1]).sqrt();
        let r = [f[1] / rl, -f[0] / rl, 0.0];
        let u = [
            r[1] * f[2] - r[2] * f[1],
            r[2] * f[0] - r[0] * f[2],
            r[0] * f[1] - r[1] * f[0],
        ];
        (eye, r, u, f)
    }

    /// Project p onto a `w × h` screen; `None` if it is behind (or within
    /// 1% of the distance in front of) the eye.
    pub fn project(&self, p: [f64; 3], w: f64, h: f64) -> Option<Projected> {
        let (eye, r, u, f) = self.basis();
        let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
        let z = dot(d, f);
        if z <= 0.01 * self.distance {
            return None;
        }
        let focal = (w.min(h) / 2.0) / (self.fov / 2.0).tan();
        Some(Projected {
            x: w / 2.0 + focal * dot(d, r) / z,
            y: h / 2.0 - focal * dot(d, u) / z,
            depth: z,
            px_per_m: focal / z,
        })
    }
}

/// Agent i's colour (sRGB): hue `137.508° i` (the golden angle, so
/// neighbouring indices differ most), saturation 0.62, lightness 0.50.
pub fn agent_color(i: usize) -> [u8; 3] {
    let h = (i as f64 * 137.508).rem_euclid(360.0);
    hsl_to_rgb(h, 0.62, 0.50)
}

/// HSL (degrees, 0..1, 0..1) to sRGB bytes (CSS Color 4's formula).
pub fn hsl_to_rgb(h: f64, s: f64, l: f64) -> [u8; 3] {
    let f = |n: f64| {
        let k = (n + h / 30.0).rem_euclid(12.0);
        let a = s * l.min(1.0 - l);
        let v = l - a * (k - 3.0).min(9.0 - k).clamp(-1.0, 1.0);
        (v * 255.0).round().clamp(0.0, 255.0) as u8
    };
    [f(0.0), f(8.0), f(4.0)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_the_centre_and_fit_fills_the_view() {
        let c = Camera::fit([1.0, -2.0, 0.5], 3.0, 0.7, 0.4);
        let p = c.project(c.target, 800.0, 600.0).unwrap();
        assert!((p.x - 400.0).abs() < 1e-9 && (p.y - 300.0).abs() < 1e-9);
        // A sphere of radius R at the target seen from d = R / sin(fov/2):
        // its silhouette's half-angle is fov / 2, i.e. the half height.
        let ang = (3.0 / c.distance).asin();
        assert!((ang - FOV / 2.0).abs() < 1e-12);
        // z up: a point above the target is drawn higher (smaller row).
        let up = c.project([1.0, -2.0, 1.5], 800.0, 600.0).unwrap();
        assert!(up.y < 300.0 && (up.x - 400.0).abs() < 1e-9);
        // Behind the eye: not drawn.
        let (eye, ..) = c.basis();
        let behind = std::array::from_fn(|k| 2.0 * eye[k] - c.target[k]);
        assert!(c.project(behind, 800.0, 600.0).is_none());
    }

    #[test]
    fn disc_radius_is_the_projected_sphere_radius() {
        let c = Camera::fit([0.0; 3], 2.0, 0.0, 0.0);
        // Looking from +x along -x: a point at y = +rho appears to the left or
        // right by F rho / z.
        let a = c.project([0.0, 0.0, 0.0], 600.0, 600.0).unwrap();
        let b = c.project([0.0, 0.4, 0.0], 600.0, 600.0).unwrap();
        assert!(((b.x - a.x).abs() - 0.4 * a.px_per_m).abs() < 1e-9);
    }

    #[test]
    fn colors_follow_css_hsl() {
        assert_eq!(hsl_to_rgb(0.0, 1.0, 0.5), [255, 0, 0]);
        assert_eq!(hsl_to_rgb(120.0, 1.0, 0.5), [0, 255, 0]);
        assert_eq!(hsl_to_rgb(240.0, 1.0, 0.25), [0, 0, 128]);
        assert_eq!(agent_color(0), hsl_to_rgb(0.0, 0.62, 0.5));
        assert_ne!(agent_color(1), agent_color(0));
    }
}
