use std::time::Instant;
use swarm_csmpc::scenarios::{aggregated, paper_cost, paper_model, spread};
use swarm_csmpc::{solve, CentralProblem};
use swarm_model::Mode;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let h: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    for (name, f) in [
        ("aggregated", aggregated as fn(usize, u64) -> Vec<_>),
        ("spread", spread),
    ] {
        for seed in 0..5 {
            let states = f(n, seed);
            let prev = vec![Mode::HOLD; n];
            let p = CentralProblem {
                pair_weights: None,
                states: &states,
                prev_modes: &prev,
                horizon: h,
                model: paper_model(),
                cost: paper_cost(),
            };
            let t0 = Instant::now();
            let plan = solve(&p).unwrap();
            let dt = t0.elapsed();
            closed_loop(name, seed, &states, h);
            println!(
                "{name} seed {seed}: {:.3} ms nodes {} J {:.6} {:?} {:?}",
                dt.as_secs_f64() * 1e3,
                plan.nodes,
                plan.cost,
                plan.status,
                plan.schedule(&prev)
            );
        }
    }
}

fn closed_loop(name: &str, seed: u64, start: &[swarm_model::State], h: usize) {
    let n = start.len();
    let mut states = start.to_vec();
    let mut prev = vec![Mode::HOLD; n];
    let mut times = Vec::new();
    let mut nodes = 0u64;
    for _ in 0..steps() {
        let p = CentralProblem {
            pair_weights: None,
            states: &states,
            prev_modes: &prev,
            horizon: h,
            model: paper_model(),
            cost: paper_cost(),
        };
        let t0 = Instant::now();
        let plan = solve(&p).unwrap();
        times.push(t0.elapsed().as_secs_f64());
        nodes += plan.nodes;
        for i in 0..n {
            prev[i] = plan.modes[i][0];
            states[i] = plan.predicted[i][0];
        }
    }
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    let max = times.iter().cloned().fold(0.0, f64::max);
    let arg = times.iter().position(|&t| t == max).unwrap();
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted[sorted.len() * 99 / 100];
    println!("  closed loop {name} {seed}: {} steps mean {:.3} ms p99 {:.3} max {:.3} ms at step {arg}, mean nodes {}", times.len(), mean * 1e3, p99 * 1e3, max * 1e3, nodes / times.len() as u64);
}

fn steps() -> usize {
    std::env::var("STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300)
}
