//! Run configuration: every parameter of a swarm run, as data, checked once.
//!
//! A [`Config`] holds the paper's Table I parameters and the project's
//! choices (SPEC §1-§3). It is built from defaults, then a TOML file, then
//! command-line overrides, and [`Config::validate`] checks every condition
//! once, before anything runs:
//!
//! * `n >= 2`, `n <=` [`MAX_AGENTS`] and `n <=` the number of grid points of
//!   the start cube;
//! * `T > 0`, `1 <= N <=` [`MAX_HORIZON`], `duration > 0`;
//! * `l < dlow < dbar - 2 vbar T` (the paper's validity condition, §III);
//! * `r_cl > dbar`, and `r_cl - 2 N vbar T > dlow`, which guarantees that an
//!   agent outside a cluster cannot reach `dlow` within one horizon, so the
//!   collision constraint only needs the cluster members (SPEC §3);
//! * `vbar, wbar > 0`, angle bounds `0 < phi_max, theta_max < pi/2`,
//!   `psi_max > 0`, `0 < far_field_weight <= 1`, `0 < far_field_gain <=`
//!   [`MAX_FAR_FIELD_GAIN`]; every number finite;
//! * `seed <=` [`MAX_SEED`] (the largest integer TOML holds, so that every
//!   written `config.toml` reads back as the same configuration);
//! * `steps x n <=` [`MAX_AGENT_STEPS`] (what a run's record may hold).
//!
//! A failed check is a [`ConfigError`] naming the key and the bad value
//! (long values shortened, see [`shorten`]). A configuration file longer
//! than [`MAX_CONFIG_BYTES`] is refused before it is parsed.

pub mod exit;
pub use exit::{ExitKind, HasExitKind, ProcessError, EXIT_FAILURE, EXIT_INVALID};

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Largest swarm the message contract carries.
pub const MAX_AGENTS: usize = 256;
/// Default constant c of the normalised far field (chosen by measurement:
/// `swarm experiment packing`, `results/packing/`).
pub const DEFAULT_FAR_FIELD_GAIN: f64 = 0.12;
/// Largest constant c of the normalised far field accepted.
pub const MAX_FAR_FIELD_GAIN: f64 = 1000.0;
/// Longest horizon the message contract carries; the exhaustive solver
/// enumerates 13^N sequences, so N = 6 (4.8 M) is the practical top.
pub const MAX_HORIZON: usize = 6;
/// Largest seed: TOML integers are signed 64-bit, so a larger `u64` could
/// not be written to `config.toml` (and read back) at all.
pub const MAX_SEED: u64 = i64::MAX as u64;
/// Largest record of a run, in agent-steps (`steps x n`): the recorder
/// keeps every solve time in memory for the exact p50/p99 of
/// `summary.json` (8 B each, reserved up front: 2 GiB at this bound) and
/// streams ~60 B each into `trajectory.bin` (16 GiB at this bound). E.g.
/// n = 256 for 10 485 s at T = 0.01 s; the paper's runs are 2 * 10^5.
pub const MAX_AGENT_STEPS: u64 = 1 << 28;
/// Longest configuration file read (a full configuration is ~700 bytes):
/// a larger file is refused before it is parsed.
pub const MAX_CONFIG_BYTES: u64 = 64 * 1024;
/// Values longer than this (in characters) are shortened in messages.
pub const MAX_QUOTED_CHARS: usize = 64;

