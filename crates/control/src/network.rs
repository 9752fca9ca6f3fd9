//! An imperfect network between the agents (issue 20; `docs/robustness.md`):
//! every plan an agent publishes reaches the others `plan_delay_steps`
//! late, or never (with probability `plan_loss`, drawn per sender and step,
//! so every receiver loses the same plans).
//!
//! The rule is applied at the receiver, the same way in `swarm sim` and in
//! the agent processes (the transport itself stays reliable):
//!
//! * an earlier-solving member's plan for this step is used only when it is
//!   on time ([`Network::on_time`]: no delay and not lost); otherwise the
//!   `missing_plan` rule stands in for it ([`Network::stand_in`]): its
//!   newest delivered plan shifted to this step, then hold (`shifted`), or
//!   hold (`hold`);
//! * every agent's "previous plan" (the one the `lower_index = shifted-plan`
//!   assumption and the `shifted` rule roll out) is its newest *delivered*
//!   plan ([`Delivered`]), which the coordinator keeps and broadcasts in the
//!   slot of the previous plan (`last_modes`, `docs/message-contract.md`),
//!   shifted so that dropping one more mode lands on this step.
//!
//! With `plan_delay_steps = 0` and `plan_loss = 0` (the default) there is no
//! [`Network`] at all and nothing changes.

use std::collections::VecDeque;

use crate::assemble::StepView;
use swarm_config::{Config, MissingPlan};
use swarm_model::{Mode, ModelParams};

/// SplitMix64's finaliser: a bijection of u64 with good avalanche.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A hash of a tuple of words (order matters): the project's stateless
/// source of seeded randomness (disturbances, noise, losses), so two
/// execution paths draw the same numbers in whatever order they ask.
#[inline]
pub fn hash(words: &[u64]) -> u64 {
    words.iter().fold(0x243f_6a88_85a3_08d3, |h, &w| mix(h ^ w))
}

/// A uniform number in [0, 1) from a hash (its top 53 bits).
#[inline]
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

const STREAM_LOSS: u64 = 0x6c6f_7373_6573_3031;

/// The network's rule (present only when it is imperfect).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Network {
    /// Steps a plan is late.
    pub delay: u64,
    /// Probability a plan is lost.
    pub loss: f64,
    /// What stands in for a missing plan.
    pub missing: MissingPlan,
    seed: u64,
}

impl Network {
    /// The network of `cfg`; `None` when it is perfect (the default).
    pub fn new(cfg: &Config) -> Option<Network> {
        cfg.imperfect_network().then(|| Network {
            delay: cfg.plan_delay_steps as u64,
            loss: cfg.plan_loss,
            missing: cfg.missing_plan,
            seed: hash(&[cfg.seed, cfg.network_seed]),
        })
    }

    /// Whether the plan `sender` publishes at `step` is lost (for everyone).
    pub fn lost(&self, sender: usize, step: u64) -> bool {
        self.loss > 0.0 && unit(hash(&[self.seed, STREAM_LOSS, sender as u64, step])) < self.loss
    }

    /// Whether `sender`'s plan of step k reaches the others within step k.
    pub fn on_time(&self, sender: usize, k: u64) -> bool {
        self.delay == 0 && !self.lost(sender, k)
    }

    /// The stand-in for member j's missing plan in a problem of `view`:
    /// appends its predicted positions to the empty `out` and returns true,
    /// or returns false (hold: the builder holds j still).
    pub fn stand_in(
        &self,
        view: &StepView,
        j: usize,
        model: &ModelParams,
        horizon: usize,
        out: &mut Vec<[f64; 3]>,
    ) -> bool {
        match self.missing {
            MissingPlan::Hold => false,
            // The same roll-out as `lower_index = shifted-plan`.
            MissingPlan::Shifted => crate::assemble::shifted_into(view, j, model, horizon, out),
        }
    }
}

/// Every agent's newest plans as the network delivers them (kept by the
/// coordinator and by `swarm sim`).
#[derive(Clone, Debug)]
pub struct Delivered {
    net: Network,
    horizon: usize,
    /// Per agent: (step, modes) of its recent plans that were not lost, oldest first.
    plans: Vec<VecDeque<(u64, Vec<Mode>)>>,
}

impl Delivered {
    /// For `n` agents with plans of `horizon` modes.
    pub fn new(net: Network, n: usize, horizon: usize) -> Delivered {
        Delivered {
            net,
            horizon,
            plans: vec![VecDeque::new(); n],
        }
    }

