//! The step's dependency graph as a wake-up schedule (SPEC §3, Fig. 2).
//!
//! Agent i must wait for the plans of `D_i = { j in C_i : rank(j) > rank(i),
//! j not failed }` ([`Controller::dependencies`]). The graph is acyclic
//! (ranks are strict), so every agent gets a **level**
//!
//! ```text
//! level(i) = 0                              if D_i is empty
//!          = 1 + max_{j in D_i} level(j)    otherwise
//! ```
//!
//! and the step's critical path is `levels` hops long. The schedule says who
//! wakes whom so that each agent is woken about once per step: agent i is
//! woken by its **wakers**, the members of `D_i` that are not ancestors of
//! another member of `D_i` (the transitive reduction of the graph). Any
//! other member of `D_i` is an ancestor of a waker, so it has published
//! before that waker could solve; when the last waker has published, all of
//! `D_i` has. An agent that no active agent waits for is a **sink** and
//! wakes the coordinator; once every sink has published, every agent has
//! (each non-sink is an ancestor of a sink).
//!
//! Each agent also gets a **height**, the number of hops of the longest
//! chain of active agents waiting on it, directly or not:
//!
//! ```text
//! height(j) = 0                                        if no active agent waits for j
//!           = 1 + max_{i active, j in D_i} height(i)   otherwise
//! ```
//!
//! so `j in D_i` implies `height(j) > height(i)`, and the agents with the
//! largest height start the step's critical path (its first agent has
//! height `levels - 1`). `swarm_sched` turns heights into real-time
//! priorities: among the agents ready to run, the kernel then runs the one
//! with the most work still waiting on it first.
//!
//! The schedule only decides wake-ups (and priorities). Correctness never rests on it: an
//! agent always re-checks all of `D_i` before it solves, so a spurious or
//! early wake-up costs one more wait, never a wrong plan.

use crate::cluster::solve_sequence;
use crate::{Controller, StepView};

/// Who waits for whom, and who wakes whom, in one step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Schedule {
    /// `deps[i]`: the members agent i waits for (empty for failed agents'
    /// dependents too: failed agents are waited for by no one).
    pub deps: Vec<Vec<usize>>,
    /// Dependency level of each agent (0 for failed agents).
    pub level: Vec<usize>,
    /// Height of each agent: the longest chain of active agents waiting on
    /// it (0 for sinks and failed agents).
    pub height: Vec<usize>,
    /// `wakes[j]`: the agents j wakes once it has published (ascending).
    pub wakes: Vec<Vec<usize>>,
    /// `wakes_coordinator[j]`: j is a sink (no active agent waits for it),
    /// or failed (its plan, if it sends one, means it rejoined).
    pub wakes_coordinator: Vec<bool>,
    /// Number of levels among the active agents (0 when none is active).
    pub levels: usize,
    /// `serial[i]`: agent i's level and the level below it together hold
    /// at most `cores` active agents — a narrow stretch of the graph, where
    /// the agents solving and the agents next can all be on a core at once,
    /// so the next ones may busy-wait instead of blocking.
    pub serial: Vec<bool>,
}

impl Schedule {
    /// The schedule of the step described by `view`, for a machine with
    /// `cores` cores (it only decides [`Schedule::serial`]).
    pub fn new(ctl: &Controller, view: &StepView, cores: usize) -> Schedule {
        let n = view.states.len();
        let deps = ctl.all_dependencies(view);
        let mut level = vec![0usize; n];
        // Dependencies first (decreasing rank), computed once for the three passes.
        let order = solve_sequence(view.ranks);
        for &i in &order {
            if !view.failed[i] {
                level[i] = deps[i].iter().map(|&j| level[j] + 1).max().unwrap_or(0);
            }
        }
        let mut height = vec![0usize; n];
        for &i in order.iter().rev() {
            if !view.failed[i] {
                for &j in &deps[i] {
                    height[j] = height[j].max(height[i] + 1);
                }
            }
        }
        // Ancestor sets as bitsets, built in solve order (dependencies first).
        let words = n.div_ceil(64);
        let bit = |set: &[u64], j: usize| set[j / 64] >> (j % 64) & 1 == 1;
        let mut ancestors: Vec<Vec<u64>> = vec![vec![0u64; words]; n];
        for &i in &order {
            let mut a = vec![0u64; words];
            for &j in &deps[i] {
                a[j / 64] |= 1u64 << (j % 64);
                for (w, &x) in a.iter_mut().zip(&ancestors[j]) {
                    *w |= x;
                }
            }
            ancestors[i] = a;
        }
        let mut wakes: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut has_dependent = vec![false; n];
        for (i, deps_i) in deps.iter().enumerate() {
            for &j in deps_i {
                if !view.failed[i] {
                    has_dependent[j] = true;
                }
                // j is redundant when another member i waits for descends from it.
                let implied = deps_i.iter().any(|&m| m != j && bit(&ancestors[m], j));
                // A failed agent may still be alive (slow, restarted): every
                // member it waits for wakes it, so it can rejoin at once.
                if view.failed[i] || !implied {
                    wakes[j].push(i);
                }
            }
        }
        let wakes_coordinator = (0..n)
            .map(|j| view.failed[j] || !has_dependent[j])
            .collect();
        let levels = (0..n)
            .filter(|&i| !view.failed[i])
            .map(|i| level[i] + 1)
            .max()
            .unwrap_or(0);
        let mut width = vec![0usize; levels];
        for i in (0..n).filter(|&i| !view.failed[i]) {
            width[level[i]] += 1;
        }
        let serial = (0..n)
            .map(|i| {
                !view.failed[i] && level[i] > 0 && width[level[i]] + width[level[i] - 1] <= cores
            })
            .collect();
        Schedule {
            deps,
            level,
            height,
            wakes,
            wakes_coordinator,
            levels,
            serial,
        }
    }

