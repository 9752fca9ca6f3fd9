//! The shell factor of `far_field_norm = shell` (`docs/decisions.md`,
//! "Far field: a round surface").
//!
//! Eq. 19 measures a packed swarm by its *largest* distance from the
//! barycentre, so one agent perched on the surface costs as much density
//! as a loose swarm. A pull towards the far agents (the other rules) makes
//! the swarm compact in the second-moment sense, bumps and all. The shell
//! factor pulls an agent harder the farther it sits outside the median
//! radius, so the bumps are pressed in and the bulk is pressed little:
//!
//! ```text
//! b       = (1/n) sum_j p_j                     (all agents, measured at k)
//! r_j     = |p_j - b|,   r_med = r_(floor(n/2)) (0-based rank of the sorted r_j)
//! u_i     = max(0, r_i / r_med - 1)
//! sigma_i = 1 + (u_i / SHELL_STEP)^SHELL_POWER
//! ```
//!
//! An agent 10 % outside the median radius is pulled twice as hard as one
//! inside it, 20 % outside 9 times, 30 % outside 28 times. `sigma_i`
//! multiplies the rule's far-set weight ([`crate::FarWeight::weight`]); it
//! is computed from the same measured states every agent already has, once
//! per agent and step, so both solvers see one number and no message is
//! added.
//!
//! `far_field_norm = shell-floor` (the default; `docs/decisions.md`, "A
//! swarm without an interior") corrects the rule for a swarm too small to
//! have an interior. With `F_i` agent i's far set and `pbar` its centroid,
//! when `S_i = sum_{j in F_i} |p_j - pbar|^2 < |F_i| dbar^2`:
//!
//! ```text
//! w_i's denominator   S_i  ->  |F_i| dbar^2
//! sigma_i             (r_i / r_med)^EASE_POWER   for r_i < r_med
//! ```
//!
//! Every agent of such a swarm (n = 10: ~4 far agents within a contact of
//! their centroid) is a surface agent and the optimal packing is a shell;
//! the agents inside the median radius are eased so that a perched one can
//! push in, and the tight far set no longer multiplies the pull. Where
//! `S_i >= |F_i| dbar^2` (every agent of a packed swarm from n = 30 on)
//! the weight is `shell`'s, bit for bit.

use std::cell::RefCell;
use swarm_model::{position, State};

/// The fraction outside the median radius at which the shell factor is 2.
pub const SHELL_STEP: f64 = 0.1;
/// The power of the shell factor's growth.
pub const SHELL_POWER: i32 = 3;
/// `shell-floor`: the power of the easing of an agent inside the median
/// radius of a swarm without an interior ([`ease_factor`]).
pub const EASE_POWER: i32 = 3;

/// `sigma(u) = 1 + (max(0, u) / SHELL_STEP)^SHELL_POWER`.
pub fn shell_factor(excess: f64) -> f64 {
    1.0 + (excess.max(0.0) / SHELL_STEP).powi(SHELL_POWER)
}

fn barycentre(states: &[State]) -> [f64; 3] {
    let mut b = [0.0; 3];
    for x in states {
        let p = position(x);
        for (s, v) in b.iter_mut().zip(p) {
            *s += v;
        }
    }
    let n = states.len().max(1) as f64;
    b.map(|v| v / n)
}

fn radii_into(states: &[State], out: &mut Vec<f64>) {
    let b = barycentre(states);
    out.clear();
    out.extend(
        states
            .iter()
            .map(|x| swarm_model::distance(&position(x), &b)),
    );
}

/// The median radius `r_med` of `radii` (reordered in place).
fn median_of(radii: &mut [f64]) -> f64 {
    if radii.is_empty() {
        return 0.0;
    }
    let k = radii.len() / 2;
    *radii.select_nth_unstable_by(k, f64::total_cmp).1
}

/// `r / r_med`, 1 when the median radius is 0 (all agents at one point).
fn ratio(r: f64, r_med: f64) -> f64 {
    if r_med > 0.0 {
        r / r_med
    } else {
        1.0
    }
}

/// `u = max(0, ratio - 1)`: the excess over the median radius.
pub fn excess_of_ratio(ratio: f64) -> f64 {
    (ratio - 1.0).max(0.0)
}

/// `(min(1, max(0, ratio)))^EASE_POWER`: `shell-floor`'s factor for an
/// agent inside the median radius of a swarm without an interior.
pub fn ease_factor(ratio: f64) -> f64 {
    ratio.clamp(0.0, 1.0).powi(EASE_POWER)
}

