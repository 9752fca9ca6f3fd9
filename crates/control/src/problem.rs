//! The local problem of agent i (eqs. 15-17 with the far field of SPEC §3).
//!
//! Agent i at measured state `x_k` chooses a mode sequence
//! `s = (sigma_1 .. sigma_N)` from its policy's set. With
//! `x_t = f_d(x_{t-1}, sigma_t)` (eq. 8) and `p_t` the position of `x_t`:
//!
//! ```text
//! J_i(s) = sum_{t=1..N} S_t(p_t)
//! S_t(p) = sum_{j in C_i} V(|p - q_{j,t}|)  +  F(p)
//! F(p)   = w * sum_{j not in C_i} V(|p - p_j(k)|)        (far field, held still)
//! subject to |p_t - q_{j,t}| > dlow for j in C_i, and the angle bounds, t = 1..N
//! ```
//!
//! `q_{j,t}` is member j's predicted position at `k+t`: from its published plan
//! when j solved before i, otherwise from the lower-index assumption. Agents
//! outside the cluster cannot reach `dlow` within one horizon (the config
//! checks `r_cl - 2 N vbar T > dlow`), so the constraint needs only `C_i`.
//!
//! `F` is summed once per step as its value, gradient and Hessian at `p_k`
//! ([`FarFieldSummary`]): over the horizon `|p - p_k| <= N vbar T`, so the
//! quadratic model is exact to third order. Both solvers score a sequence
//! with the one function [`LocalProblem::stage_cost`], summed in step order.

use serde::{Deserialize, Serialize};
use swarm_clf::{PairCost, SolveStatus};
use swarm_config::{FarFieldNorm, Policy};
use swarm_model::{distance, Mode, ModelParams, State};

/// A cluster member's predicted positions `q_{j,1} .. q_{j,N}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NeighbourTrack {
    /// The member's agent index.
    pub agent: usize,
    /// Where the member is at `k+1 .. k+N`.
    pub positions: Vec<[f64; 3]>,
}

/// How agent i's far-field weight `w_i` is chosen (config keys
/// `far_field_norm`, `far_field_gain`, `far_field_weight`).
///
/// With `F_i` the far set (agents outside `C_i`) and `d_ij = |p_i(k) - p_j(k)|`
/// measured at step k:
///
/// ```text
/// Fixed(w)                      w_i = w
/// Normalised(count, c)          w_i = c / |F_i|
/// Normalised(first-moment, c)   w_i = c dbar   / sum_{j in F_i} d_ij
/// Normalised(second-moment, c)  w_i = c dbar^2 / sum_{j in F_i} d_ij^2
/// Normalised(spread, c)         w_i = c dbar^2 / sum_{j in F_i} |p_j - pbar_i|^2
/// Normalised(radial, c)         w_i = c dbar^2 rho_i^4 / sum_{j in F_i} |p_j - pbar_i|^2
/// Normalised(saturated, c)      w_i = c dbar^2 (kappa(|F_i|) + min(rho_i^2, 2.5)^2) / sum_{j in F_i} |p_j - pbar_i|^2
/// Normalised(shell, c)          w_i = c dbar^2 min(rho_i^2, 2.5)^2 sigma_i / sum_{j in F_i} |p_j - pbar_i|^2
/// Normalised(shell-floor, c)    w_i = c dbar^2 min(rho_i^2, 2.5)^2 sigma_i / max(sum_{j in F_i} |p_j - pbar_i|^2, |F_i| dbar^2)
/// ```
///
/// with `rho_i^2 = |F_i| |p_i - pbar_i|^2 / sum_{j in F_i} |p_j - pbar_i|^2`
/// (agent i's distance from the far centroid over their rms radius) and
/// `sigma_i` the shell factor of agent i's distance from the swarm's
/// barycentre ([`crate::shell`]; [`FarWeight::shell_factor`]), under
/// `shell-floor` the easing `(r_i / r_med)^3` for an agent inside the
/// median radius whose far set is tighter than a contact.
///
/// (`pbar_i` the far agents' centroid; with `r_j = p_j - p_i`,
/// `sum |p_j - pbar_i|^2 = sum |r_j|^2 - |sum r_j|^2 / |F_i|`.)
///
/// `w_i` is a constant of agent i's problem at step k (computed from the
/// same measured positions as the summary, in the same pass), so the
/// summary stays exact to the same order and both solvers see one number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FarWeight {
    /// A fixed weight (`far_field_norm = none`).
    Fixed(f64),
    /// A rule with its constant c.
    Normalised {
        /// The rule (never [`FarFieldNorm::None`], which is [`FarWeight::Fixed`]).
        norm: FarFieldNorm,
        /// The constant c > 0.
        gain: f64,
    },
}

