//! The switched quadrotor model of the paper (§II).
//!
//! State of one UAV, world frame: `x = [px, py, pz, phi, theta, psi]`.
//! Input, body frame: `u = [vu, vv, vw, wp, wq, wr]`.
//!
//! Kinematics (eq. 1): `p' = R_v(phi, theta, psi) v_B` and
//! `[phi, theta, psi]' = R_w(phi, theta) w_B`, where `R_v` is the ZYX
//! body-to-world rotation and `R_w` the Euler-rate matrix.
//!
//! The input is switched among m = 13 modes (eq. 3), `sigma` in 1..=13:
//!
//! | sigma | input |
//! |---|---|
//! | 1 | 0 |
//! | 2, 3, 4 | `+vbar e1, e2, e3` (forward, lateral, vertical) |
//! | 5, 6, 7 | `+wbar e4, e5, e6` (roll, pitch, yaw rate) |
//! | 8, 9, 10 | `-vbar e1, e2, e3` |
//! | 11, 12, 13 | `-wbar e4, e5, e6` |
//!
//! Discretised by forward Euler with sampling time `T` (eq. 8):
//! `x+ = x + T f(x, u(sigma))`. [`step`] is the one implementation of eq. 8
//! in the project: every solver, the simulator and the coordinator call it,
//! which is what makes their trajectories bit-identical.
//!
//! Angle bounds of the state constraint set (eq. 11): `|phi| <= phi_bar`,
//! `|theta| <= theta_bar`, `|psi| <= psi_bar` (project defaults pi/6, pi/6, pi;
//! see SPEC §1).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Number of motion modes (eq. 3).
pub const MODE_COUNT: usize = 13;

/// Full state of one UAV: position (m) then ZYX Euler angles (rad).
pub type State = [f64; 6];

/// One motion mode `sigma` of eq. 3, always in `1..=13`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub struct Mode(u8);

/// A mode index outside `1..=13`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidMode(pub u8);

impl std::fmt::Display for InvalidMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "mode index {} is outside 1..=13", self.0)
    }
}

impl std::error::Error for InvalidMode {}

impl TryFrom<u8> for Mode {
    type Error = InvalidMode;
    fn try_from(v: u8) -> Result<Self, InvalidMode> {
        Mode::new(v).ok_or(InvalidMode(v))
    }
}

impl From<Mode> for u8 {
    fn from(m: Mode) -> u8 {
        m.0
    }
}

/// What a mode does, in words: which body axis and which sign.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeKind {
    /// sigma = 1: hold still.
    Hold,
    /// Linear velocity `sign * vbar` along body axis `axis` (0 = u, 1 = v, 2 = w).
    Translate { axis: usize, positive: bool },
    /// Angular velocity `sign * wbar` about body axis `axis` (0 = p, 1 = q, 2 = r).
    Rotate { axis: usize, positive: bool },
}

impl Mode {
    /// The zero mode, sigma = 1.
    pub const HOLD: Mode = Mode(1);

    /// All 13 modes in index order.
    pub const ALL: [Mode; MODE_COUNT] = [
        Mode(1),
        Mode(2),
        Mode(3),
        Mode(4),
        Mode(5),
        Mode(6),
        Mode(7),
        Mode(8),
        Mode(9),
        Mode(10),
        Mode(11),
        Mode(12),
        Mode(13),
    ];

    /// `Some(mode)` when `index` is in `1..=13`.
    pub const fn new(index: u8) -> Option<Mode> {
        if index >= 1 && index as usize <= MODE_COUNT {
            Some(Mode(index))
        } else {
            None
        }
    }

    /// The paper's index sigma, 1..=13.
    pub const fn index(self) -> u8 {
        self.0
    }

    /// What the mode does (eq. 3).
    pub const fn kind(self) -> ModeKind {
        match self.0 {
            2..=4 => ModeKind::Translate {
                axis: (self.0 - 2) as usize,
                positive: true,
            },
            5..=7 => ModeKind::Rotate {
                axis: (self.0 - 5) as usize,
                positive: true,
            },
            8..=10 => ModeKind::Translate {
                axis: (self.0 - 8) as usize,
                positive: false,
            },
            11..=13 => ModeKind::Rotate {
                axis: (self.0 - 11) as usize,
                positive: false,
            },
            _ => ModeKind::Hold,
        }
    }