/// `|p_i - b| / r_med` of every agent at a measured state.
pub fn ratios(states: &[State]) -> Vec<f64> {
    let mut radii = Vec::with_capacity(states.len());
    radii_into(states, &mut radii);
    let mut sorted = radii.clone();
    let r_med = median_of(&mut sorted);
    radii.iter().map(|&r| ratio(r, r_med)).collect()
}

/// `u_i` of every agent at a measured state.
pub fn excesses(states: &[State]) -> Vec<f64> {
    ratios(states).into_iter().map(excess_of_ratio).collect()
}

thread_local! {
    static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// `|p_i - b| / r_med` of agent i alone (the same number [`ratios`] gives
/// it; 1 for an agent not in `states`), without an n-sized allocation per
/// agent and step.
pub fn ratio_of(states: &[State], i: usize) -> f64 {
    SCRATCH.with(|s| {
        let mut radii = s.borrow_mut();
        radii_into(states, &mut radii);
        let Some(&r_i) = radii.get(i) else {
            return 1.0;
        };
        let r_med = median_of(&mut radii);
        ratio(r_i, r_med)
    })
}

/// `u_i` of agent i alone (the same number [`excesses`] gives it).
pub fn excess_of(states: &[State], i: usize) -> f64 {
    excess_of_ratio(ratio_of(states, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p: [f64; 3]) -> State {
        [p[0], p[1], p[2], 0.0, 0.0, 0.0]
    }

    #[test]
    fn the_factor_doubles_at_one_step_and_is_one_inside() {
        assert_eq!(shell_factor(-0.3), 1.0);
        assert_eq!(shell_factor(0.0), 1.0);
        assert!((shell_factor(0.1) - 2.0).abs() < 1e-12);
        assert!((shell_factor(0.2) - 9.0).abs() < 1e-12);
        assert!((shell_factor(0.3) - 28.0).abs() < 1e-9);
    }

    /// Five agents on a line at 0, 1, 2, 3, 10: barycentre 3.2, radii
    /// 3.2, 2.2, 1.2, 0.2, 6.8, median (rank 2 of 0..4) 2.2.
    #[test]
    fn excess_is_measured_from_the_median_radius() {
        let states: Vec<State> = [0.0, 1.0, 2.0, 3.0, 10.0]
            .iter()
            .map(|&x| at([x, 0.0, 0.0]))
            .collect();
        let u = excesses(&states);
        let want = [3.2 / 2.2 - 1.0, 0.0, 0.0, 0.0, 6.8 / 2.2 - 1.0];
        for i in 0..5 {
            assert!(
                (u[i] - want[i]).abs() < 1e-12,
                "agent {i}: {} vs {}",
                u[i],
                want[i]
            );
            assert_eq!(excess_of(&states, i).to_bits(), u[i].to_bits(), "agent {i}");
        }
    }

    #[test]
    fn the_easing_is_the_ratio_cubed_and_at_most_one() {
        assert_eq!(ease_factor(0.5), 0.125);
        assert_eq!(ease_factor(1.0), 1.0);
        assert_eq!(ease_factor(1.7), 1.0);
        assert_eq!(ease_factor(-0.2), 0.0);
    }

    #[test]
    fn one_agents_ratio_is_the_swarms() {
        let states: Vec<State> = [0.0, 1.0, 2.0, 3.0, 10.0]
            .iter()
            .map(|&x| at([x, 0.5 * x, 0.0]))
            .collect();
        let r = ratios(&states);
        for (i, ri) in r.iter().enumerate() {
            assert_eq!(ratio_of(&states, i).to_bits(), ri.to_bits(), "agent {i}");
        }
        assert!((r[4] - 6.8 / 2.2).abs() < 1e-12 && (r[3] - 0.2 / 2.2).abs() < 1e-12);
        assert_eq!(ratio_of(&states, 9), 1.0);
    }

    #[test]
    fn degenerate_swarms_have_no_excess() {
        assert!(excesses(&[]).is_empty());
        let one = [at([1.0, 2.0, 3.0])];
        assert_eq!(excesses(&one), vec![0.0]);
        let same = [at([1.0; 3]), at([1.0; 3])];
        assert_eq!(excesses(&same), vec![0.0, 0.0]);
        assert_eq!(excess_of(&same, 5), 0.0);
    }
}