impl From<f64> for FarWeight {
    fn from(w: f64) -> FarWeight {
        FarWeight::Fixed(w)
    }
}

/// What the normalised rules need of the far set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FarMoments {
    /// `|F_i|`.
    pub count: usize,
    /// `sum_j d_ij`.
    pub sum_d: f64,
    /// `sum_j d_ij^2`.
    pub sum_d2: f64,
    /// `sum_j (p_j - p_i)`.
    pub sum_r: [f64; 3],
}

impl FarMoments {
    /// Add far agent j at offset `r = p_j - p_i`, distance `d = |r|`.
    #[inline]
    pub fn add(&mut self, r: [f64; 3], d: f64) {
        self.count += 1;
        self.sum_d += d;
        self.sum_d2 += d * d;
        for (s, v) in self.sum_r.iter_mut().zip(r) {
            *s += v;
        }
    }

    /// `rho_i^2 = |F_i| |p_i - pbar|^2 / scatter`: agent i's squared
    /// distance from the far agents' centroid in units of their rms radius.
    pub fn depth_squared(&self, scatter: f64) -> f64 {
        let k = self.count as f64;
        let r = self.sum_r;
        // p_i - pbar = -(sum_j r_j) / |F|
        let off2 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / (k * k);
        k * off2 / scatter
    }

    /// `|F_i| dbar^2`: the scatter of a far set whose agents sit one
    /// contact from their centroid (rms).
    pub fn contact_scatter(&self, dbar: f64) -> f64 {
        self.count as f64 * dbar * dbar
    }

    /// True when the far agents' scatter about their centroid is below
    /// [`Self::contact_scatter`]: a swarm too small to have an interior
    /// (`far_field_norm = shell-floor`).
    pub fn tighter_than_contact(&self, dbar: f64) -> bool {
        self.count > 0 && self.scatter() < self.contact_scatter(dbar)
    }

    /// `sum_j |p_j - pbar|^2`, the far agents' scatter about their centroid.
    pub fn scatter(&self) -> f64 {
        let s = self.sum_r;
        let c = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) / self.count.max(1) as f64;
        (self.sum_d2 - c).max(0.0)
    }
}

/// `kappa` of `far_field_norm = radial-core`: the stiffness of its uniform
/// core trap relative to the radial rule's trap at one rms radius (where
/// `rho = 1`). Chosen by a sweep (`docs/decisions.md`, "Far field").
pub const RADIAL_CORE_KAPPA: f64 = 1.0;
/// `far_field_norm = radial-depth`: kappa's slope per unit of
/// `cbrt(|F_i| / DEPTH_KAPPA_FAR0) - 1` (`docs/decisions.md`, "Far field").
pub const DEPTH_KAPPA_SLOPE: f64 = 1.3;
/// `far_field_norm = radial-depth`: the far-agent count below which kappa
/// is 0 (a packed swarm of ~20 has ~12 far agents per agent).
pub const DEPTH_KAPPA_FAR0: f64 = 16.0;

/// `far_field_norm = saturated`: the value at which `rho_i^2` saturates,
/// 1.5 times a uniform ball's surface value (5/3). Chosen by a sweep
/// (`docs/decisions.md`, "Far field: a saturating pull").
pub const RHO2_CAP: f64 = 2.5;

/// kappa of `far_field_norm = radial-depth` for `far` far agents.
pub fn depth_kappa(far: usize) -> f64 {
    DEPTH_KAPPA_SLOPE * ((far as f64 / DEPTH_KAPPA_FAR0).cbrt() - 1.0).max(0.0)
}

impl FarWeight {
    /// The weight of a configuration's far field.
    pub fn of(norm: FarFieldNorm, weight: f64, gain: f64) -> FarWeight {
        match norm {
            FarFieldNorm::None => FarWeight::Fixed(weight),
            norm => FarWeight::Normalised { norm, gain },
        }
    }

