//! Clusters (eq. 12) and the order of the sequential solves (Fig. 2, Remark 4.1).
//!
//! `C_i = { j != i : d_ij(k) <= r_cl }` on the measured positions at step k.
//! Every agent computes clusters from the same broadcast state with the same
//! arithmetic (the distance is bitwise symmetric), so all agents agree on
//! them. The solve order is a rank per agent: an agent solves after every
//! member of its cluster with a higher rank has published.

use swarm_config::SolveOrder;
use swarm_model::{distance, position, State};

/// Members of agent `i`'s cluster (eq. 12), ascending.
pub fn cluster(states: &[State], i: usize, r_cl: f64) -> Vec<usize> {
    let pi = position(&states[i]);
    // One allocation: collecting from a filter grew the vector 4 -> 8 -> 16
    // -> 32 (three reallocations for a packed agent's ~30 members, called
    // twice per agent-step). Capped at 64 entries (512 bytes), which keeps
    // it in glibc's per-thread cache (<= 1032 bytes); `states.len()` at
    // n = 150 did not, and cost more than the reallocations (perf).
    let mut members = Vec::with_capacity(states.len().min(64));
    members.extend((0..states.len()).filter(|&j| j != i && is_member(&pi, &states[j], r_cl)));
    members
}

/// Whether the agent in state `xj` is within `r_cl` of the position `pi`
/// (eq. 12, boundary included): the one membership test every cluster,
/// dependency set and local problem uses.
///
/// Exactly `distance(pi, xj) <= r_cl`, without the square root for pairs
/// clearly inside or outside: the square root is correctly rounded and
/// monotone, so a squared distance `s` more than a relative 1e-9 away from
/// `r_cl^2` decides the comparison the same way; only pairs within that
/// band take the square root. (The swarm's clusters, and so every
/// trajectory, are bit for bit those of the plain test.)
#[inline]
pub fn is_member(pi: &[f64; 3], xj: &State, r_cl: f64) -> bool {
    let s = swarm_model::distance_squared(pi, &position(xj));
    let r2 = r_cl * r_cl;
    if s < r2 * (1.0 - 1e-9) {
        true
    } else if s > r2 * (1.0 + 1e-9) {
        false
    } else {
        s.sqrt() <= r_cl
    }
}

/// Barycentre of the positions (summed in index order).
pub fn barycentre(states: &[State]) -> [f64; 3] {
    let mut b = [0.0; 3];
    for s in states {
        for r in 0..3 {
            b[r] += s[r];
        }
    }
    let n = states.len().max(1) as f64;
    [b[0] / n, b[1] / n, b[2] / n]
}

/// Rank of every agent: a higher rank solves earlier. Ranks are a
/// permutation of `0..n`. `Descending` is the paper's order (agent n first).
pub fn ranks(states: &[State], order: SolveOrder) -> Vec<usize> {
    let mut r = Ranker::default();
    r.ranks(states, order);
    r.rank
}

/// [`ranks`] with its buffers kept between calls (an agent ranks the whole
/// swarm every step; three n-sized allocations per step were a visible
/// share of its time at n = 150).
#[derive(Clone, Debug, Default)]
pub struct Ranker {
    by: Vec<usize>,
    dist: Vec<f64>,
    rank: Vec<usize>,
}

impl Ranker {
    /// The ranks of `states` under `order` (same values as [`ranks`]).
    pub fn ranks(&mut self, states: &[State], order: SolveOrder) -> &[usize] {
        let n = states.len();
        self.by.clear();
        self.by.extend(0..n);
        match order {
            SolveOrder::Descending => {}
            SolveOrder::Ascending => self.by.reverse(),
            SolveOrder::OutsideIn | SolveOrder::InsideOut => {
                let b = barycentre(states);
                self.dist.clear();
                self.dist
                    .extend(states.iter().map(|s| distance(&position(s), &b)));
                let d = &self.dist;
                // `by` lists agents from lowest to highest rank. Ties are
                // broken by index, so the order is total and an unstable
                // (allocation-free) sort gives the one possible result.
                self.by
                    .sort_unstable_by(|&a, &c| d[a].total_cmp(&d[c]).then(a.cmp(&c)));
                if order == SolveOrder::InsideOut {
                    self.by.reverse();
                }
            }
        }
        self.rank.clear();
        self.rank.resize(n, 0);
        for (r, &a) in self.by.iter().enumerate() {
            self.rank[a] = r;
        }
        &self.rank
    }
}

