//! Profile the fast solver on the real local problems of an aggregated swarm.
//! `cargo run --release -p swarm-sim --example solve_profile -- [n] [seconds]`
//! (`SOLVE_PROFILE_DUMP=FILE` also writes the problems as JSON.)
use swarm_config::Config;
use swarm_control::{solve_exhaustive, solve_fast_with_stats};
use swarm_sim::Simulation;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cfg = Config {
        agents: args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20),
        ..Config::default()
    };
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
    if let Ok(path) = std::env::var("SOLVE_PROFILE_DUMP") {
        std::fs::write(&path, serde_json::to_string(&problems).unwrap()).unwrap();
        println!("wrote {} problems to {path}", problems.len());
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
    // Both solvers on the same problems (every 8th of the 400), repeated
    // and interleaved so that both see the same machine load; the best of
    // the rounds is reported (the machine is shared and noisy).
    let sample: Vec<_> = problems.iter().step_by(8).collect();
    let (mut tf, mut te) = (f64::INFINITY, f64::INFINITY);
    let mut tf_all = f64::INFINITY;
    for _ in 0..5 {
        let t0 = std::time::Instant::now();
        for p in &problems {
            std::hint::black_box(solve_fast_with_stats(p));
        }
        tf_all = tf_all.min(t0.elapsed().as_secs_f64() / problems.len() as f64);
        let t0 = std::time::Instant::now();
        for p in &sample {
            std::hint::black_box(solve_fast_with_stats(p));
        }
        tf = tf.min(t0.elapsed().as_secs_f64() / sample.len() as f64);
        let t0 = std::time::Instant::now();
        for p in &sample {
            std::hint::black_box(solve_exhaustive(p));
        }
        te = te.min(t0.elapsed().as_secs_f64() / sample.len() as f64);
    }
    println!(
        "fast {:.2} us per solve (all {})",
        tf_all * 1e6,
        problems.len()
    );
    println!(
        "on the same {} problems: fast {:.2} us, exhaustive {:.1} us, ratio {:.0}",
        sample.len(),
        tf * 1e6,
        te * 1e6,
        te / tf
    );
}
