//! The far-field summary against the exact sum: same argmin over the
//! sequence set, and a value within the stated third-order bound.

mod common;
use common as random_problems;

use swarm_clf::PairCost;
use swarm_config::FarFieldNorm;
use swarm_config::Policy;
use swarm_control::{exact_far_field, policy::sequences, FarFieldSummary, FarWeight, LocalProblem};
use swarm_model::{position, step, Mode};

/// The cost of a sequence with the far field either summarised or exact.
fn cost(pb: &LocalProblem, seq: &[Mode], far: Option<&[[f64; 3]]>) -> Option<f64> {
    let pc = PairCost::new(pb.dbar, pb.dlow);
    let mut x = pb.state;
    let mut acc = 0.0;
    for (t, &m) in seq.iter().enumerate() {
        x = step(&x, m, &pb.model);
        let p = position(&x);
        let mut s = 0.0;
        for nb in &pb.neighbours {
            let d = swarm_model::distance(&p, &nb.positions[t]);
            if d <= pb.dlow {
                return None;
            }
            s += pc.value(d);
        }
        s += match far {
            None => pb.far.eval(&p),
            Some(pts) => exact_far_field(&p, pts.iter(), &pc, pb.far.weight),
        };
        acc += s;
    }
    Some(acc)
}

#[test]
fn summary_matches_exact_sum() {
    let mut worst_ratio: f64 = 0.0;
    let mut checked = 0;
    for seed in 0..300 {
        let (mut pb, pts) = random_problems::problem(seed + 10_000, 3, Policy::Full);
        pb.state[3] = 0.0;
        pb.state[4] = 0.0;
        if pts.is_empty() {
            continue;
        }
        let radius = 3.0 * pb.model.vbar * pb.model.dt;
        let bound_per_step = pb.far.error_bound(pts.iter(), pb.dbar, radius);
        let seqs = sequences(&Policy::Full, 3);
        let mut best_a: Option<(f64, usize)> = None;
        let mut best_e: Option<(f64, usize)> = None;
        for (k, s) in seqs.iter().enumerate() {
            let (Some(a), Some(e)) = (cost(&pb, s, None), cost(&pb, s, Some(&pts))) else {
                continue;
            };
            let err = (a - e).abs();
            let bound = 3.0 * bound_per_step + 1e-12 * e.abs();
            assert!(
                err <= bound,
                "seed {seed}: |summary - exact| = {err} > bound {bound}"
            );
            worst_ratio = worst_ratio.max(err / bound);
            if best_a.is_none_or(|b| a < b.0) {
                best_a = Some((a, k));
            }
            if best_e.is_none_or(|b| e < b.0) {
                best_e = Some((e, k));
            }
        }
        if let (Some(a), Some(e)) = (best_a, best_e) {
            assert_eq!(
                a.1, e.1,
                "seed {seed}: argmin differs ({:?} vs {:?})",
                seqs[a.1], seqs[e.1]
            );
            checked += 1;
        }
    }
    assert!(checked > 200);
    eprintln!("far field: worst |error| / bound = {worst_ratio:.3e} over {checked} problems");
}