/// Agents in solve order (highest rank first).
pub fn solve_sequence(ranks: &[usize]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..ranks.len()).collect();
    order.sort_by_key(|&a| std::cmp::Reverse(ranks[a]));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `is_member` agrees with the plain `distance <= r_cl` everywhere,
    /// above all next to the boundary (offsets of a few ulps around r_cl,
    /// in every direction), for NaN positions too.
    #[test]
    fn is_member_is_exactly_the_distance_test() {
        let mut next = crate::testing::uniform(0x853c49e6748fea9b);
        let mut near = 0;
        for k in 0..200_000 {
            let r = 0.1 + 2.0 * next();
            let pi = [next() * 4.0 - 2.0, next() * 4.0 - 2.0, next() * 4.0 - 2.0];
            let dir = [next() - 0.5, next() - 0.5, next() - 0.5];
            let norm = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
            // Half the cases within a few ulps of the boundary, half anywhere.
            let len = if k % 2 == 0 {
                near += 1;
                r * (1.0 + (next() - 0.5) * 1e-15 * (k % 7) as f64)
            } else {
                3.0 * r * next()
            };
            let xj: State = [
                pi[0] + dir[0] / norm * len,
                pi[1] + dir[1] / norm * len,
                pi[2] + dir[2] / norm * len,
                0.0,
                0.0,
                0.0,
            ];
            assert_eq!(
                is_member(&pi, &xj, r),
                distance(&pi, &position(&xj)) <= r,
                "pi {pi:?} xj {xj:?} r {r}"
            );
        }
        assert!(near > 0);
        let nan = [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(!is_member(&[0.0; 3], &nan, 1.0));
    }

    #[test]
    fn cluster_uses_closed_radius() {
        let s = vec![
            [0.0; 6],
            [0.9, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.95, 0.0, 0.0, 0.0, 0.0],
        ];
        assert_eq!(cluster(&s, 0, 0.9), vec![1]);
        assert_eq!(cluster(&s, 1, 0.9), vec![0]);
        assert!(cluster(&s, 2, 0.9).is_empty());
    }

    #[test]
    fn descending_is_paper_order() {
        let s = vec![[0.0; 6]; 4];
        assert_eq!(
            solve_sequence(&ranks(&s, SolveOrder::Descending)),
            vec![3, 2, 1, 0]
        );
        assert_eq!(
            solve_sequence(&ranks(&s, SolveOrder::Ascending)),
            vec![0, 1, 2, 3]
        );
    }

    #[test]
    fn ranker_reuses_buffers_and_matches_a_stable_sort() {
        // Ties (equal distances from the barycentre) are broken by index.
        let mut s: Vec<State> = (0..40)
            .map(|i| {
                let a = i as f64 * 0.7;
                [a.cos() * (1 + i % 3) as f64, a.sin(), 0.0, 0.0, 0.0, 0.0]
            })
            .collect();
        s.push(s[3]);
        s.push(s[3]);
        let mut r = Ranker::default();
        for order in [
            SolveOrder::Descending,
            SolveOrder::Ascending,
            SolveOrder::OutsideIn,
            SolveOrder::InsideOut,
        ] {
            // Reference: the stable sort the function used before.
            let b = barycentre(&s);
            let d: Vec<f64> = s.iter().map(|x| distance(&position(x), &b)).collect();
            let mut by: Vec<usize> = (0..s.len()).collect();
            match order {
                SolveOrder::Descending => {}
                SolveOrder::Ascending => by.reverse(),
                _ => {
                    by.sort_by(|&a, &c| d[a].total_cmp(&d[c]).then(a.cmp(&c)));
                    if order == SolveOrder::InsideOut {
                        by.reverse();
                    }
                }
            }
            let mut expected = vec![0; s.len()];
            for (k, &a) in by.iter().enumerate() {
                expected[a] = k;
            }
            assert_eq!(r.ranks(&s, order), expected.as_slice(), "{order:?}");
            assert_eq!(ranks(&s, order), expected, "{order:?}");
        }
        // A smaller swarm after a larger one.
        assert_eq!(r.ranks(&s[..3], SolveOrder::Descending), &[0, 1, 2]);
    }

    #[test]
    fn outside_in_starts_farthest() {
        let s = vec![
            [0.0; 6],
            [5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ];
        let o = solve_sequence(&ranks(&s, SolveOrder::OutsideIn));
        assert_eq!(o[0], 1);
        let o = solve_sequence(&ranks(&s, SolveOrder::InsideOut));
        assert_eq!(o[2], 1);
    }
}
