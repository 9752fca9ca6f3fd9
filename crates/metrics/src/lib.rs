//! Swarm performance metrics (paper §V.A, SPEC §4).
//!
//! * Aggregation (eq. 18): `mu_a = n_C / n`, the size of the largest connected
//!   component of the graph with an edge where `d_ij < 2 dbar`, over n.
//! * Packing density (eq. 19): `mu_p = n dbar^3 / (2 max_i |p_i - b| + dbar)^3`,
//!   b the barycentre.
//! * Packing error (eq. 20): `mu_delta = |mu_p - mu_p_opt| / mu_p_opt`, a
//!   fraction, where `mu_p_opt(n)` is the best known density of n equal
//!   spheres in a sphere ([`packing_reference`]: published values where they
//!   exist, the project's own optimiser elsewhere, always with provenance).
//! * Packed structure: the median over agents of the distance to the
//!   nearest other agent ([`nn_distance_median`]); in a packing of spheres
//!   of diameter dbar it is dbar.
//! * Solve-time statistics: mean and nearest-rank p50, p99, max.

use serde::Serialize;

/// Size of the largest component of the `d < 2 dbar` graph over n (eq. 18).
pub fn mu_a(positions: &[[f64; 3]], dbar: f64) -> f64 {
    let n = positions.len();
    if n == 0 {
        return 0.0;
    }
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let limit = 2.0 * dbar;
    for i in 0..n {
        for j in (i + 1)..n {
            if dist(&positions[i], &positions[j]) < limit {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                if a != b {
                    parent[a] = b;
                }
            }
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n {
        let r = find(&mut parent, i);
        size[r] += 1;
    }
    *size.iter().max().unwrap_or(&0) as f64 / n as f64
}

/// Packing density of eq. 19.
pub fn mu_p(positions: &[[f64; 3]], dbar: f64) -> f64 {
    let n = positions.len();
    if n == 0 {
        return 0.0;
    }
    let mut b = [0.0; 3];
    for p in positions {
        for r in 0..3 {
            b[r] += p[r];
        }
    }
    let b = b.map(|v| v / n as f64);
    let rmax = positions.iter().map(|p| dist(p, &b)).fold(0.0, f64::max);
    n as f64 * dbar.powi(3) / (2.0 * rmax + dbar).powi(3)
}

/// Packing error of eq. 20, as a fraction.
pub fn mu_delta(mu_p: f64, mu_p_opt: f64) -> f64 {
    ((mu_p - mu_p_opt) / mu_p_opt).abs()
}

/// Smallest pair distance (inf for fewer than two points).
pub fn min_distance(positions: &[[f64; 3]]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..positions.len() {
        for j in (i + 1)..positions.len() {
            m = m.min(dist(&positions[i], &positions[j]));
        }
    }
    m
}

/// Median over the agents of the distance to their nearest neighbour (the
/// mean of the two middle values for even n); `None` for fewer than two points.
pub fn nn_distance_median(positions: &[[f64; 3]]) -> Option<f64> {
    let n = positions.len();
    if n < 2 {
        return None;
    }
    let mut nearest = vec![f64::INFINITY; n];
    for i in 0..n {
        for j in (i + 1)..n {
            let d = dist(&positions[i], &positions[j]);
            nearest[i] = nearest[i].min(d);
            nearest[j] = nearest[j].min(d);
        }
    }
    nearest.sort_by(f64::total_cmp);
    Some(if n % 2 == 1 {
        nearest[n / 2]
    } else {
        0.5 * (nearest[n / 2 - 1] + nearest[n / 2])
    })
}

#[inline]
fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// Where a reference density came from (the table's format lives in
/// `swarm-packing`, which builds it; this crate only reads it).
pub use swarm_packing::Provenance;

/// One row of the packing reference `mu_p_opt(n)` (`data/ssp_reference.csv`).
pub use swarm_packing::ReferenceRow as PackingReference;

const REFERENCE_CSV: &str = include_str!("../../../data/ssp_reference.csv");

/// The shipped reference for n spheres (`data/ssp_reference.csv`), if any.
pub fn packing_reference(n: usize) -> Option<PackingReference> {
    swarm_packing::parse_reference_csv(REFERENCE_CSV)
        .ok()?
        .into_iter()
        .find(|r| r.n == n)
}

/// Mean, p50, p99 and max of a sample (nearest rank); zeros when empty.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TimeStats {
    /// Arithmetic mean.
    pub mean: f64,
    /// Median (nearest rank).
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Sample size.
    pub count: usize,
}

impl TimeStats {
    /// Statistics of `samples` (sorted in place).
    pub fn of(samples: &mut [f64]) -> TimeStats {
        if samples.is_empty() {
            return TimeStats::default();
        }
        samples.sort_by(f64::total_cmp);
        let n = samples.len();
        let rank = |q: f64| samples[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
        TimeStats {
            mean: samples.iter().sum::<f64>() / n as f64,
            p50: rank(0.5),
            p99: rank(0.99),
            max: samples[n - 1],
            count: n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBAR: f64 = 0.7875;

    #[test]
    fn two_separated_clusters_give_one_half() {
        let mut p = Vec::new();
        for k in 0..3 {
            p.push([k as f64 * 0.8, 0.0, 0.0]);
            p.push([100.0 + k as f64 * 0.8, 0.0, 0.0]);
        }
        assert_eq!(mu_a(&p, DBAR), 0.5);
    }

    #[test]
    fn chain_just_under_two_dbar_is_connected() {
        let p: Vec<[f64; 3]> = (0..5)
            .map(|k| [k as f64 * (2.0 * DBAR - 1e-9), 0.0, 0.0])
            .collect();
        assert_eq!(mu_a(&p, DBAR), 1.0);
        let p: Vec<[f64; 3]> = (0..4)
            .map(|k| [k as f64 * (2.0 * DBAR + 1e-9), 0.0, 0.0])
            .collect();
        assert_eq!(mu_a(&p, DBAR), 0.25);
    }

    #[test]
    fn nn_median_of_known_arrangements() {
        assert_eq!(nn_distance_median(&[[0.0; 3]]), None);
        // A line at pitch 1 with one far outlier: nearest distances
        // 1, 1, 1, 1 and 10 (the outlier's), median 1.
        let mut p: Vec<[f64; 3]> = (0..4).map(|k| [k as f64, 0.0, 0.0]).collect();
        p.push([13.0, 0.0, 0.0]);
        assert_eq!(nn_distance_median(&p), Some(1.0));
        // Two pairs, at 0.5 and 2 apart: nearest 0.5, 0.5, 2, 2; median 1.25.
        let p = [
            [0.0; 3],
            [0.5, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [12.0, 0.0, 0.0],
        ];
        assert_eq!(nn_distance_median(&p), Some(1.25));
    }

    #[test]
    fn mu_p_of_known_arrangements() {
        // One sphere: density 1 by construction.
        assert!((mu_p(&[[3.0, 1.0, 2.0]], DBAR) - 1.0).abs() < 1e-15);
        // Two touching spheres (distance dbar): enclosing diameter 2 dbar, density 2/8.
        let p = [[0.0, 0.0, 0.0], [DBAR, 0.0, 0.0]];
        assert!((mu_p(&p, DBAR) - 0.25).abs() < 1e-15);
        // Regular tetrahedron of edge dbar: circumradius dbar sqrt(6)/4.
        let a = DBAR / 8f64.sqrt();
        let t = [[a, a, a], [a, -a, -a], [-a, a, -a], [-a, -a, a]];
        let want = 4.0 / (2.0 * 6f64.sqrt() / 4.0 + 1.0f64).powi(3);
        assert!((mu_p(&t, DBAR) - want).abs() < 1e-12);
        // ... which is the published optimum for n = 4.
        let r = packing_reference(4).unwrap();
        assert!((want - r.density).abs() < 1e-6, "{want} vs {}", r.density);
    }

    #[test]
    fn reference_has_paper_value_for_20() {
        let r = packing_reference(20).unwrap();
        assert_eq!(r.density, 0.477);
        assert_eq!(r.provenance, Provenance::Published);
        assert!((mu_delta(0.4197, r.density) - 0.1201).abs() < 1e-3);
    }

    #[test]
    fn time_stats_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = TimeStats::of(&mut v);
        assert_eq!((s.p50, s.p99, s.max, s.mean), (50.0, 99.0, 100.0, 50.5));
        assert_eq!(TimeStats::of(&mut []).count, 0);
    }
}