    /// The step's critical path under per-agent times `weight(i)`: the
    /// largest sum of weights along a chain of active agents, each waiting
    /// for the next (`L` in `swarm_sched`'s bound `max(W / c, L)`).
    pub fn critical_path(&self, failed: &[bool], weight: impl Fn(usize) -> f64) -> f64 {
        let n = self.level.len();
        let mut order: Vec<usize> = (0..n).filter(|&i| !failed[i]).collect();
        order.sort_by_key(|&i| self.level[i]);
        let mut done = vec![0.0f64; n];
        let mut longest = 0.0f64;
        for i in order {
            let before = self.deps[i].iter().map(|&j| done[j]).fold(0.0, f64::max);
            done[i] = before + weight(i);
            longest = longest.max(done[i]);
        }
        longest
    }

    /// The active agents that wait for no one: the coordinator wakes them.
    pub fn first_level(&self, failed: &[bool]) -> Vec<usize> {
        (0..self.level.len())
            .filter(|&i| !failed[i] && self.deps[i].is_empty())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_config::{Config, Strategy};
    use swarm_model::State;

    fn line(n: usize, spacing: f64) -> Vec<State> {
        (0..n)
            .map(|i| [i as f64 * spacing, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect()
    }

    /// The schedule of a step, already checked against the invariants.
    fn schedule(states: &[State], failed: &[bool], cfg: &Config) -> Schedule {
        let ctl = Controller::new(cfg);
        let ranks = ctl.ranks(states);
        let previous = vec![Vec::new(); states.len()];
        let view = StepView {
            step: 0,
            states,
            ranks: &ranks,
            failed,
            previous: &previous,
        };
        let s = Schedule::new(&ctl, &view, 2);
        check(&s, failed);
        s
    }

    fn is_ancestor(s: &Schedule, a: usize, of: usize) -> bool {
        let mut seen = vec![false; s.deps.len()];
        let mut stack = s.deps[of].clone();
        while let Some(d) = stack.pop() {
            if d == a {
                return true;
            }
            if !seen[d] {
                seen[d] = true;
                stack.extend_from_slice(&s.deps[d]);
            }
        }
        false
    }

    /// Check the invariants of the module doc on a schedule.
    fn check(s: &Schedule, failed: &[bool]) {
        let n = s.level.len();
        for i in (0..n).filter(|&i| !failed[i]) {
            for &j in &s.deps[i] {
                assert!(
                    s.level[j] < s.level[i],
                    "dep {j} of {i} not on a lower level"
                );
            }
            if !s.deps[i].is_empty() {
                let wakers: Vec<usize> = (0..n).filter(|&j| s.wakes[j].contains(&i)).collect();
                assert!(!wakers.is_empty(), "agent {i} is woken by no one");
                assert!(wakers.iter().all(|j| s.deps[i].contains(j)));
                // Every member i waits for is a waker or an ancestor of one,
                // so the last waker to publish implies all have published.
                for &j in &s.deps[i] {
                    assert!(
                        wakers.contains(&j) || wakers.iter().any(|&w| is_ancestor(s, j, w)),
                        "dep {j} of {i} can finish after every waker"
                    );
                }
            }
        }
        // Every active agent is a sink or an ancestor of one.
        for j in (0..n).filter(|&j| !failed[j]) {
            let dependents = (0..n).any(|i| !failed[i] && s.deps[i].contains(&j));
            assert_eq!(s.wakes_coordinator[j], !dependents, "agent {j}");
        }
        // Heights, from the definition: a member is higher than every active
        // agent waiting for it, and tight (some dependent is exactly one
        // lower); sinks and failed agents are 0; the critical path starts at
        // height levels - 1.
        for j in 0..n {
            let below = (0..n)
                .filter(|&i| !failed[i] && s.deps[i].contains(&j))
                .map(|i| s.height[i] + 1)
                .max();
            let want = if failed[j] { 0 } else { below.unwrap_or(0) };
            assert_eq!(s.height[j], want, "height of {j}");
        }
        let top = (0..n)
            .filter(|&i| !failed[i])
            .map(|i| s.height[i] + 1)
            .max();
        assert_eq!(top.unwrap_or(0), s.levels, "the longest chain");
    }

    #[test]
    fn chain_has_one_level_per_agent_and_one_sink() {
        // Spacing 0.4 m with r_cl 0.9 m: every agent sees its two neighbours each
        // side, ranks descend by index, so agent i waits for i+1 and i+2.
        let cfg = Config::default();
        let states = line(5, 0.4);
        let failed = vec![false; 5];
        let s = schedule(&states, &failed, &cfg);
        assert_eq!(s.levels, 5);
        assert_eq!(s.level, vec![4, 3, 2, 1, 0]);
        assert_eq!(s.height, vec![0, 1, 2, 3, 4]);
        // One chain: the critical path is every agent's time.
        assert_eq!(s.critical_path(&failed, |i| (i + 1) as f64), 15.0);
        assert_eq!(s.wakes[4], vec![3]);
        assert_eq!(s.wakes[1], vec![0]);
        assert_eq!(s.wakes_coordinator, vec![true, false, false, false, false]);
        assert_eq!(s.first_level(&failed), vec![4]);
        assert_eq!(s.serial, vec![true, true, true, true, false]);
    }

    #[test]
    fn separated_agents_are_all_level_zero_sinks() {
        let cfg = Config::default();
        let states = line(4, 10.0);
        let failed = vec![false; 4];
        let s = schedule(&states, &failed, &cfg);
        assert_eq!(s.levels, 1);
        assert!(s.wakes.iter().all(Vec::is_empty));
        assert!(s.wakes_coordinator.iter().all(|&w| w));
        assert_eq!(s.first_level(&failed), vec![0, 1, 2, 3]);
        assert!(s.serial.iter().all(|&x| !x));
        // No chains: the slowest agent alone.
        assert_eq!(s.critical_path(&failed, |i| [3.0, 7.0, 1.0, 2.0][i]), 7.0);
    }

    #[test]
    fn failed_agents_are_waited_for_by_no_one_but_woken_and_report() {
        let cfg = Config::default();
        let states = line(5, 0.4);
        let failed = vec![false, false, true, false, false];
        let s = schedule(&states, &failed, &cfg);
        assert!(s.deps.iter().all(|d| !d.contains(&2)));
        assert!(s.wakes_coordinator[2]);
        // Agent 2's own members (3, 4) wake it so it can rejoin quickly.
        assert!(s.wakes[3].contains(&2) && s.wakes[4].contains(&2));
        assert!(!s.first_level(&failed).contains(&2));
        // The failed agent counts for nothing: the chain 4-3-1-0 goes round it.
        let w = |i: usize| [1.0, 2.0, 100.0, 4.0, 8.0][i];
        assert_eq!(s.critical_path(&failed, w), 15.0);
    }

    #[test]
    fn dclf_waits_for_no_one() {
        let cfg = Config {
            strategy: Strategy::Dclf,
            ..Config::default()
        };
        let states = line(5, 0.4);
        let failed = vec![false; 5];
        let s = schedule(&states, &failed, &cfg);
        assert_eq!(s.levels, 1);
        assert_eq!(s.first_level(&failed).len(), 5);
    }

    #[test]
    fn random_swarms_satisfy_the_invariants() {
        let cfg = Config::default();
        let mut next = crate::testing::uniform(0x9e3779b97f4a7c15);
        for trial in 0..200 {
            let n = 2 + trial % 40;
            let side = 0.5 + 3.0 * next();
            let (states, failed) = crate::testing::random_swarm(&mut next, n, side);
            let s = schedule(&states, &failed, &cfg);
            // The wake sets are exactly the transitive reduction, by brute
            // force: i is woken by j when j is a member it waits for that no
            // other such member descends from (or i has failed).
            for j in 0..n {
                let want: Vec<usize> = (0..n)
                    .filter(|&i| {
                        s.deps[i].contains(&j)
                            && (failed[i]
                                || !s.deps[i].iter().any(|&m| m != j && is_ancestor(&s, j, m)))
                    })
                    .collect();
                assert_eq!(s.wakes[j], want, "trial {trial}, wakes of {j}");
            }
        }
    }
}