    /// True when the mode leaves the position unchanged over one step
    /// (hold or any rotation).
    pub const fn keeps_position(self) -> bool {
        !matches!(self.kind(), ModeKind::Translate { .. })
    }

    /// True when the mode leaves the attitude unchanged over one step.
    pub const fn keeps_attitude(self) -> bool {
        !matches!(self.kind(), ModeKind::Rotate { .. })
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The parameters of eqs. 3 and 8 plus the angle bounds of eq. 11.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelParams {
    /// Sampling time T (s).
    pub dt: f64,
    /// Linear speed of a translation mode, vbar (m/s).
    pub vbar: f64,
    /// Angular speed of a rotation mode, wbar (rad/s).
    pub wbar: f64,
    /// Bound on |phi| (rad).
    pub phi_max: f64,
    /// Bound on |theta| (rad).
    pub theta_max: f64,
    /// Bound on |psi| (rad).
    pub psi_max: f64,
}

impl Default for ModelParams {
    /// The paper's Table I with the project's angle bounds.
    fn default() -> Self {
        ModelParams {
            dt: 0.01,
            vbar: 0.1,
            wbar: 0.2,
            phi_max: std::f64::consts::FRAC_PI_6,
            theta_max: std::f64::consts::FRAC_PI_6,
            psi_max: std::f64::consts::PI,
        }
    }
}

/// The input vector u(sigma) of eq. 3.
pub fn input(mode: Mode, params: &ModelParams) -> [f64; 6] {
    let mut u = [0.0; 6];
    match mode.kind() {
        ModeKind::Hold => {}
        ModeKind::Translate { axis, positive } => {
            u[axis] = if positive { params.vbar } else { -params.vbar }
        }
        ModeKind::Rotate { axis, positive } => {
            u[3 + axis] = if positive { params.wbar } else { -params.wbar }
        }
    }
    u
}

/// `R_v(phi, theta, psi)`: ZYX body-to-world rotation (eq. 1a).
pub fn rot_v(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (ss, cs) = psi.sin_cos();
    Matrix3::new(
        ct * cs,
        sf * st * cs - cf * ss,
        cf * st * cs + sf * ss,
        ct * ss,
        sf * st * ss + cf * cs,
        cf * st * ss - sf * cs,
        -st,
        sf * ct,
        cf * ct,
    )
}

/// `R_w(phi, theta)`: body rates to Euler-angle rates (eq. 1b).
/// Singular at `|theta| = pi/2`, which the angle bounds keep away.
pub fn rot_w(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let tt = st / ct;
    Matrix3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf / ct, cf / ct)
}

/// `f(x, u)` of eq. 2.
pub fn vector_field(x: &State, u: &[f64; 6]) -> [f64; 6] {
    let v = rot_v(x[3], x[4], x[5]) * Vector3::new(u[0], u[1], u[2]);
    let w = rot_w(x[3], x[4]) * Vector3::new(u[3], u[4], u[5]);
    [v[0], v[1], v[2], w[0], w[1], w[2]]
}

/// One forward-Euler step of eq. 8 under `mode`.
///
/// Implemented per mode kind so that a solver enumerating thousands of
/// sequences pays for one column of `R_v` or `R_w`, not for both matrices;
/// [`step_reference`] is the literal `x + T f(x, u)` and the tests hold the
/// two bit-identical.
#[inline]
pub fn step(x: &State, mode: Mode, params: &ModelParams) -> State {
    let mut out = *x;
    match mode.kind() {
        ModeKind::Hold => {}
        ModeKind::Translate { axis, positive } => {
            let s = if positive { params.vbar } else { -params.vbar };
            let col = rot_v_column(x[3], x[4], x[5], axis);
            for r in 0..3 {
                out[r] = x[r] + params.dt * (col[r] * s);
            }
        }
        ModeKind::Rotate { axis, positive } => {
            let s = if positive { params.wbar } else { -params.wbar };
            let col = rot_w_column(x[3], x[4], axis);
            for r in 0..3 {
                out[3 + r] = x[3 + r] + params.dt * (col[r] * s);
            }
        }
    }
    out
}

/// The literal eq. 8, `x + T f(x, u(sigma))`, with both full matrices.
pub fn step_reference(x: &State, mode: Mode, params: &ModelParams) -> State {
    let f = vector_field(x, &input(mode, params));
    let mut out = *x;
    for r in 0..6 {
        out[r] = x[r] + params.dt * f[r];
    }
    out
}

/// `R_v` and `R_w` evaluated once at one attitude, so that a search that
/// expands many modes from the same state pays for the trigonometry once.
/// [`Kinematics::step`] is bit-identical to [`step`].
#[derive(Clone, Copy, Debug)]
pub struct Kinematics {
    rv: Matrix3<f64>,
    rw: Matrix3<f64>,
}

impl Kinematics {
    /// The rotation matrices at the attitude of `x`.
    pub fn at(x: &State) -> Kinematics {
        Kinematics {
            rv: rot_v(x[3], x[4], x[5]),
            rw: rot_w(x[3], x[4]),
        }
    }