macro_rules! named_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name { $($(#[$vm])* #[serde(rename = $text)] $variant),+ }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The name used in TOML, on the command line and in outputs.
            pub fn as_str(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }

        impl FromStr for $name {
            type Err = ConfigError;
            fn from_str(s: &str) -> Result<Self, ConfigError> {
                match s {
                    $($text => Ok($name::$variant),)+
                    _ => Err(ConfigError::Invalid {
                        key: stringify!($name).to_lowercase(),
                        value: s.to_string(),
                        reason: format!(
                            "expected one of: {}",
                            [$($text),+].join(", ")
                        ),
                    }),
                }
            }
        }
    };
}

named_enum!(
    /// Which controller flies the swarm (SPEC §3).
    Strategy {
        /// Distributed switching MPC, the paper's proposal (eq. 16).
        Dsmpc => "dsmpc",
        /// Centralised switching MPC over all agents (eq. 10), one agent switches at a time.
        Csmpc => "csmpc",
        /// Distributed CLF baseline: horizon 1, no predictions exchanged (Remark 3.1).
        Dclf => "dclf",
    }
);

named_enum!(
    /// Which mode sequences a local solver may choose from (paper §IV.1).
    Policy {
        /// All 13^N sequences.
        Full => "full",
        /// At most one mode change along the horizon.
        SingleSwitch => "single-switch",
        /// One mode held for the whole horizon.
        Constant => "constant",
        /// Hold, +-forward, +-vertical, +-yaw only.
        Nonholonomic => "nonholonomic",
    }
);

named_enum!(
    /// Which implementation of the local solver runs (both give the same plans).
    SolverKind {
        /// Prefix-sharing search with exact pruning.
        Fast => "fast",
        /// Plain enumeration of every sequence: the reference.
        Exhaustive => "exhaustive",
    }
);

named_enum!(
    /// How the coordinator paces steps (SPEC §5).
    Clock {
        /// Each step waits for every plan: deterministic.
        Lockstep => "lockstep",
        /// A step every T of wall time; late plans are replaced.
        Realtime => "realtime",
    }
);

named_enum!(
    /// What agent i assumes of a lower-index cluster member j < i, whose plan
    /// for this step does not exist yet (paper §IV.2).
    LowerIndex {
        /// j holds still over the horizon (the paper's choice).
        Hold => "hold",
        /// j repeats its previous plan shifted by one step, then holds.
        ShiftedPlan => "shifted-plan",
    }
);

named_enum!(
    /// How agents outside the cluster enter the local cost (SPEC §3).
    FarField {
        /// Held still at their measured position, summarised to second order.
        Held => "held",
        /// Left out: the literal eq. 15 (an ablation).
        None => "none",
    }
);

named_enum!(
    /// How agent i's far-field weight `w_i` is set, once per agent and step,
    /// from the far agents' measured distances `d_ij` (j not in `C_i`).
    /// See `docs/decisions.md` ("Far field").
    FarFieldNorm {
        /// `w_i = far_field_weight`, fixed: eq. 9's far pairs as written when
        /// the weight is 1. Its pull grows with n.
        None => "none",
        /// `w_i = c / |F_i|`: the mean far pair instead of the sum.
        Count => "count",
        /// `w_i = c dbar / sum_j d_ij`: the pull is at most `c dbar`, whatever n.
        FirstMoment => "first-moment",
        /// `w_i = c dbar^2 / sum_j d_ij^2`: the far field is a trap whose
        /// stiffness falls as the swarm's radius squared, so the pressure it
        /// builds at the swarm's centre does not grow with n.
        SecondMoment => "second-moment",
        /// `w_i = c dbar^2 / sum_j |p_j - pbar|^2`, pbar the far agents'
        /// centroid: a trap of the same stiffness for every agent, at the
        /// centre and at the surface, that falls as the swarm's radius squared.
        Spread => "spread",
        /// `w_i = c dbar^2 rho_i^4 / sum_j |p_j - pbar|^2` with
        /// `rho_i^2 = |F_i| |p_i - pbar|^2 / sum_j |p_j - pbar|^2`: the
        /// spread trap stiffened by the agent's distance from the centroid
        /// (in rms radii) to the fourth power, so the pull is ~ r^5: the
        /// surface is held hard, the core is hardly pressed.
        Radial => "radial",
        /// `w_i = c dbar^2 (kappa + rho_i^4) / sum_j |p_j - pbar|^2`: the
        /// radial rule plus a uniform spread trap of relative stiffness
        /// `kappa` (`swarm_control::RADIAL_CORE_KAPPA`), which presses a
        /// large swarm's core that the radial rule alone leaves loose.
        RadialCore => "radial-core",
        /// `radial-core` whose core stiffness grows with the number of
        /// layers pressing on the agent: `kappa = DEPTH_KAPPA_SLOPE *
        /// max(0, cbrt(|F_i| / DEPTH_KAPPA_FAR0) - 1)` (constants in
        /// `swarm_control`): 0 in a swarm of ~20, ~1 at ~100. A large
        /// packing's frozen disorder leaves it looser than the optimum by
        /// more the more bulk it has, so its core is pressed more.
        RadialDepth => "radial-depth",
        /// `radial-depth` whose surface stiffening saturates:
        /// `w_i = c dbar^2 (kappa + min(rho_i^2, RHO2_CAP)^2) / sum_j
        /// |p_j - pbar|^2` (`swarm_control::RHO2_CAP`, 2.5, 1.5 times a
        /// uniform ball's surface value 5/3). A packed agent never reaches
        /// the cap; a straggler, or a small swarm's surface agent whose few
        /// far agents sit on the opposite side, is pulled no harder than at
        /// the cap, so it does not press its neighbours towards dlow
        /// (`docs/decisions.md`, "Far field: a saturating pull").
        Saturated => "saturated",
        /// `saturated` without the core trap (kappa = 0), times a shell
        /// factor that pulls the agents outside the swarm's median radius
        /// harder: `w_i = c dbar^2 min(rho_i^2, RHO2_CAP)^2 (1 + (u_i /
        /// SHELL_STEP)^SHELL_POWER) / sum_j |p_j - pbar|^2`, with
        /// `u_i = max(0, |p_i - b| / r_med - 1)`, b the barycentre of all
        /// agents and r_med their median distance from it
        /// (`swarm_control::shell`). It presses the bumps of the swarm's
        /// surface, which set eq. 19's radius, instead of the whole swarm.
        /// The default (`docs/decisions.md`, "Far field: a round surface").
        Shell => "shell",
        /// `shell` corrected for a swarm too small to have an interior.
        /// When agent i's far set is tighter than one contact (`sum_j
        /// |p_j - pbar|^2 < |F_i| dbar^2`, the ~4 far agents of an agent in
        /// a packed swarm of 10), the scatter in `w_i`'s denominator is
        /// taken as `|F_i| dbar^2` and an agent inside the median radius
        /// is eased by `(|p_i - b| / r_med)^EASE_POWER`
        /// (`swarm_control::shell`): every agent of such a swarm belongs
        /// to its surface, and the optimal packing is a shell. An agent
        /// whose far set is wider than a contact (every agent of a packed
        /// swarm from n = 30 on) gets `shell`'s weight bit for bit
        /// (`docs/decisions.md`, "A swarm without an interior").
        ShellFloor => "shell-floor",
    }
);

named_enum!(
    /// Whose weight a far pair (i, j) carries in agent i's local cost.
    /// See `docs/decisions.md` ("Far field: symmetric pairs").
    FarFieldPairs {
        /// `w_i`, agent i's own (`far_field_norm`): each agent weighs all
        /// its far pairs alike. With a rule whose `w_i` differs between
        /// agents, the pull of i on j is not the pull of j on i, and a
        /// packed swarm can drift as a whole.
        Agent => "agent",
        /// `(w_i + w_j) / 2`, every agent's weight computed by the same
        /// rule from the broadcast states: each pair pulls both ways alike
        /// (as `csmpc_far_field = local` weighs cSMPC's pairs).
        Symmetric => "symmetric",
        /// `w_i w_j / w̄`, w̄ the mean of every agent's weight: reciprocal
        /// like `symmetric`, while the pull on i stays about its own rule's
        /// (`w_i` times its far count), centred on the far agents' centroid
        /// weighted by their `w_j`.
        Product => "product",
    }
);

named_enum!(
    /// Which pairs the centralised baseline (cSMPC) weights how.
    CsmpcFarField {
        /// Every pair with weight 1: eq. 9 as written (the paper's cSMPC).
        Eq9 => "eq9",
        /// Pairs farther apart than r_cl weighted `(w_i + w_j) / 2` with the
        /// local controllers' far-field weights (`far_field_norm`): the same
        /// cost as the distributed controllers, summed over the agents.
        Local => "local",
    }
);

named_enum!(
    /// The index criterion that orders the sequential solves (Remark 4.1).
    SolveOrder {
        /// Agent n first, then n-1, ..., 1 (paper Fig. 2).
        Descending => "descending",
        /// Agent 1 first.
        Ascending => "ascending",
        /// Farthest from the barycentre first.
        OutsideIn => "outside-in",
        /// Nearest to the barycentre first.
        InsideOut => "inside-out",
    }
);

named_enum!(
    /// An additive disturbance on the true velocity, in the world frame, in
    /// the truth integration (`swarm sim` and the coordinator; see
    /// `docs/robustness.md`).
    Disturbance {
        /// No disturbance: eq. 8 exactly.
        None => "none",
        /// Uniform in the ball of radius `disturbance_magnitude`, drawn anew
        /// per agent and step (bounded).
        Uniform => "uniform",
        /// Isotropic Gaussian, RMS norm `disturbance_magnitude`, drawn anew
        /// per agent and step.
        Gaussian => "gaussian",
        /// A gust: norm `disturbance_magnitude` in a random direction, held
        /// for a random time (exponential, mean `gust_mean_s`), per agent.
        Gust => "gust",
    }
);

named_enum!(
    /// Noise on the measured positions the agents plan from (truth + noise,
    /// per agent and step; see `docs/robustness.md`).
    Noise {
        /// Agents plan from the true state.
        None => "none",
        /// Uniform in the ball of radius `noise_magnitude`.
        Uniform => "uniform",
        /// Isotropic Gaussian, RMS norm `noise_magnitude`.
        Gaussian => "gaussian",
    }
);

named_enum!(
    /// What an agent assumes of an earlier-solving member whose plan for
    /// this step the imperfect network delayed or lost (`plan_delay_steps`,
    /// `plan_loss`; see `docs/robustness.md`).
    MissingPlan {
        /// The member's newest delivered plan, shifted to this step, then hold.
        Shifted => "shifted",
        /// The member holds still (the paper's lower-index assumption).
        Hold => "hold",
    }
);

/// Longest plan delay accepted (steps).
pub const MAX_PLAN_DELAY: usize = 50;

/// Most obstacles a run may have (the message contract carries this many).
pub const MAX_OBSTACLES: usize = 8;

/// A spherical obstacle (`[[obstacle]]` in TOML): fixed, moving at a
/// constant velocity, or looping through waypoints (`docs/robustness.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre at t = 0 (m).
    pub centre: [f64; 3],
    /// Radius (m), > 0.
    pub radius: f64,
    /// Constant velocity (m/s); zero for a fixed obstacle.
    #[serde(default, skip_serializing_if = "is_zero3")]
    pub velocity: [f64; 3],
    /// A loop `centre -> waypoints[0] -> ... -> centre`, flown at `speed`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<[f64; 3]>,
    /// Speed along the waypoint loop (m/s).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub speed: f64,
}

