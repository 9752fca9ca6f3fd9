//! Short human-readable run reports.

use std::path::Path;
use swarm_output::Summary;

/// Print the headline numbers of a run.
pub fn print_summary(s: &Summary, out: &Path) {
    let opt = s
        .mu_p_opt
        .map(|v| format!("{v:.4}"))
        .unwrap_or_else(|| "n/a".into());
    let delta = s
        .mu_delta
        .map(|v| format!("{v:.4}"))
        .unwrap_or_else(|| "n/a".into());
    let agg = s
        .time_to_aggregate_s
        .map(|t| format!("{t:.2} s"))
        .unwrap_or_else(|| "never".into());
    println!(
        "{} n={} seed={} policy={} clock={}: {} steps in {:.2} s wall ({:.1} us/step)",
        s.strategy,
        s.n_agents,
        s.seed,
        s.policy,
        s.clock,
        s.steps,
        s.wall_time_s,
        s.wall_time_per_step_s * 1e6
    );
    println!(
        "  mu_a {:.3} (1 reached at {agg}), mu_p {:.4} (opt {opt}, mu_delta {delta}), cost_j {:.3}",
        s.mu_a, s.mu_p, s.cost_j
    );
    println!(
        "  min distance {:.4} m, collisions {}, infeasible solves {}, deadline misses {}",
        s.min_distance_m, s.collisions, s.infeasible_solves, s.deadline_misses
    );
    println!(
        "  solve time mean {:.2e} s, p50 {:.2e}, p99 {:.2e}, max {:.2e} ({} solves)",
        s.solve_time_mean_s, s.solve_time_p50_s, s.solve_time_p99_s, s.solve_time_max_s, s.solves
    );
    println!("  written to {}", out.display());
}