    /// Column `axis` of `R_v`: the world direction of body axis `axis`.
    #[inline]
    pub fn rv_column(&self, axis: usize) -> [f64; 3] {
        [self.rv[(0, axis)], self.rv[(1, axis)], self.rv[(2, axis)]]
    }

    /// One Euler step from `x` (which must be the state this was built at).
    #[inline]
    pub fn step(&self, x: &State, mode: Mode, params: &ModelParams) -> State {
        let mut out = *x;
        match mode.kind() {
            ModeKind::Hold => {}
            ModeKind::Translate { axis, positive } => {
                let s = if positive { params.vbar } else { -params.vbar };
                for r in 0..3 {
                    out[r] = x[r] + params.dt * (self.rv[(r, axis)] * s);
                }
            }
            ModeKind::Rotate { axis, positive } => {
                let s = if positive { params.wbar } else { -params.wbar };
                for r in 0..3 {
                    out[3 + r] = x[3 + r] + params.dt * (self.rw[(r, axis)] * s);
                }
            }
        }
        out
    }
}

fn rot_v_column(phi: f64, theta: f64, psi: f64, axis: usize) -> [f64; 3] {
    let m = rot_v(phi, theta, psi);
    [m[(0, axis)], m[(1, axis)], m[(2, axis)]]
}

fn rot_w_column(phi: f64, theta: f64, axis: usize) -> [f64; 3] {
    let m = rot_w(phi, theta);
    [m[(0, axis)], m[(1, axis)], m[(2, axis)]]
}

/// True when the attitude satisfies the angle bounds of eq. 11.
#[inline]
pub fn within_angle_bounds(x: &State, params: &ModelParams) -> bool {
    x[3].abs() <= params.phi_max && x[4].abs() <= params.theta_max && x[5].abs() <= params.psi_max
}

/// Position part of a state.
#[inline]
pub fn position(x: &State) -> [f64; 3] {
    [x[0], x[1], x[2]]
}

/// Euclidean distance between the positions of two states.
#[inline]
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    distance_squared(a, b).sqrt()
}

