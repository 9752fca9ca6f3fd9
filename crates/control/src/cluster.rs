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
    (0..states.len())
        .filter(|&j| j != i && distance(&pi, &position(&states[j])) <= r_cl)
        .collect()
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
    let n = states.len();
    let mut by: Vec<usize> = (0..n).collect();
    match order {
        SolveOrder::Descending => {}
        SolveOrder::Ascending => by.reverse(),
        SolveOrder::OutsideIn | SolveOrder::InsideOut => {
            let b = barycentre(states);
            let d: Vec<f64> = states.iter().map(|s| distance(&position(s), &b)).collect();
            // `by` lists agents from lowest to highest rank.
            by.sort_by(|&a, &c| d[a].total_cmp(&d[c]).then(a.cmp(&c)));
            if order == SolveOrder::InsideOut {
                by.reverse();
            }
        }
    }
    let mut rank = vec![0; n];
    for (r, &a) in by.iter().enumerate() {
        rank[a] = r;
    }
    rank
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