fn is_zero3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.to_bits() == 0)
}

/// Every parameter of a run. Field names are the TOML keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Number of UAVs n.
    pub agents: usize,
    /// Seed of the initial condition; it fully determines a run.
    pub seed: u64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Controller.
    pub strategy: Strategy,
    /// Switching policy of the local solvers.
    pub policy: Policy,
    /// Local solver implementation.
    pub solver: SolverKind,
    /// Clock of the multi-process run.
    pub clock: Clock,
    /// Frame length l (m).
    pub frame_length: f64,
    /// Linear mode speed vbar (m/s).
    pub vbar: f64,
    /// Angular mode speed wbar (rad/s).
    pub wbar: f64,
    /// Reference distance dbar (m); default 3.5 l.
    pub dbar: f64,
    /// Distance lower bound dlow (m); default 2 l.
    pub dlow: f64,
    /// Cluster radius r_cl (m); default 4 l.
    pub r_cl: f64,
    /// Prediction horizon N.
    pub horizon: usize,
    /// Sampling time T (s).
    pub dt: f64,
    /// Bound on |phi| (rad).
    pub phi_max: f64,
    /// Bound on |theta| (rad).
    pub theta_max: f64,
    /// Bound on |psi| (rad).
    pub psi_max: f64,
    /// Assumption about lower-index cluster members.
    pub lower_index: LowerIndex,
    /// Far-field term.
    pub far_field: FarField,
    /// Weight w in (0, 1] of the far pairs' terms when `far_field_norm = none`.
    pub far_field_weight: f64,
    /// How the far field's weight is normalised per agent and step.
    pub far_field_norm: FarFieldNorm,
    /// The constant c of the normalised rules (`far_field_norm` other than `none`).
    pub far_field_gain: f64,
    /// cSMPC's pair weights: eq. 9 as written, or the local far field's.
    pub csmpc_far_field: CsmpcFarField,
    /// Whose weight a far pair carries in the local costs.
    #[serde(skip_serializing_if = "is_agent_pairs")]
    pub far_field_pairs: FarFieldPairs,
    /// Order of the sequential solves.
    pub solve_order: SolveOrder,
    /// Pitch of the start grid (m).
    pub init_pitch: f64,
    /// Half side of the start cube (m): the grid spans [-h, h]^3.
    pub init_half_width: f64,
    // The robustness keys (issue 20) are written only when they differ from
    // their default, so every configuration without them is written (and
    // every committed `config.toml` and `summary.json` reads) as before.
    /// Disturbance on the true velocity.
    #[serde(skip_serializing_if = "is_none_disturbance")]
    pub disturbance: Disturbance,
    /// Its size (m/s): the bound (uniform), the RMS norm (gaussian) or the
    /// norm (gust).
    #[serde(skip_serializing_if = "is_zero")]
    pub disturbance_magnitude: f64,
    /// Seed of the disturbance (mixed with `seed`).
    #[serde(skip_serializing_if = "is_zero_u64")]
    pub disturbance_seed: u64,
    /// Mean time a gust is held (s).
    #[serde(skip_serializing_if = "is_default_gust")]
    pub gust_mean_s: f64,
    /// Noise on the measured positions.
    #[serde(skip_serializing_if = "is_none_noise")]
    pub noise: Noise,
    /// Its size (m): the bound (uniform) or the RMS norm (gaussian).
    #[serde(skip_serializing_if = "is_zero")]
    pub noise_magnitude: f64,
    /// Seed of the measurement noise (mixed with `seed`).
    #[serde(skip_serializing_if = "is_zero_u64")]
    pub noise_seed: u64,
    /// Plans between agents arrive this many steps late (dSMPC).
    #[serde(skip_serializing_if = "is_zero_usize")]
    pub plan_delay_steps: usize,
    /// Probability in [0, 1) that a plan is lost (per sender and step).
    #[serde(skip_serializing_if = "is_zero")]
    pub plan_loss: f64,
    /// Seed of the losses (mixed with `seed`).
    #[serde(skip_serializing_if = "is_zero_u64")]
    pub network_seed: u64,
    /// What stands in for a delayed or lost plan.
    #[serde(skip_serializing_if = "is_shifted")]
    pub missing_plan: MissingPlan,
    /// Clearance every predicted position keeps from every obstacle's
    /// surface (m); default `dlow / 2` of the paper's parameters.
    #[serde(skip_serializing_if = "is_default_margin")]
    pub obstacle_margin: f64,
    /// The obstacles (`[[obstacle]]` tables; TOML only, last in the file).
    #[serde(rename = "obstacle", skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
}

