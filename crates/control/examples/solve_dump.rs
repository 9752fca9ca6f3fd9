//! Times the fast and the exhaustive solver on one dumped local problem
//! (`swarm sim|run --dump-agent I --dump-step K`), measured in one run.
//! `cargo run --release -p swarm-control --example solve_dump -- FILE [REPEATS]`
//! (`FAST_ONLY=1` skips the exhaustive solver, e.g. under `perf`).
use std::time::Instant;
use swarm_control::{solve_exhaustive, solve_fast_with_stats, ProblemDump};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: solve_dump FILE [REPEATS]");
        std::process::exit(2);
    };
    let repeats: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        eprintln!("cannot read {path}: {e}");
        std::process::exit(2)
    });
    let dump: ProblemDump = serde_json::from_str(&text).unwrap_or_else(|e| {
        eprintln!("{path} is not a problem dump: {e}");
        std::process::exit(2)
    });
    let pb = dump.problem;
    let (plan, stats) = solve_fast_with_stats(&pb);
    let t = Instant::now();
    for _ in 0..repeats {
        std::hint::black_box(solve_fast_with_stats(std::hint::black_box(&pb)));
    }
    let fast = t.elapsed() / repeats;
    if std::env::var_os("FAST_ONLY").is_some() {
        println!("fast {fast:?} ({} stage evaluations)", stats.evaluations);
        return;
    }
    let t = Instant::now();
    let reps = (repeats / 50).max(1);
    let mut reference = None;
    for _ in 0..reps {
        reference = Some(solve_exhaustive(std::hint::black_box(&pb)));
    }
    let exhaustive = t.elapsed() / reps;
    let same = reference.is_some_and(|r| r.modes == plan.modes && r.cost == plan.cost);
    println!(
        "{} members, far field of {}: fast {fast:?} ({} stage evaluations), exhaustive {exhaustive:?}, same plan: {same}",
        pb.neighbours.len(),
        pb.far.count,
        stats.evaluations
    );
}