    /// `agent` published `modes` at `step` (steps in increasing order).
    pub fn record(&mut self, agent: usize, step: u64, modes: &[Mode]) {
        if self.net.lost(agent, step) {
            return;
        }
        let Some(q) = self.plans.get_mut(agent) else {
            return;
        };
        q.push_back((step, modes.to_vec()));
        // At step k the plans of k - max(d, 1) + 1 .. k - 1 are not yet
        // delivered: at most max(d, 1) - 1 of them, then the newest
        // delivered one; older ones are never needed again.
        let keep = self.net.delay.max(1) as usize + 1;
        while q.len() > keep {
            q.pop_front();
        }
    }

    /// `agent`'s newest plan delivered by step k (published at s <= k -
    /// max(d, 1)), as the "previous plan" of step k: its modes from age - 1
    /// on (age = k - s), padded with hold to the horizon, so that the
    /// shifted roll-out (drop one, then hold) starts at step k. Empty when
    /// none was delivered yet.
    pub fn previous_into(&self, agent: usize, k: u64, out: &mut Vec<Mode>) {
        out.clear();
        let lag = self.net.delay.max(1);
        let Some(q) = self.plans.get(agent) else {
            return;
        };
        let Some((s, modes)) = q.iter().rev().find(|(s, _)| s + lag <= k) else {
            return;
        };
        let age = (k - s) as usize;
        out.extend(modes.iter().skip(age - 1).take(self.horizon).copied());
        out.resize(self.horizon, Mode::HOLD);
    }

    /// [`Self::previous_into`] for every agent.
    pub fn previous_all(&self, k: u64, out: &mut Vec<Vec<Mode>>) {
        out.resize_with(self.plans.len(), Vec::new);
        for (a, o) in out.iter_mut().enumerate() {
            self.previous_into(a, k, o);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(delay: usize, loss: f64) -> Network {
        let c = Config {
            plan_delay_steps: delay,
            plan_loss: loss,
            ..Config::default()
        };
        c.validate().unwrap();
        Network::new(&c).unwrap()
    }

    fn modes(v: &[u8]) -> Vec<Mode> {
        v.iter().filter_map(|&m| Mode::new(m)).collect()
    }

    #[test]
    fn a_perfect_network_is_no_network() {
        assert!(Network::new(&Config::default()).is_none());
    }

    #[test]
    fn losses_follow_their_probability_and_are_per_sender_and_step() {
        let n = net(0, 0.3);
        let lost = (0..20_000).filter(|&k| n.lost(3, k)).count() as f64 / 20_000.0;
        assert!((lost - 0.3).abs() < 0.02, "{lost}");
        assert_eq!(n.lost(3, 17), n.lost(3, 17));
        let differ = (0..200).filter(|&k| n.lost(3, k) != n.lost(4, k)).count();
        assert!(differ > 40, "senders share their losses: {differ}");
        assert!(!net(2, 0.0).lost(1, 5));
        assert!(!net(2, 0.0).on_time(1, 5));
        assert!(net(0, 1e-9).on_time(1, 5));
    }

    #[test]
    fn the_previous_plan_is_the_newest_delivered_one_shifted_to_now() {
        let mut d = Delivered::new(net(2, 0.0), 1, 3);
        let mut out = Vec::new();
        d.previous_into(0, 5, &mut out);
        assert!(out.is_empty());
        d.record(0, 3, &modes(&[2, 3, 4]));
        d.record(0, 4, &modes(&[5, 6, 7]));
        // At step 5 the plan of 3 is delivered (4 is not yet): age 2, so
        // its modes from index 1 on, padded.
        d.previous_into(0, 5, &mut out);
        assert_eq!(out, modes(&[3, 4, 1]));
        // At step 6 the plan of 4 is the newest delivered, age 2.
        d.previous_into(0, 6, &mut out);
        assert_eq!(out, modes(&[6, 7, 1]));
        // Far later: all hold.
        d.previous_into(0, 60, &mut out);
        assert_eq!(out, modes(&[1, 1, 1]));
        // Without delay, the newest plan not lost before k, asked step by
        // step as the run does (old plans are dropped).
        let mut d = Delivered::new(net(0, 0.5), 1, 3);
        let mut newest: Option<u64> = None;
        let mut shifted = 0;
        for k in 0..60u64 {
            d.previous_into(0, k, &mut out);
            match newest {
                None => assert!(out.is_empty()),
                Some(s) => {
                    let m: Vec<u8> = [2u8, 3, 4].into_iter().chain([1; 80]).collect();
                    let age = (k - s) as usize;
                    assert_eq!(out, modes(&m[age - 1..age + 2]), "k {k}");
                    shifted += usize::from(age > 1);
                }
            }
            d.record(0, k, &modes(&[2, 3, 4]));
            if !d.net.lost(0, k) {
                newest = Some(k);
            }
        }
        assert!(shifted > 5, "losses never made a plan stale");
    }
}