/// Default clearance from an obstacle's surface (m): half the paper's dlow,
/// an agent's share of the pairwise bound.
pub const DEFAULT_OBSTACLE_MARGIN: f64 = 0.225;

/// Default mean gust time (s).
pub const DEFAULT_GUST_MEAN_S: f64 = 2.0;

fn is_none_disturbance(d: &Disturbance) -> bool {
    *d == Disturbance::None
}
fn is_none_noise(d: &Noise) -> bool {
    *d == Noise::None
}
fn is_zero(v: &f64) -> bool {
    v.to_bits() == 0
}
fn is_zero_u64(v: &u64) -> bool {
    *v == 0
}
fn is_zero_usize(v: &usize) -> bool {
    *v == 0
}
fn is_agent_pairs(v: &FarFieldPairs) -> bool {
    *v == FarFieldPairs::Agent
}
fn is_shifted(v: &MissingPlan) -> bool {
    *v == MissingPlan::Shifted
}
fn is_default_margin(v: &f64) -> bool {
    v.to_bits() == DEFAULT_OBSTACLE_MARGIN.to_bits()
}
fn is_default_gust(v: &f64) -> bool {
    v.to_bits() == DEFAULT_GUST_MEAN_S.to_bits()
}

/// The keys written only when they differ from their default, with their
/// default values (so `--set` finds them).
fn optional_defaults() -> Vec<(&'static str, toml::Value)> {
    use toml::Value as V;
    vec![
        ("disturbance", V::String(Disturbance::None.as_str().into())),
        ("disturbance_magnitude", V::Float(0.0)),
        ("disturbance_seed", V::Integer(0)),
        ("gust_mean_s", V::Float(DEFAULT_GUST_MEAN_S)),
        ("noise", V::String(Noise::None.as_str().into())),
        ("noise_magnitude", V::Float(0.0)),
        ("noise_seed", V::Integer(0)),
        ("plan_delay_steps", V::Integer(0)),
        ("plan_loss", V::Float(0.0)),
        ("network_seed", V::Integer(0)),
        (
            "missing_plan",
            V::String(MissingPlan::Shifted.as_str().into()),
        ),
        ("obstacle_margin", V::Float(DEFAULT_OBSTACLE_MARGIN)),
        (
            "far_field_pairs",
            V::String(FarFieldPairs::Agent.as_str().into()),
        ),
    ]
}

impl Default for Config {
    /// The paper's Table I with the project's decisions (SPEC §1).
    fn default() -> Self {
        let l = 0.225;
        Config {
            agents: 20,
            seed: 1,
            duration_s: 100.0,
            strategy: Strategy::Dsmpc,
            policy: Policy::Full,
            solver: SolverKind::Fast,
            clock: Clock::Lockstep,
            frame_length: l,
            vbar: 0.1,
            wbar: 0.2,
            dbar: 3.5 * l,
            dlow: 2.0 * l,
            r_cl: 4.0 * l,
            horizon: 3,
            dt: 0.01,
            phi_max: std::f64::consts::FRAC_PI_6,
            theta_max: std::f64::consts::FRAC_PI_6,
            psi_max: std::f64::consts::PI,
            lower_index: LowerIndex::Hold,
            far_field: FarField::Held,
            far_field_weight: 1.0,
            far_field_norm: FarFieldNorm::ShellFloor,
            far_field_gain: DEFAULT_FAR_FIELD_GAIN,
            csmpc_far_field: CsmpcFarField::Eq9,
            far_field_pairs: FarFieldPairs::Agent,
            solve_order: SolveOrder::Descending,
            init_pitch: 1.0,
            init_half_width: 3.0,
            disturbance: Disturbance::None,
            disturbance_magnitude: 0.0,
            disturbance_seed: 0,
            gust_mean_s: DEFAULT_GUST_MEAN_S,
            noise: Noise::None,
            noise_magnitude: 0.0,
            noise_seed: 0,
            plan_delay_steps: 0,
            plan_loss: 0.0,
            network_seed: 0,
            missing_plan: MissingPlan::Shifted,
            obstacle_margin: DEFAULT_OBSTACLE_MARGIN,
            obstacles: Vec::new(),
        }
    }
}

/// Why a configuration was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigError {
    /// The TOML text did not parse, or named a key that does not exist.
    Toml {
        /// Where the text came from.
        origin: String,
        /// The parser's message (it names the key or the line).
        message: String,
    },
    /// A parameter has a value outside its domain.
    Invalid {
        /// The TOML key / flag name.
        key: String,
        /// The bad value as given.
        value: String,
        /// The condition it breaks.
        reason: String,
    },
    /// The configuration file is longer than [`MAX_CONFIG_BYTES`].
    TooLarge {
        /// The path.
        path: String,
        /// Its size in bytes (at least; a stream is read only that far).
        bytes: u64,
    },
    /// The configuration file could not be read.
    Io {
        /// The path.
        path: String,
        /// The operating system's message.
        message: String,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Toml { origin, message } => {
                // The parser quotes the offending line: shortened, so a huge
                // value is not echoed whole.
                let lines: Vec<String> = message.trim_end().lines().map(shorten_line).collect();
                write!(f, "invalid configuration in {origin}: {}", lines.join("\n"))
            }
            ConfigError::Invalid { key, value, reason } => {
                write!(
                    f,
                    "invalid value for `{}`: {} ({})",
                    shorten(key),
                    shorten(value),
                    shorten_line(reason)
                )
            }
            ConfigError::TooLarge { path, bytes } => write!(
                f,
                "configuration file {path} is too large: {bytes} bytes or more, at most {MAX_CONFIG_BYTES} allowed"
            ),
            ConfigError::Io { path, message } => {
                write!(f, "cannot read configuration file {path}: {message}")
            }
        }
    }
}

impl std::error::Error for ConfigError {}

/// `value` for a message: as it is if at most [`MAX_QUOTED_CHARS`]
/// characters long, else its start, `...` and its length in bytes (a 50 MB
/// value is not echoed whole).
pub fn shorten(value: &str) -> String {
    if value.chars().count() <= MAX_QUOTED_CHARS {
        return value.to_string();
    }
    let head: String = value.chars().take(MAX_QUOTED_CHARS - 16).collect();
    format!("{head}... ({} bytes)", value.len())
}