    /// The factor agent i's far-set weight ([`Self::weight`]) is multiplied
    /// by, for its excess `u_i` over the swarm's median radius
    /// ([`crate::shell`]): [`crate::shell_factor`] under `shell`, 1 under
    /// every other rule.
    ///
    /// `ratio` is agent i's `|p_i - b| / r_med` ([`crate::shell::ratio_of`])
    /// and `m` its far set: under `shell-floor`, an agent inside the median
    /// radius whose far set is tighter than a contact
    /// ([`FarMoments::tighter_than_contact`]) is eased by
    /// [`crate::shell::ease_factor`].
    pub fn shell_factor(self, ratio: f64, m: &FarMoments, dbar: f64) -> f64 {
        match self {
            FarWeight::Normalised {
                norm: FarFieldNorm::Shell,
                ..
            } => crate::shell_factor(crate::shell::excess_of_ratio(ratio)),
            FarWeight::Normalised {
                norm: FarFieldNorm::ShellFloor,
                ..
            } => {
                if ratio < 1.0 && m.tighter_than_contact(dbar) {
                    crate::shell::ease_factor(ratio)
                } else {
                    crate::shell_factor(crate::shell::excess_of_ratio(ratio))
                }
            }
            _ => 1.0,
        }
    }

    /// True when the weight needs the swarm's radii ([`Self::shell_factor`]).
    pub fn uses_shell(self) -> bool {
        matches!(
            self,
            FarWeight::Normalised {
                norm: FarFieldNorm::Shell | FarFieldNorm::ShellFloor,
                ..
            }
        )
    }

    /// `w_i` for a far set with these moments (any value when it is empty:
    /// an empty far field contributes nothing), before the shell factor.
    pub fn weight(self, m: &FarMoments, dbar: f64) -> f64 {
        match self {
            FarWeight::Fixed(w) => w,
            FarWeight::Normalised { gain, .. } if m.count == 0 => gain,
            FarWeight::Normalised { norm, gain } => match norm {
                FarFieldNorm::None => gain,
                FarFieldNorm::Count => gain / m.count as f64,
                FarFieldNorm::FirstMoment => gain * dbar / m.sum_d,
                FarFieldNorm::SecondMoment => gain * dbar * dbar / m.sum_d2,
                FarFieldNorm::Spread
                | FarFieldNorm::Radial
                | FarFieldNorm::RadialCore
                | FarFieldNorm::RadialDepth
                | FarFieldNorm::Saturated
                | FarFieldNorm::Shell
                | FarFieldNorm::ShellFloor => {
                    let s = m.scatter();
                    if s <= 0.0 {
                        // One far agent has no scatter (and no centroid to
                        // be away from): fall back to its distance.
                        return gain * dbar * dbar / m.sum_d2;
                    }
                    let depth = match norm {
                        FarFieldNorm::Radial => m.depth_squared(s).powi(2),
                        FarFieldNorm::RadialCore => RADIAL_CORE_KAPPA + m.depth_squared(s).powi(2),
                        FarFieldNorm::RadialDepth => {
                            depth_kappa(m.count) + m.depth_squared(s).powi(2)
                        }
                        FarFieldNorm::Saturated => {
                            depth_kappa(m.count) + m.depth_squared(s).min(RHO2_CAP).powi(2)
                        }
                        FarFieldNorm::Shell | FarFieldNorm::ShellFloor => {
                            m.depth_squared(s).min(RHO2_CAP).powi(2)
                        }
                        _ => 1.0,
                    };
                    let scatter = match norm {
                        FarFieldNorm::ShellFloor => s.max(m.contact_scatter(dbar)),
                        _ => s,
                    };
                    gain * dbar * dbar * depth / scatter
                }
            },
        }
    }
}

