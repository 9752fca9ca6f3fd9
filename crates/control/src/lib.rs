//! The local switching MPC of the paper (§IV, eqs. 12-17) and the dCLF
//! baseline (Remark 3.1).
//!
//! At step k agent i solves
//!
//! ```text
//! min_{s in F}  J_i(s) = sum_{t=1..N} [ sum_{j in C_i} V(|p_t - q_{j,t}|) + w sum_{j not in C_i} V(|p_t - p_j(k)|) ]
//! s.t.          x_t = x_{t-1} + T f(x_{t-1}, u(sigma_t))                       (eq. 8)
//!               |p_t - q_{j,t}| > dlow  for j in C_i,  angle bounds             (eq. 17)
//! ```
//!
//! with `C_i` the cluster of eq. 12, `V` the CLF pair term of eqs. 6-7, `F`
//! the policy's sequence set (§IV.1), and `q_{j,t}` member j's published plan
//! when j solves earlier (rank order, Fig. 2) or the lower-index assumption
//! otherwise. The far field (`w > 0`, SPEC §3) makes `J_i` agent i's share
//! of the centralised cost of eq. 9; `far_field = none` gives the literal
//! eq. 15. dCLF is the same cost with `N = 1` and every member held still.
//!
//! Two solvers return the same plan: [`solve_exhaustive`] (reference) and
//! [`solve_fast`] (tree search with exact pruning). A solve never fails: an
//! infeasible problem yields the fallback plan with
//! [`SolveStatus::InfeasibleFallback`].

pub mod assemble;
pub mod cluster;
pub mod exhaustive;
pub mod fast;
pub mod network;
pub mod policy;
pub mod problem;
pub mod schedule;
pub mod shell;

pub use assemble::{model_params, shifted_into, Controller, StepView};
pub use cluster::Ranker;
pub use exhaustive::{fallback, solve_exhaustive};
pub use fast::{solve_fast, solve_fast_with_stats, SearchStats};
pub use network::{Delivered, Network};
pub use policy::SwitchingPolicy;
pub use problem::{
    depth_kappa, exact_far_field, FarFieldSummary, FarMoments, FarWeight, LocalProblem,
    NeighbourTrack, ObstacleState, ObstacleTrack, Plan, PlanRecord, ProblemDump, ProblemError,
    DEPTH_KAPPA_FAR0, DEPTH_KAPPA_SLOPE, DUMP_FORMAT, RADIAL_CORE_KAPPA, RHO2_CAP,
};
pub use schedule::Schedule;
pub use shell::{shell_factor, SHELL_POWER, SHELL_STEP};
pub use swarm_clf::SolveStatus;

/// Helpers shared by the unit tests of this crate.
#[cfg(test)]
pub(crate) mod testing {
    use swarm_model::State;

    /// A reproducible source of uniform numbers in [0, 1) (ChaCha8 from `seed`).
    pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        move || rand::Rng::gen::<f64>(&mut rng)
    }

    /// `n` agents at rest, uniform in a cube of side `side`, each failed
    /// with probability 0.1; `next` draws uniform numbers in [0, 1).
    pub(crate) fn random_swarm(
        next: &mut impl FnMut() -> f64,
        n: usize,
        side: f64,
    ) -> (Vec<State>, Vec<bool>) {
        let states = (0..n)
            .map(|_| [side * next(), side * next(), side * next(), 0.0, 0.0, 0.0])
            .collect();
        let failed = (0..n).map(|_| next() < 0.1).collect();
        (states, failed)
    }
}