/// A line of a message (the parser's quoted source line, a reason):
/// shortened like [`shorten`], with a longer allowance.
fn shorten_line(line: &str) -> String {
    const MAX: usize = 4 * MAX_QUOTED_CHARS;
    if line.chars().count() <= MAX {
        return line.to_string();
    }
    let head: String = line.chars().take(MAX - 16).collect();
    format!("{head}... ({} bytes)", line.len())
}

/// A number for a message: plain where that is short, in exponent form
/// where the plain form would be long (1e-300 is not printed as 300
/// digits).
#[derive(Clone, Copy, Debug)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plain = self.0.to_string();
        if plain.len() > 24 {
            write!(f, "{:e}", self.0)
        } else {
            f.write_str(&plain)
        }
    }
}

fn invalid(key: &str, value: impl fmt::Display, reason: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Reads at most [`MAX_CONFIG_BYTES`] of a configuration file (a stream
/// such as a FIFO is read only that far).
fn read_bounded(path: &std::path::Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let io = |e: std::io::Error| ConfigError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let too_large = |bytes| ConfigError::TooLarge {
        path: path.display().to_string(),
        bytes,
    };
    if let Ok(m) = file.metadata() {
        if m.is_file() && m.len() > MAX_CONFIG_BYTES {
            return Err(too_large(m.len()));
        }
    }
    let mut bytes = Vec::new();
    file.take(MAX_CONFIG_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text ({e})"),
        ))
    })
}

impl Config {
    /// Parse TOML text on top of the defaults (every key optional, unknown keys refused).
    /// The result is not yet validated.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Config, ConfigError> {
        toml::from_str::<Config>(text).map_err(|e| ConfigError::Toml {
            origin: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Read and parse a TOML file of at most [`MAX_CONFIG_BYTES`] (not yet
    /// validated).
    pub fn from_toml_file(path: &std::path::Path) -> Result<Config, ConfigError> {
        let text = read_bounded(path)?;
        Config::from_toml_str(&text, &path.display().to_string())
    }

    /// The configuration as TOML (round-trips through [`Config::from_toml_str`]
    /// for every configuration [`Config::validate`] accepts: its seed fits a
    /// TOML integer).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# could not render configuration: {e}\n"))
    }

    /// Set one parameter by its TOML key from a string (the `--set key=value` flag).
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ConfigError> {
        let mut table = match toml::Value::try_from(&*self) {
            Ok(toml::Value::Table(t)) => t,
            _ => {
                return Err(invalid(
                    key,
                    value,
                    "internal: configuration is not a table",
                ))
            }
        };
        for (k, v) in optional_defaults() {
            table.entry(k).or_insert(v);
        }
        let old = table
            .get(key)
            .ok_or_else(|| invalid(key, value, "no such parameter"))?;
        let new = match old {
            toml::Value::Integer(_) => match value.parse::<i128>() {
                Ok(v) => i64::try_from(v).map(toml::Value::Integer).map_err(|_| {
                    invalid(
                        key,
                        value,
                        format!("out of range: at most {} (a TOML integer)", i64::MAX),
                    )
                })?,
                Err(_) => return Err(invalid(key, value, "expected a whole number")),
            },
            toml::Value::Float(_) => value
                .parse::<f64>()
                .map(toml::Value::Float)
                .map_err(|_| invalid(key, value, "expected a number"))?,
            _ => toml::Value::String(value.to_string()),
        };
        table.insert(key.to_string(), new);
        let cfg: Config = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| invalid(key, value, e.to_string().trim().to_string()))?;
        *self = cfg;
        Ok(())
    }

    /// Number of simulated steps, `round(duration / T)`.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.dt).round() as u64
    }

    /// Points of the start grid inside the cube, per axis.
    pub fn grid_points_per_axis(&self) -> usize {
        // `as` saturates (a cube too wide for a usize has usize::MAX).
        (((2.0 * self.init_half_width / self.init_pitch) + 1e-9).floor() as usize).saturating_add(1)
    }