/// Second-order summary of the far-field term around the agent's position.
///
/// `F(p_k + d) ~= w (value + gradient . d + d' H d / 2)`, the sums over the far
/// agents of `V = (|p - p_j| - dbar)^2 / 2` and its derivatives (gamma = 1,
/// since far agents are farther than `r_cl > dbar`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FarFieldSummary {
    /// The expansion point `p_k`.
    pub centre: [f64; 3],
    /// Number of far agents summed.
    pub count: usize,
    /// The weight `w_i` ([`FarWeight`]), applied in [`Self::eval`].
    pub weight: f64,
    /// Sum of the far pair costs at `p_k`.
    pub value: f64,
    /// Their gradient at `p_k`.
    pub gradient: [f64; 3],
    /// Their Hessian at `p_k`: `[xx, xy, xz, yy, yz, zz]`.
    pub hessian: [f64; 6],
    /// True when every far agent is farther than dbar (the Hessian is then
    /// positive semi-definite).
    pub convex: bool,
}

impl FarFieldSummary {
    /// No far field (the literal eq. 15, or an empty far set).
    pub fn empty(centre: [f64; 3]) -> FarFieldSummary {
        FarFieldSummary {
            centre,
            count: 0,
            weight: 1.0,
            value: 0.0,
            gradient: [0.0; 3],
            hessian: [0.0; 6],
            convex: true,
        }
    }

    /// Sum the far agents at `points` around `centre`, weighted by `weight`.
    pub fn from_points<'a>(
        centre: [f64; 3],
        points: impl IntoIterator<Item = &'a [f64; 3]>,
        dbar: f64,
        weight: impl Into<FarWeight>,
    ) -> FarFieldSummary {
        Self::from_point_values(centre, points.into_iter().copied(), dbar, weight)
    }

    /// [`Self::from_points`] over positions by value (summed in the same order).
    pub fn from_point_values(
        centre: [f64; 3],
        points: impl IntoIterator<Item = [f64; 3]>,
        dbar: f64,
        weight: impl Into<FarWeight>,
    ) -> FarFieldSummary {
        Self::with_moments(centre, points, dbar, weight).0
    }

    /// [`Self::from_point_values`] and the far set's [`FarMoments`] (what
    /// the shell factor of `shell-floor` asks of it).
    pub fn with_moments(
        centre: [f64; 3],
        points: impl IntoIterator<Item = [f64; 3]>,
        dbar: f64,
        weight: impl Into<FarWeight>,
    ) -> (FarFieldSummary, FarMoments) {
        let mut f = FarFieldSummary::empty(centre);
        let mut moments = FarMoments::default();
        for q in points {
            if let Some((r, d)) = f.add_pair(q, dbar, 1.0) {
                moments.add([-r[0], -r[1], -r[2]], d);
            }
        }
        moments.count = f.count;
        f.weight = weight.into().weight(&moments, dbar);
        (f, moments)
    }

    /// The far pairs of `points`, each `(position, pair weight)`, summed
    /// with their own weights (`far_field_pairs = symmetric`): the sums
    /// are weighted by `w_ij / w_max` and [`Self::weight`] is `w_max`, so
    /// [`Self::eval`] is `sum_j w_ij V_ij` to second order and the bounds
    /// that scale with the weight stay bounds.
    pub fn from_weighted_point_values(
        centre: [f64; 3],
        points: &[([f64; 3], f64)],
        dbar: f64,
    ) -> FarFieldSummary {
        let mut f = FarFieldSummary::empty(centre);
        let w_max = points.iter().map(|p| p.1).fold(0.0, f64::max);
        if w_max <= 0.0 {
            return f;
        }
        for &(q, w) in points {
            f.add_pair(q, dbar, w / w_max);
        }
        f.weight = w_max;
        f
    }

    /// Adds the far agent at `q` with relative weight `s` to the value,
    /// gradient and Hessian sums, and returns its offset `r = p_k - q` and
    /// distance `d` (None, and nothing added, at d = 0). At `s = 1` every
    /// product by `s` is exact, so the single-weight summary is what it was
    /// before pair weights existed, bit for bit.
    fn add_pair(&mut self, q: [f64; 3], dbar: f64, s: f64) -> Option<([f64; 3], f64)> {
        let c = self.centre;
        let r = [c[0] - q[0], c[1] - q[1], c[2] - q[2]];
        let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        if d <= 0.0 {
            return None;
        }
        let e = d - dbar;
        let n = [r[0] / d, r[1] / d, r[2] / d];
        self.value += s * 0.5 * e * e;
        for (g, na) in self.gradient.iter_mut().zip(n) {
            *g += s * e * na;
        }
        // H = (dbar/d) n n' + (1 - dbar/d) I
        let a1 = dbar / d;
        let a0 = 1.0 - a1;
        let idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];
        for (h, &(u, v)) in idx.iter().enumerate() {
            self.hessian[h] += s * (a1 * n[u] * n[v] + if u == v { a0 } else { 0.0 });
        }
        if d <= dbar {
            self.convex = false;
        }
        self.count += 1;
        Some((r, d))
    }

    /// The quadratic model at `p`, weighted.
    #[inline]
    pub fn eval(&self, p: &[f64; 3]) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let d = [
            p[0] - self.centre[0],
            p[1] - self.centre[1],
            p[2] - self.centre[2],
        ];
        let h = &self.hessian;
        let g = &self.gradient;
        let quad = h[0] * d[0] * d[0]
            + h[3] * d[1] * d[1]
            + h[5] * d[2] * d[2]
            + 2.0 * (h[1] * d[0] * d[1] + h[2] * d[0] * d[2] + h[4] * d[1] * d[2]);
        self.weight * (self.value + (g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) + 0.5 * quad)
    }

    /// Weighted gradient of the model at its centre.
    pub fn gradient_at_centre(&self) -> [f64; 3] {
        if self.count == 0 {
            return [0.0; 3];
        }
        self.gradient.map(|g| self.weight * g)
    }

    /// A bound `m >= 0` with `d' (w H) d >= -m |d|^2` for all d.
    pub fn curvature_deficit(&self) -> f64 {
        if self.count == 0 || self.convex {
            0.0
        } else {
            self.weight * self.hessian.iter().map(|v| v * v).sum::<f64>().sqrt() * 2.0
        }
    }

    /// Bound on `|exact far sum - eval(p)|` for `|p - centre| <= radius`, given
    /// the far points: the third-order Taylor remainder, with
    /// `|D^3 V| <= 3 dbar / d^2` for one pair at distance d (> radius).
    pub fn error_bound<'a>(
        &self,
        points: impl IntoIterator<Item = &'a [f64; 3]>,
        dbar: f64,
        radius: f64,
    ) -> f64 {
        let mut b = 0.0;
        for q in points {
            let d = distance(&self.centre, q) - radius;
            if d <= 0.0 {
                return f64::INFINITY;
            }
            b += 3.0 * dbar / (d * d) * radius.powi(3) / 6.0;
        }
        self.weight * b
    }
}

