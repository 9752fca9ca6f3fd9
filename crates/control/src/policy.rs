//! Switching policies (paper §IV.1): which mode sequences a solver may pick.
//!
//! A policy restricts the sequence set `W` (|W| = 13^N) to a subset `F`.
//! It is stated as a one-method rule on prefixes, [`SwitchingPolicy::allows`],
//! so the exhaustive enumerator and the tree search visit the very same set
//! in the same (lexicographic) order.

use swarm_config::Policy;
use swarm_model::Mode;

/// Modes of the non-holonomic policy: hold, +-forward, +-vertical, +-yaw.
pub const NONHOLONOMIC_MODES: [u8; 7] = [1, 2, 4, 7, 8, 10, 13];

/// A rule deciding which mode may follow a prefix of a sequence.
pub trait SwitchingPolicy {
    /// May `next` follow `prefix` (the modes already chosen, first step first)?
    fn allows(&self, prefix: &[Mode], next: Mode) -> bool;
}

impl SwitchingPolicy for Policy {
    fn allows(&self, prefix: &[Mode], next: Mode) -> bool {
        match self {
            Policy::Full => true,
            Policy::Constant => prefix.first().is_none_or(|&m| m == next),
            Policy::SingleSwitch => {
                let switched = prefix.windows(2).any(|w| w[0] != w[1]);
                !switched || prefix.last() == Some(&next)
            }
            Policy::Nonholonomic => NONHOLONOMIC_MODES.contains(&next.index()),
        }
    }
}

/// Every sequence of length `horizon` the policy admits, in lexicographic order.
/// Meant for tests and small horizons (it allocates 13^N sequences at most).
pub fn sequences(policy: &dyn SwitchingPolicy, horizon: usize) -> Vec<Vec<Mode>> {
    let mut out = Vec::new();
    let mut prefix = Vec::with_capacity(horizon);
    fn rec(p: &dyn SwitchingPolicy, h: usize, prefix: &mut Vec<Mode>, out: &mut Vec<Vec<Mode>>) {
        if prefix.len() == h {
            out.push(prefix.clone());
            return;
        }
        for m in Mode::ALL {
            if p.allows(prefix, m) {
                prefix.push(m);
                rec(p, h, prefix, out);
                prefix.pop();
            }
        }
    }
    rec(policy, horizon, &mut prefix, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_sizes() {
        for n in 1..=3usize {
            assert_eq!(sequences(&Policy::Full, n).len(), 13usize.pow(n as u32));
            assert_eq!(sequences(&Policy::Constant, n).len(), 13);
            assert_eq!(
                sequences(&Policy::Nonholonomic, n).len(),
                7usize.pow(n as u32)
            );
            // 13 constant + switch after step s (s = 1..n-1): 13*12 each.
            assert_eq!(
                sequences(&Policy::SingleSwitch, n).len(),
                13 + (n - 1) * 13 * 12
            );
        }
    }

    #[test]
    fn single_switch_has_at_most_one_change() {
        for s in sequences(&Policy::SingleSwitch, 4) {
            assert!(s.windows(2).filter(|w| w[0] != w[1]).count() <= 1, "{s:?}");
        }
    }

    #[test]
    fn sequences_are_in_lexicographic_order() {
        let s = sequences(&Policy::Full, 2);
        assert!(s.windows(2).all(|w| w[0] < w[1]));
    }
}