    /// Check every condition of SPEC §1-§3 (see the crate doc).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let floats: [(&str, f64); 14] = [
            ("duration_s", self.duration_s),
            ("frame_length", self.frame_length),
            ("vbar", self.vbar),
            ("wbar", self.wbar),
            ("dbar", self.dbar),
            ("dlow", self.dlow),
            ("r_cl", self.r_cl),
            ("dt", self.dt),
            ("phi_max", self.phi_max),
            ("theta_max", self.theta_max),
            ("psi_max", self.psi_max),
            ("far_field_weight", self.far_field_weight),
            ("far_field_gain", self.far_field_gain),
            ("init_pitch", self.init_pitch),
        ];
        for (k, v) in floats {
            if !v.is_finite() {
                return Err(invalid(k, Num(v), "must be a finite number"));
            }
        }
        if !self.init_half_width.is_finite() || self.init_half_width <= 0.0 {
            return Err(invalid(
                "init_half_width",
                Num(self.init_half_width),
                "must be > 0",
            ));
        }
        if self.agents < 2 {
            return Err(invalid("agents", self.agents, "a swarm needs n >= 2"));
        }
        if self.agents > MAX_AGENTS {
            return Err(invalid(
                "agents",
                self.agents,
                format!("at most {MAX_AGENTS} agents are supported"),
            ));
        }
        if self.dt <= 0.0 {
            return Err(invalid(
                "dt",
                Num(self.dt),
                "the sampling time T must be > 0",
            ));
        }
        if self.horizon < 1 {
            return Err(invalid(
                "horizon",
                self.horizon,
                "the horizon N must be >= 1",
            ));
        }
        if self.horizon > MAX_HORIZON {
            return Err(invalid(
                "horizon",
                self.horizon,
                format!("at most {MAX_HORIZON} steps are supported"),
            ));
        }
        if self.duration_s <= 0.0 {
            return Err(invalid("duration_s", Num(self.duration_s), "must be > 0"));
        }
        if self.steps() < 1 {
            return Err(invalid(
                "duration_s",
                Num(self.duration_s),
                "shorter than one sampling time",
            ));
        }
        // In floating point: steps() saturates for an absurd duration.
        let agent_steps = (self.duration_s / self.dt).round() * self.agents as f64;
        if agent_steps > MAX_AGENT_STEPS as f64 {
            return Err(invalid(
                "duration_s",
                Num(self.duration_s),
                format!(
                    "a run of {} steps of {} agents records {} agent-steps, at most {MAX_AGENT_STEPS} \
                     are supported (8 B each in memory, ~60 B each on disk): at most {} s at this n and T = {}",
                    Num((self.duration_s / self.dt).round()),
                    self.agents,
                    Num(agent_steps),
                    Num((MAX_AGENT_STEPS / self.agents as u64) as f64 * self.dt),
                    Num(self.dt)
                ),
            ));
        }
        if self.seed > MAX_SEED {
            return Err(invalid(
                "seed",
                self.seed,
                format!(
                    "must be in 0..={MAX_SEED} (a TOML integer, so that config.toml can hold it)"
                ),
            ));
        }
        if self.frame_length <= 0.0 {
            return Err(invalid(
                "frame_length",
                Num(self.frame_length),
                "must be > 0",
            ));
        }
        if self.vbar <= 0.0 {
            return Err(invalid("vbar", Num(self.vbar), "must be > 0"));
        }
        if self.wbar <= 0.0 {
            return Err(invalid("wbar", Num(self.wbar), "must be > 0"));
        }
        if self.dbar <= 0.0 {
            return Err(invalid("dbar", Num(self.dbar), "must be > 0"));
        }
        let upper = self.dbar - 2.0 * self.vbar * self.dt;
        if !(self.dlow > self.frame_length && self.dlow < upper) {
            return Err(invalid(
                "dlow",
                Num(self.dlow),
                format!(
                    "must satisfy l < dlow < dbar - 2 vbar T, i.e. {} < dlow < {}",
                    Num(self.frame_length),
                    Num(upper)
                ),
            ));
        }
        if self.r_cl <= self.dbar {
            return Err(invalid(
                "r_cl",
                Num(self.r_cl),
                format!("the cluster radius must exceed dbar = {}", Num(self.dbar)),
            ));
        }
        let reach = self.r_cl - 2.0 * self.horizon as f64 * self.vbar * self.dt;
        if reach <= self.dlow {
            return Err(invalid(
                "r_cl",
                Num(self.r_cl),
                format!(
                    "r_cl - 2 N vbar T = {} must exceed dlow = {}",
                    Num(reach),
                    Num(self.dlow)
                ),
            ));
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        if !(self.phi_max > 0.0 && self.phi_max < half_pi) {
            return Err(invalid(
                "phi_max",
                Num(self.phi_max),
                "must be in (0, pi/2)",
            ));
        }
        if !(self.theta_max > 0.0 && self.theta_max < half_pi) {
            return Err(invalid(
                "theta_max",
                Num(self.theta_max),
                "must be in (0, pi/2) (R_w is singular at pi/2)",
            ));
        }
        if self.psi_max <= 0.0 {
            return Err(invalid("psi_max", Num(self.psi_max), "must be > 0"));
        }
        if !(self.far_field_weight > 0.0 && self.far_field_weight <= 1.0) {
            return Err(invalid(
                "far_field_weight",
                Num(self.far_field_weight),
                "must be in (0, 1]",
            ));
        }
        if !(self.far_field_gain > 0.0 && self.far_field_gain <= MAX_FAR_FIELD_GAIN) {
            return Err(invalid(
                "far_field_gain",
                self.far_field_gain,
                format!("must be in (0, {MAX_FAR_FIELD_GAIN}]"),
            ));
        }
        if self.csmpc_far_field == CsmpcFarField::Local && self.far_field == FarField::None {
            return Err(invalid(
                "csmpc_far_field",
                self.csmpc_far_field,
                "`local` weights the far pairs with the far field, which `far_field = none` removes",
            ));
        }
        if self.far_field_pairs != FarFieldPairs::Agent && self.far_field == FarField::None {
            return Err(invalid(
                "far_field_pairs",
                self.far_field_pairs,
                "pair weights weight the far pairs, which `far_field = none` removes",
            ));
        }
        if self.init_pitch <= 0.0 {
            return Err(invalid("init_pitch", Num(self.init_pitch), "must be > 0"));
        }
        if self.init_pitch <= self.dlow {
            return Err(invalid(
                "init_pitch",
                Num(self.init_pitch),
                format!(
                    "start points must be farther apart than dlow = {}",
                    Num(self.dlow)
                ),
            ));
        }
        self.validate_robustness()?;
        let points = self.grid_points_per_axis().saturating_pow(3);
        if self.agents > points {
            return Err(invalid(
                "agents",
                self.agents,
                format!(
                    "the start grid has only {points} points (init_pitch {}, init_half_width {})",
                    Num(self.init_pitch),
                    Num(self.init_half_width)
                ),
            ));
        }
        Ok(())
    }
}

impl Config {
    /// Whether plans between agents can be late or lost.
    pub fn imperfect_network(&self) -> bool {
        self.plan_delay_steps > 0 || self.plan_loss != 0.0
    }

    /// The obstacles: at most [`MAX_OBSTACLES`], finite, positive radii,
    /// one kind of motion each, a controller that handles them. (That no
    /// agent starts inside one needs the start states: `swarm_sim::validate`.)
    fn validate_obstacles(&self) -> Result<(), ConfigError> {
        if !(self.obstacle_margin.is_finite() && self.obstacle_margin >= 0.0) {
            return Err(invalid(
                "obstacle_margin",
                Num(self.obstacle_margin),
                "must be a finite number >= 0",
            ));
        }
        if self.obstacles.is_empty() {
            return Ok(());
        }
        if self.obstacles.len() > MAX_OBSTACLES {
            return Err(invalid(
                "obstacle",
                format!("{} entries", self.obstacles.len()),
                format!("at most {MAX_OBSTACLES} obstacles are supported"),
            ));
        }
        if self.strategy == Strategy::Csmpc {
            return Err(invalid(
                "strategy",
                self.strategy,
                "cSMPC does not handle obstacles; use dsmpc or dclf, or remove the [[obstacle]] entries",
            ));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let key = |f: &str| format!("obstacle[{i}].{f}");
            let v3 = |v: &[f64; 3]| format!("[{}, {}, {}]", Num(v[0]), Num(v[1]), Num(v[2]));
            if !o.centre.iter().all(|v| v.is_finite()) {
                return Err(invalid(&key("centre"), v3(&o.centre), "must be finite"));
            }
            if !(o.radius.is_finite() && o.radius > 0.0) {
                return Err(invalid(
                    &key("radius"),
                    Num(o.radius),
                    "must be a finite number > 0",
                ));
            }
            if !o.velocity.iter().all(|v| v.is_finite()) {
                return Err(invalid(&key("velocity"), v3(&o.velocity), "must be finite"));
            }
            if let Some(w) = o
                .waypoints
                .iter()
                .find(|w| !w.iter().all(|v| v.is_finite()))
            {
                return Err(invalid(&key("waypoints"), v3(w), "must be finite"));
            }
            if !(o.speed.is_finite() && o.speed >= 0.0) {
                return Err(invalid(
                    &key("speed"),
                    Num(o.speed),
                    "must be a finite number >= 0",
                ));
            }
            if !o.waypoints.is_empty() && !is_zero3(&o.velocity) {
                return Err(invalid(
                    &key("velocity"),
                    v3(&o.velocity),
                    "an obstacle either moves at a constant velocity or loops through waypoints, not both",
                ));
            }
            if !o.waypoints.is_empty() && o.speed <= 0.0 {
                return Err(invalid(
                    &key("speed"),
                    Num(o.speed),
                    "an obstacle with waypoints needs a speed > 0",
                ));
            }
        }
        Ok(())
    }