/// The exact far-field sum (eq. 9's far pairs, weighted) at `p`; the
/// reference [`FarFieldSummary`] is tested against.
pub fn exact_far_field<'a>(
    p: &[f64; 3],
    points: impl IntoIterator<Item = &'a [f64; 3]>,
    cost: &PairCost,
    weight: f64,
) -> f64 {
    let mut s = 0.0;
    for q in points {
        s += cost.value(distance(p, q));
    }
    weight * s
}

/// An obstacle at step k: a sphere with its centre's velocity (what the
/// state broadcast carries, `docs/message-contract.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleState {
    /// Centre (m).
    pub centre: [f64; 3],
    /// Velocity of the centre (m/s).
    pub velocity: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

/// An obstacle in a local problem: its predicted centres at `k+1 .. k+N`
/// (constant velocity from step k) and the distance every predicted
/// position must exceed (its radius plus `obstacle_margin`), a hard
/// constraint like `d > dlow` (see `docs/decisions.md`, "Obstacles").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleTrack {
    /// Where the centre is at `k+1 .. k+N`.
    pub positions: Vec<[f64; 3]>,
    /// Radius plus margin (m).
    pub clearance: f64,
}

/// Agent i's problem at step k: everything its solver needs and nothing more.
/// Serialisable, so that `swarm solve FILE` can re-solve a dumped problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalProblem {
    /// Agent index i (0-based).
    pub agent: usize,
    /// Step k.
    pub step: u64,
    /// Measured state `x_k`.
    pub state: State,
    /// Horizon N.
    pub horizon: usize,
    /// Switching policy.
    pub policy: Policy,
    /// Model parameters (T, vbar, wbar, angle bounds).
    pub model: ModelParams,
    /// Reference distance dbar.
    pub dbar: f64,
    /// Distance lower bound dlow.
    pub dlow: f64,
    /// Cluster members' predicted positions, ascending agent index.
    pub neighbours: Vec<NeighbourTrack>,
    /// Far field summary (count 0 when disabled).
    pub far: FarFieldSummary,
    /// The obstacles (none: the field is left out of dumps).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleTrack>,
}