/// The square of [`distance`], the very sum it takes the root of (so a
/// comparison on it can stand in for one on the distance where the root's
/// rounding cannot matter).
#[inline]
pub fn distance_squared(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    #[test]
    fn rot_v_is_a_rotation_on_random_angles() {
        let mut s = 7;
        for _ in 0..1000 {
            let phi = (lcg(&mut s) - 0.5) * 2.0 * std::f64::consts::PI;
            let theta = (lcg(&mut s) - 0.5) * std::f64::consts::PI;
            let psi = (lcg(&mut s) - 0.5) * 2.0 * std::f64::consts::PI;
            let r = rot_v(phi, theta, psi);
            let rtr = r.transpose() * r;
            let err = (rtr - Matrix3::identity()).abs().max();
            assert!(err < 1e-12, "R^T R differs from I by {err}");
            let det = r.determinant();
            assert!((det - 1.0).abs() < 1e-12, "det = {det}");
        }
    }

    #[test]
    fn rot_v_is_zyx_composition() {
        let (phi, theta, psi) = (0.3_f64, -0.2_f64, 1.1_f64);
        let rx = Matrix3::new(
            1.0,
            0.0,
            0.0,
            0.0,
            phi.cos(),
            -phi.sin(),
            0.0,
            phi.sin(),
            phi.cos(),
        );
        let ry = Matrix3::new(
            theta.cos(),
            0.0,
            theta.sin(),
            0.0,
            1.0,
            0.0,
            -theta.sin(),
            0.0,
            theta.cos(),
        );
        let rz = Matrix3::new(
            psi.cos(),
            -psi.sin(),
            0.0,
            psi.sin(),
            psi.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let err = (rz * ry * rx - rot_v(phi, theta, psi)).abs().max();
        assert!(err < 1e-15, "{err}");
    }

    #[test]
    fn rot_w_matches_hand_computed_values() {
        // phi = pi/6, theta = pi/4: s(phi) = 1/2, c(phi) = sqrt3/2, tan(theta) = 1, c(theta) = 1/sqrt2.
        let r = rot_w(std::f64::consts::FRAC_PI_6, std::f64::consts::FRAC_PI_4);
        let s3 = 3f64.sqrt();
        let s2 = 2f64.sqrt();
        let want = Matrix3::new(
            1.0,
            0.5,
            s3 / 2.0,
            0.0,
            s3 / 2.0,
            -0.5,
            0.0,
            0.5 * s2,
            s3 / 2.0 * s2,
        );
        let err = (r - want).abs().max();
        assert!(err < 1e-12, "{err}");
        assert_eq!(rot_w(0.0, 0.0), Matrix3::identity());
    }

    #[test]
    fn euler_step_matches_hand_computed_values() {
        let p = ModelParams::default();
        // Level attitude, yaw 90 degrees: forward (+u) moves along +y world.
        let x = [1.0, 2.0, 3.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2];
        let y = step(&x, Mode::new(2).unwrap(), &p);
        assert!((y[0] - 1.0).abs() < 1e-15);
        assert!((y[1] - (2.0 + 0.01 * 0.1)).abs() < 1e-15);
        assert_eq!(y[2], 3.0);
        // -w (mode 10) moves down along world z when level.
        let y = step(&x, Mode::new(10).unwrap(), &p);
        assert!((y[2] - (3.0 - 0.001)).abs() < 1e-15);
        // +r (mode 7) increases psi by T*wbar when level.
        let y = step(&x, Mode::new(7).unwrap(), &p);
        assert!((y[5] - (std::f64::consts::FRAC_PI_2 + 0.002)).abs() < 1e-15);
        assert_eq!(&y[..3], &x[..3]);
        // Hold changes nothing.
        assert_eq!(step(&x, Mode::HOLD, &p), x);
    }

    #[test]
    fn fast_step_is_bit_identical_to_reference_step() {
        let p = ModelParams::default();
        let mut s = 11;
        for _ in 0..2000 {
            let x = [
                lcg(&mut s) * 6.0 - 3.0,
                lcg(&mut s) * 6.0 - 3.0,
                lcg(&mut s) * 6.0 - 3.0,
                (lcg(&mut s) - 0.5) * 1.0,
                (lcg(&mut s) - 0.5) * 1.0,
                (lcg(&mut s) - 0.5) * 6.0,
            ];
            let k = Kinematics::at(&x);
            for m in Mode::ALL {
                let a = step(&x, m, &p);
                let c = k.step(&x, m, &p);
                assert_eq!(a.map(f64::to_bits), c.map(f64::to_bits));
                let b = step_reference(&x, m, &p);
                for r in 0..6 {
                    assert_eq!(
                        a[r].to_bits(),
                        b[r].to_bits(),
                        "mode {m} component {r}: {a:?} vs {b:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn modes_follow_eq3() {
        let p = ModelParams::default();
        assert_eq!(input(Mode::HOLD, &p), [0.0; 6]);
        for k in 0..3 {
            let mut e = [0.0; 6];
            e[k] = 0.1;
            assert_eq!(input(Mode::new(2 + k as u8).unwrap(), &p), e);
            e[k] = -0.1;
            assert_eq!(input(Mode::new(8 + k as u8).unwrap(), &p), e);
            let mut w = [0.0; 6];
            w[3 + k] = 0.2;
            assert_eq!(input(Mode::new(5 + k as u8).unwrap(), &p), w);
            w[3 + k] = -0.2;
            assert_eq!(input(Mode::new(11 + k as u8).unwrap(), &p), w);
        }
        assert!(Mode::new(0).is_none());
        assert!(Mode::new(14).is_none());
    }
}