/// Each normalised rule's weight, computed in the summary's one pass,
/// equals its formula evaluated directly on the far points; the summary of
/// a rule is the fixed-weight summary with that weight (same value,
/// gradient and Hessian bits), so the exactness above carries over.
#[test]
fn normalised_weights_follow_their_formulas() {
    let dbar = random_problems::DBAR;
    let (mut checked, mut saturated, mut floored) = (0, 0, 0);
    for seed in 0..300 {
        let (pb, pts) = random_problems::problem(seed + 20_000, 3, Policy::Full);
        if pts.len() < 2 {
            continue;
        }
        let k = pts.len() as f64;
        let centroid = [0, 1, 2].map(|r| pts.iter().map(|q| q[r]).sum::<f64>() / k);
        // Every third problem's far points are drawn in to a fifth of their
        // spread about their centroid, tighter than a contact (where
        // `shell-floor` floors the scatter).
        let pts: Vec<[f64; 3]> = if seed % 3 == 2 {
            pts.iter()
                .map(|q| [0, 1, 2].map(|r| centroid[r] + 0.2 * (q[r] - centroid[r])))
                .collect()
        } else {
            pts
        };
        // Every other problem is evaluated five times as far from the far
        // centroid, where `saturated` saturates.
        let stretch = if seed % 2 == 1 { 5.0 } else { 1.0 };
        let p0 = [0, 1, 2].map(|r| centroid[r] + stretch * (pb.far.centre[r] - centroid[r]));
        let d: Vec<f64> = pts.iter().map(|q| swarm_model::distance(&p0, q)).collect();
        let scatter: f64 = pts
            .iter()
            .map(|q| swarm_model::distance_squared(q, &centroid))
            .sum();
        let c = 0.5 + (seed % 17) as f64;
        // rho^2: p0's squared distance from the centroid over the mean
        // squared distance of the far points from it.
        let rho2 = swarm_model::distance_squared(&p0, &centroid) / (scatter / k);
        saturated += usize::from(rho2 > swarm_control::RHO2_CAP);
        floored += usize::from(scatter < k * dbar * dbar);
        for (norm, want) in [
            (FarFieldNorm::Count, c / k),
            (FarFieldNorm::FirstMoment, c * dbar / d.iter().sum::<f64>()),
            (
                FarFieldNorm::SecondMoment,
                c * dbar * dbar / d.iter().map(|x| x * x).sum::<f64>(),
            ),
            (FarFieldNorm::Spread, c * dbar * dbar / scatter),
            (
                FarFieldNorm::Radial,
                c * dbar * dbar * rho2 * rho2 / scatter,
            ),
            (
                FarFieldNorm::RadialCore,
                c * dbar * dbar * (swarm_control::RADIAL_CORE_KAPPA + rho2 * rho2) / scatter,
            ),
            (
                FarFieldNorm::RadialDepth,
                c * dbar
                    * dbar
                    * (swarm_control::DEPTH_KAPPA_SLOPE
                        * ((k / swarm_control::DEPTH_KAPPA_FAR0).cbrt() - 1.0).max(0.0)
                        + rho2 * rho2)
                    / scatter,
            ),
            (
                FarFieldNorm::Saturated,
                c * dbar
                    * dbar
                    * (swarm_control::DEPTH_KAPPA_SLOPE
                        * ((k / swarm_control::DEPTH_KAPPA_FAR0).cbrt() - 1.0).max(0.0)
                        + rho2.min(swarm_control::RHO2_CAP).powi(2))
                    / scatter,
            ),
            // The far-set part; the shell factor is the swarm's (tested
            // with the controller, crates/control/src/assemble.rs).
            (
                FarFieldNorm::Shell,
                c * dbar * dbar * rho2.min(swarm_control::RHO2_CAP).powi(2) / scatter,
            ),
            (
                FarFieldNorm::ShellFloor,
                c * dbar * dbar * rho2.min(swarm_control::RHO2_CAP).powi(2)
                    / scatter.max(k * dbar * dbar),
            ),
        ] {
            let rule = FarWeight::Normalised { norm, gain: c };
            let f = FarFieldSummary::from_points(p0, pts.iter(), dbar, rule);
            assert!(
                (f.weight - want).abs() <= 1e-9 * want,
                "seed {seed} {norm}: weight {} vs formula {want}",
                f.weight
            );
            let fixed = FarFieldSummary::from_points(p0, pts.iter(), dbar, f.weight);
            assert_eq!(f, fixed, "seed {seed} {norm}");
        }
        checked += 1;
    }
    assert!(checked > 200, "{checked}");
    // Both branches of `saturated` are exercised.
    assert!(
        saturated > 10 && checked - saturated > 10,
        "{saturated} of {checked}"
    );
    // And both of `shell-floor`'s.
    assert!(
        floored > 10 && checked - floored > 10,
        "{floored} of {checked} floored"
    );
}

/// `far_field_pairs = symmetric`: a summary whose far points carry their
/// own pair weights is, to second order, the exact weighted sum (within
/// the summary's third-order bound, which scales with the largest weight)
/// and has the same argmin; with equal weights it is the single-weight
/// summary, bit for bit.
#[test]
fn weighted_summary_matches_exact_weighted_sum() {
    use rand::{Rng, SeedableRng};
    let mut checked = 0;
    for seed in 0..200 {
        let (mut pb, pts) = random_problems::problem(seed + 30_000, 3, Policy::Full);
        pb.state[3] = 0.0;
        pb.state[4] = 0.0;
        if pts.is_empty() {
            continue;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pairs: Vec<([f64; 3], f64)> =
            pts.iter().map(|&q| (q, rng.gen_range(0.01..1.0))).collect();
        let c = pb.far.centre;
        let same: Vec<([f64; 3], f64)> = pts.iter().map(|&q| (q, 0.37)).collect();
        assert_eq!(
            FarFieldSummary::from_weighted_point_values(c, &same, pb.dbar),
            FarFieldSummary::from_points(c, pts.iter(), pb.dbar, 0.37),
            "seed {seed}: equal weights"
        );
        pb.far = FarFieldSummary::from_weighted_point_values(c, &pairs, pb.dbar);
        let pc = PairCost::new(pb.dbar, pb.dlow);
        let radius = 3.0 * pb.model.vbar * pb.model.dt;
        let bound = 3.0 * pb.far.error_bound(pts.iter(), pb.dbar, radius);
        let seqs = sequences(&Policy::Full, 3);
        let mut best: [Option<(f64, usize)>; 2] = [None, None];
        for (k, s) in seqs.iter().enumerate() {
            // The summary, and the exact weighted sum, along the sequence.
            let mut x = pb.state;
            let (mut a, mut e) = (0.0, 0.0);
            let mut hit = false;
            for (t, &m) in s.iter().enumerate() {
                x = step(&x, m, &pb.model);
                let p = position(&x);
                let near: f64 = pb
                    .neighbours
                    .iter()
                    .map(|nb| swarm_model::distance(&p, &nb.positions[t]))
                    .fold(f64::INFINITY, f64::min);
                hit |= near <= pb.dlow;
                a += pb.far.eval(&p);
                e += pairs
                    .iter()
                    .map(|(q, w)| w * pc.value(swarm_model::distance(&p, q)))
                    .sum::<f64>();
            }
            if hit {
                continue;
            }
            assert!(
                (a - e).abs() <= bound + 1e-12 * e.abs(),
                "seed {seed}: |summary - exact| = {} > bound {bound}",
                (a - e).abs()
            );
            for (b, v) in best.iter_mut().zip([a, e]) {
                if b.is_none_or(|b| v < b.0) {
                    *b = Some((v, k));
                }
            }
        }
        if let [Some(a), Some(e)] = best {
            assert_eq!(a.1, e.1, "seed {seed}: argmin differs");
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
}