/// A problem read from outside that cannot be solved as given.
#[derive(Clone, Debug, PartialEq)]
pub enum ProblemError {
    /// Horizon outside `1..=MAX_HORIZON`.
    Horizon(usize),
    /// A neighbour track's length differs from the horizon.
    TrackLength {
        agent: usize,
        len: usize,
        horizon: usize,
    },
    /// A number that must be finite is not.
    NotFinite(&'static str),
    /// A model parameter is not a finite number > 0.
    ModelParameter {
        /// Its field name in the dump (`model.dt`, ...).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// `dlow >= dbar` or a non-positive distance.
    Distances { dbar: f64, dlow: f64 },
}

impl std::fmt::Display for ProblemError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProblemError::Horizon(h) => write!(
                f,
                "horizon {h} is outside 1..={}",
                swarm_config::MAX_HORIZON
            ),
            ProblemError::TrackLength {
                agent,
                len,
                horizon,
            } => {
                write!(
                    f,
                    "neighbour {agent} has {len} predicted positions, horizon is {horizon}"
                )
            }
            ProblemError::NotFinite(what) => write!(f, "{what} is not finite"),
            ProblemError::ModelParameter { name, value } => write!(
                f,
                "invalid {name} = {}: must be a finite number > 0",
                swarm_config::Num(*value)
            ),
            ProblemError::Distances { dbar, dlow } => {
                write!(f, "need 0 < dlow < dbar, got dlow {dlow}, dbar {dbar}")
            }
        }
    }
}

impl std::error::Error for ProblemError {}

impl LocalProblem {
    /// Check a problem that came from a file.
    pub fn validate(&self) -> Result<(), ProblemError> {
        if self.horizon == 0 || self.horizon > swarm_config::MAX_HORIZON {
            return Err(ProblemError::Horizon(self.horizon));
        }
        if !(self.dlow > 0.0 && self.dlow < self.dbar && self.dbar.is_finite()) {
            return Err(ProblemError::Distances {
                dbar: self.dbar,
                dlow: self.dlow,
            });
        }
        if !self.state.iter().all(|v| v.is_finite()) {
            return Err(ProblemError::NotFinite("state"));
        }
        let m = &self.model;
        for (name, value) in [
            ("model.dt", m.dt),
            ("model.vbar", m.vbar),
            ("model.wbar", m.wbar),
            ("model.phi_max", m.phi_max),
            ("model.theta_max", m.theta_max),
            ("model.psi_max", m.psi_max),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ProblemError::ModelParameter { name, value });
            }
        }
        for nb in &self.neighbours {
            if nb.positions.len() != self.horizon {
                return Err(ProblemError::TrackLength {
                    agent: nb.agent,
                    len: nb.positions.len(),
                    horizon: self.horizon,
                });
            }
            if !nb.positions.iter().flatten().all(|v| v.is_finite()) {
                return Err(ProblemError::NotFinite("neighbour position"));
            }
        }
        for o in &self.obstacles {
            if o.positions.len() != self.horizon {
                return Err(ProblemError::TrackLength {
                    agent: usize::MAX,
                    len: o.positions.len(),
                    horizon: self.horizon,
                });
            }
            if !(o.clearance.is_finite() && o.positions.iter().flatten().all(|v| v.is_finite())) {
                return Err(ProblemError::NotFinite("obstacle"));
            }
        }
        let f = &self.far;
        let all = f
            .centre
            .iter()
            .chain(&f.gradient)
            .chain(&f.hessian)
            .chain([&f.value, &f.weight]);
        if !all.into_iter().all(|v| v.is_finite()) {
            return Err(ProblemError::NotFinite("far field"));
        }
        Ok(())
    }

    /// The pair cost of eqs. 6-7 for this problem.
    pub fn pair_cost(&self) -> PairCost {
        PairCost::new(self.dbar, self.dlow)
    }

    /// Stage cost `S_t(p)` at predicted step `t` (1-based), or `None` when `p`
    /// is within `dlow` of a cluster member (the constraint of eq. 17) or
    /// within an obstacle's clearance.
    #[inline]
    pub fn stage_cost(&self, cost: &PairCost, t: usize, p: &[f64; 3]) -> Option<f64> {
        for o in &self.obstacles {
            if distance(p, &o.positions[t - 1]) <= o.clearance {
                return None;
            }
        }
        let mut s = 0.0;
        for nb in &self.neighbours {
            let d = distance(p, &nb.positions[t - 1]);
            if d <= self.dlow {
                return None;
            }
            s += cost.value(d);
        }
        Some(s + self.far.eval(p))
    }

    /// Smallest margin by which `p` at step `t` keeps the constraints: its
    /// distance to a cluster member minus dlow, or to an obstacle's centre
    /// minus its clearance (what the fallback maximises with obstacles).
    pub fn stage_slack(&self, t: usize, p: &[f64; 3]) -> f64 {
        let members = self.stage_min_distance(t, p) - self.dlow;
        self.obstacles
            .iter()
            .map(|o| distance(p, &o.positions[t - 1]) - o.clearance)
            .fold(members, f64::min)
    }

    /// Smallest distance from `p` to a cluster member at step `t`.
    pub fn stage_min_distance(&self, t: usize, p: &[f64; 3]) -> f64 {
        self.neighbours
            .iter()
            .map(|nb| distance(p, &nb.positions[t - 1]))
            .fold(f64::INFINITY, f64::min)
    }
}