    /// The robustness keys (issue 20): finite, non-negative sizes, seeds a
    /// TOML integer holds.
    fn validate_robustness(&self) -> Result<(), ConfigError> {
        for (k, v) in [
            ("disturbance_magnitude", self.disturbance_magnitude),
            ("noise_magnitude", self.noise_magnitude),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(k, Num(v), "must be a finite number >= 0"));
            }
        }
        if !(self.gust_mean_s.is_finite() && self.gust_mean_s > 0.0) {
            return Err(invalid(
                "gust_mean_s",
                Num(self.gust_mean_s),
                "the mean gust time must be a finite number > 0",
            ));
        }
        if !(self.plan_loss.is_finite() && (0.0..1.0).contains(&self.plan_loss)) {
            return Err(invalid(
                "plan_loss",
                Num(self.plan_loss),
                "the loss probability must be in [0, 1)",
            ));
        }
        if self.plan_delay_steps > MAX_PLAN_DELAY {
            return Err(invalid(
                "plan_delay_steps",
                self.plan_delay_steps,
                format!("at most {MAX_PLAN_DELAY} steps are supported"),
            ));
        }
        if self.imperfect_network() && self.strategy != Strategy::Dsmpc {
            return Err(invalid(
                "strategy",
                self.strategy,
                "plan_delay_steps and plan_loss act on the plans dSMPC agents exchange; \
                 dclf and csmpc exchange none",
            ));
        }
        self.validate_obstacles()?;
        for (k, v) in [
            ("disturbance_seed", self.disturbance_seed),
            ("noise_seed", self.noise_seed),
            ("network_seed", self.network_seed),
        ] {
            if v > MAX_SEED {
                return Err(invalid(k, v, format!("must be in 0..={MAX_SEED}")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_table_1() {
        let c = Config::default();
        c.validate().unwrap();
        assert!((c.dbar - 0.7875).abs() < 1e-15);
        assert!((c.dlow - 0.45).abs() < 1e-15);
        assert!((c.r_cl - 0.9).abs() < 1e-15);
        assert_eq!(c.steps(), 10_000);
        assert_eq!(c.grid_points_per_axis(), 7);
    }

    #[test]
    fn toml_round_trips() {
        let c = Config {
            agents: 7,
            policy: Policy::SingleSwitch,
            lower_index: LowerIndex::ShiftedPlan,
            ..Config::default()
        };
        let back = Config::from_toml_str(&c.to_toml_string(), "test").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn unknown_key_is_refused_and_named() {
        let e = Config::from_toml_str("agentz = 3\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("agentz"), "{e}");
    }

    #[test]
    fn unknown_strategy_is_refused_and_named() {
        let e = Config::from_toml_str("strategy = \"xmpc\"\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("xmpc"), "{e}");
        let e = "xmpc".parse::<Strategy>().unwrap_err();
        assert!(
            e.to_string().contains("xmpc") && e.to_string().contains("dsmpc"),
            "{e}"
        );
    }

    #[test]
    fn each_condition_names_its_value() {
        let cases: Vec<(&str, &str, &str)> = vec![
            ("agents", "1", "agents"),
            ("dt", "0", "dt"),
            ("dt", "-0.5", "dt"),
            ("horizon", "0", "horizon"),
            ("dlow", "0.2", "dlow"),
            ("dlow", "0.787", "dlow"),
            ("r_cl", "0.7", "r_cl"),
            ("far_field_weight", "0", "far_field_weight"),
            ("far_field_gain", "0", "far_field_gain"),
            ("far_field_gain", "5000", "far_field_gain"),
            ("agents", "400", "agents"),
        ];
        for (k, v, name) in cases {
            let mut c = Config::default();
            c.set(k, v).unwrap();
            let e = c.validate().unwrap_err();
            let s = e.to_string();
            assert!(
                s.contains(name) && s.contains(v.trim_start_matches('-')),
                "{k}={v}: {s}"
            );
        }
    }

    #[test]
    fn set_rejects_unknown_key_and_bad_number() {
        let mut c = Config::default();
        assert!(c.set("nope", "1").unwrap_err().to_string().contains("nope"));
        assert!(c
            .set("dt", "fast")
            .unwrap_err()
            .to_string()
            .contains("fast"));
        assert!(c
            .set("policy", "zigzag")
            .unwrap_err()
            .to_string()
            .contains("zigzag"));
        c.set("policy", "constant").unwrap();
        assert_eq!(c.policy, Policy::Constant);
    }

    #[test]
    fn one_seed_range_everywhere_and_written_configs_round_trip() {
        // The largest seed is accepted and its config.toml reads back equal.
        let c = Config {
            seed: MAX_SEED,
            ..Config::default()
        };
        c.validate().unwrap();
        let text = c.to_toml_string();
        assert!(!text.starts_with('#'), "{text}");
        assert_eq!(Config::from_toml_str(&text, "t").unwrap(), c);
        // One more is refused by validation (the flag's path), by --set and
        // by TOML, each naming the value.
        let big = MAX_SEED + 1;
        let c = Config {
            seed: big,
            ..Config::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("seed") && e.contains(&big.to_string()), "{e}");
        let e = Config::default()
            .set("seed", &big.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed") && e.contains(&big.to_string()), "{e}");
        let e = Config::from_toml_str(&format!("seed = {big}\n"), "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.toml"), "{e}");
        assert!(Config::default().set("seed", "-1").is_err());
    }

    #[test]
    fn long_values_and_tiny_numbers_are_shortened_in_messages() {
        let long = "x".repeat(100_000);
        let e = Config::default()
            .set("policy", &long)
            .unwrap_err()
            .to_string();
        assert!(e.len() < 400, "{} bytes: {}", e.len(), &e[..200]);
        assert!(e.contains("100000 bytes") && e.contains("policy"), "{e}");
        let e = Config::from_toml_str(&format!("policy = \"{long}\"\n"), "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.len() < 2000, "{} bytes", e.len());
        let mut c = Config::default();
        c.set("dlow", "1e-300").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`dlow`: 1e-300 ") && e.len() < 300, "{e}");
        assert_eq!(Num(0.01).to_string(), "0.01");
        assert_eq!(Num(1e-300).to_string(), "1e-300");
    }

    #[test]
    fn oversized_files_are_refused_before_parsing() {
        let d = std::env::temp_dir().join(format!("swarm-config-big-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("big.toml");
        let mut text = String::from("agents = [");
        while text.len() as u64 <= MAX_CONFIG_BYTES {
            text.push_str("1, ");
        }
        text.push_str("1]\n");
        std::fs::write(&p, &text).unwrap();
        let e = Config::from_toml_file(&p).unwrap_err();
        assert!(matches!(e, ConfigError::TooLarge { .. }), "{e}");
        assert!(e.to_string().contains(&MAX_CONFIG_BYTES.to_string()), "{e}");
        std::fs::write(&p, "agents = 5\n").unwrap();
        assert_eq!(Config::from_toml_file(&p).unwrap().agents, 5);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn records_too_large_to_hold_are_refused_naming_the_limit() {
        let mut c = Config::default();
        c.set("duration_s", "1e12").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("duration_s") && e.contains(&MAX_AGENT_STEPS.to_string()),
            "{e}"
        );
        c.set("duration_s", "1e300").unwrap();
        assert!(c.validate().is_err());
        // A long run that fits is fine.
        c.set("duration_s", "3600").unwrap();
        c.validate().unwrap();
    }

    #[test]
    fn robustness_keys_are_written_only_when_set_and_round_trip() {
        let text = Config::default().to_toml_string();
        for key in ["disturbance", "noise", "gust_mean_s", "noise_seed"] {
            assert!(!text.contains(key), "{key} written by default: {text}");
        }
        let mut c = Config::default();
        c.set("disturbance", "gust").unwrap();
        c.set("disturbance_magnitude", "0.05").unwrap();
        c.set("disturbance_seed", "7").unwrap();
        c.set("gust_mean_s", "0.5").unwrap();
        c.set("noise", "gaussian").unwrap();
        c.set("noise_magnitude", "0.01").unwrap();
        c.set("noise_seed", "3").unwrap();
        c.set("plan_delay_steps", "2").unwrap();
        c.set("plan_loss", "0.25").unwrap();
        c.set("network_seed", "4").unwrap();
        c.set("missing_plan", "hold").unwrap();
        c.validate().unwrap();
        assert!(c.imperfect_network());
        assert_eq!(c.missing_plan, MissingPlan::Hold);
        assert_eq!(c.disturbance, Disturbance::Gust);
        assert_eq!(c.noise, Noise::Gaussian);
        let back = Config::from_toml_str(&c.to_toml_string(), "t").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_robustness_values_are_refused_naming_them() {
        for (k, v) in [
            ("disturbance_magnitude", "-0.1"),
            ("disturbance_magnitude", "inf"),
            ("noise_magnitude", "NaN"),
            ("gust_mean_s", "0"),
            ("plan_loss", "1"),
            ("plan_loss", "-0.1"),
            ("plan_delay_steps", "51"),
        ] {
            let mut c = Config::default();
            c.set(k, v).unwrap();
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(k) && e.contains(v), "{k}={v}: {e}");
        }
        let e = Config::default()
            .set("disturbance", "storm")
            .unwrap_err()
            .to_string();
        assert!(e.contains("storm") && e.contains("gust"), "{e}");
        let mut c = Config::default();
        c.set("plan_loss", "0.1").unwrap();
        c.set("strategy", "dclf").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("dclf") && e.contains("plan_loss"), "{e}");
    }

    #[test]
    fn obstacles_parse_round_trip_and_bad_ones_are_named() {
        let text = "[[obstacle]]\ncentre = [0.5, 0.5, 0.5]\nradius = 0.4\n\n\
                    [[obstacle]]\ncentre = [-2.0, 0.0, 0.0]\nradius = 0.3\nvelocity = [0.05, 0.0, 0.0]\n\n\
                    [[obstacle]]\ncentre = [0.0, 2.0, 0.0]\nradius = 0.2\nwaypoints = [[1.0, 2.0, 0.0], [1.0, 3.0, 0.0]]\nspeed = 0.02\n";
        let c = Config::from_toml_str(text, "o.toml").unwrap();
        c.validate().unwrap();
        assert_eq!(c.obstacles.len(), 3);
        assert_eq!(c.obstacles[1].velocity, [0.05, 0.0, 0.0]);
        let back = Config::from_toml_str(&c.to_toml_string(), "t").unwrap();
        assert_eq!(back, c);
        assert!(!Config::default().to_toml_string().contains("obstacle"));
        let bad = |edit: &dyn Fn(&mut Obstacle), needle: &str| {
            let mut c = c.clone();
            edit(&mut c.obstacles[1]);
            let e = c.validate().unwrap_err().to_string();
            assert!(
                e.contains("obstacle[1]") && e.contains(needle),
                "{needle}: {e}"
            );
        };
        bad(&|o| o.radius = -0.5, "-0.5");
        bad(&|o| o.radius = f64::NAN, "NaN");
        bad(&|o| o.centre[2] = f64::INFINITY, "inf");
        bad(&|o| o.waypoints = vec![[1.0, 1.0, 1.0]], "velocity");
        bad(
            &|o| {
                o.velocity = [0.0; 3];
                o.waypoints = vec![[1.0, 1.0, 1.0]];
            },
            "speed",
        );
        let mut cs = c.clone();
        cs.strategy = Strategy::Csmpc;
        let e = cs.validate().unwrap_err().to_string();
        assert!(e.contains("csmpc") && e.contains("obstacle"), "{e}");
        let mut many = c.clone();
        many.obstacles = vec![c.obstacles[0].clone(); MAX_OBSTACLES + 1];
        assert!(many
            .validate()
            .unwrap_err()
            .to_string()
            .contains("obstacle"));
        let e = Config::from_toml_str(
            "[[obstacle]]\ncentre = [0.0, 0.0, 0.0]\nradius = 1.0\nspin = 2\n",
            "o.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("spin"), "{e}");
    }
}
