//! Profile the fast solver on the real local problems of an aggregated swarm.
//! `cargo run --release -p swarm-sim --example solve_profile -- [n] [seconds]`
use swarm_config::Config;
use swarm_control::{solve_exhaustive, solve_fast_with_stats};
use swarm_sim::Simulation;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut cfg = Config::default();
    cfg.agents = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(80.0);
    let mut sim = Simulation::new(&cfg);
    let steps = (secs / cfg.dt) as u64;
    for _ in 0..steps {
        let o = sim.plan(&mut |_, _| {}).unwrap();
        sim.apply(&o);
    }
    let mut problems = Vec::new();
    for _ in 0..20 {
        let o = sim.plan(&mut |pb, _| problems.push(pb.clone())).unwrap();
        sim.apply(&o);
    }
    let mut evals: Vec<u64> = problems
        .iter()
        .map(|p| solve_fast_with_stats(p).1.evaluations)
        .collect();
    evals.sort();
    let members: f64 = problems
        .iter()
        .map(|p| p.neighbours.len() as f64)
        .sum::<f64>()
        / problems.len() as f64;
    println!("{} problems, mean members {members:.1}", problems.len());
    println!(
        "evaluations: p50 {} p90 {} p99 {} max {}",
        evals[evals.len() / 2],
        evals[evals.len() * 9 / 10],
        evals[evals.len() * 99 / 100],
        evals[evals.len() - 1]
    );
    let t0 = std::time::Instant::now();
    for p in &problems {
        std::hint::black_box(solve_fast_with_stats(p));
    }
    let tf = t0.elapsed().as_secs_f64() / problems.len() as f64;
    let t0 = std::time::Instant::now();
    for p in problems.iter().take(50) {
        std::hint::black_box(solve_exhaustive(p));
    }
    let te = t0.elapsed().as_secs_f64() / 50.0;
    println!(
        "fast {:.2} us, exhaustive {:.1} us, ratio {:.0}",
        tf * 1e6,
        te * 1e6,
        te / tf
    );
}