/// A solver's answer: the sequence, its predicted states, its cost, and
/// whether it is an optimum or the infeasibility fallback.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// `sigma_1 .. sigma_N`; only the first is applied (receding horizon).
    pub modes: Vec<Mode>,
    /// `x_{k+1} .. x_{k+N}`.
    pub predicted: Vec<State>,
    /// `J_i` of the sequence (`+inf` for a fallback that collides).
    pub cost: f64,
    /// Solved or infeasible fallback.
    pub status: SolveStatus,
    /// Smallest predicted distance to a cluster member.
    pub min_distance: f64,
}

impl Plan {
    /// Predicted positions, for the agents that depend on this plan.
    pub fn positions(&self) -> Vec<[f64; 3]> {
        self.predicted.iter().map(|x| [x[0], x[1], x[2]]).collect()
    }
}

/// A plan as written to files (non-finite numbers become `null`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// Mode indices sigma_1..sigma_N.
    pub modes: Vec<Mode>,
    /// Cost J_i (null when infinite: a colliding fallback).
    pub cost: Option<f64>,
    /// `solved` or `infeasible-fallback`.
    pub status: String,
    /// Predicted states x_{k+1}..x_{k+N}.
    pub predicted: Vec<State>,
    /// Smallest predicted distance to a member (null when no members).
    pub min_distance: Option<f64>,
}

impl From<&Plan> for PlanRecord {
    fn from(p: &Plan) -> PlanRecord {
        let fin = |v: f64| v.is_finite().then_some(v);
        PlanRecord {
            modes: p.modes.clone(),
            cost: fin(p.cost),
            status: match p.status {
                SolveStatus::Solved => "solved".into(),
                SolveStatus::InfeasibleFallback => "infeasible-fallback".into(),
            },
            predicted: p.predicted.clone(),
            min_distance: fin(p.min_distance),
        }
    }
}

/// Format tag of a problem dump.
pub const DUMP_FORMAT: &str = "swarm-local-problem/1";

/// A dumped local problem (`--dump-agent I --dump-step K`): self-contained,
/// re-solvable offline with `swarm solve FILE`.
///
/// `problem` is everything agent i's solver saw at step k (measured state,
/// horizon, policy, model, distances, cluster members' predicted positions,
/// far-field summary); `applied` is the plan the agent computed and applied.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemDump {
    /// Always [`DUMP_FORMAT`].
    pub format: String,
    /// Which run, agent and step it came from, in words.
    pub note: String,
    /// The problem.
    pub problem: LocalProblem,
    /// The plan the agent applied.
    pub applied: Option<PlanRecord>,
}
