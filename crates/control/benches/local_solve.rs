//! One local solve in an aggregated 20-agent swarm (12 cluster members, the
//! rest far field): fast vs exhaustive (full policy, N = 3), dCLF (N = 1),
//! and the same problems with two obstacles near the agent (both in one
//! group, and their ratio printed from one interleaved measurement).
//! Run: `cargo bench -p swarm-control --bench local_solve`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use swarm_control::{solve_exhaustive, solve_fast, solve_fast_with_stats, LocalProblem};

/// `p` with two obstacles `gap` steps of motion beyond the clearance: one
/// still ahead along +x, one along -y closing in at vbar (at `gap` = 1.5
/// both bind within the horizon; at 30 neither does); each with the
/// clearance of a 0.4 m sphere plus the default margin (dlow / 2).
fn with_obstacles(p: &LocalProblem, gap: f64) -> LocalProblem {
    let mut q = p.clone();
    let x = [p.state[0], p.state[1], p.state[2]];
    let clearance = 0.4 + 0.225;
    let step = p.model.vbar * p.model.dt;
    let still = [x[0] + clearance + gap * step, x[1], x[2]];
    let closing = [x[0], x[1] - clearance - (gap + 0.5) * step, x[2]];
    q.obstacles = vec![
        swarm_control::ObstacleTrack {
            positions: vec![still; p.horizon],
            clearance,
        },
        swarm_control::ObstacleTrack {
            positions: (1..=p.horizon)
                .map(|t| [closing[0], closing[1] + t as f64 * step, closing[2]])
                .collect(),
            clearance,
        },
    ];
    q
}

/// Mean time of one fast solve over `problems`, `rounds` passes.
fn mean_solve_s(problems: &[LocalProblem], rounds: usize) -> f64 {
    let t = std::time::Instant::now();
    for _ in 0..rounds {
        for p in problems {
            black_box(solve_fast(black_box(p)));
        }
    }
    t.elapsed().as_secs_f64() / (rounds * problems.len()) as f64
}

fn bench(c: &mut Criterion) {
    let problems: Vec<_> = (0..16).map(|s| common::aggregated(s, 20)).collect();
    let evals: u64 = problems
        .iter()
        .map(|p| solve_fast_with_stats(p).1.evaluations)
        .sum();
    eprintln!(
        "fast solver: {:.1} stage evaluations per solve (exhaustive: 6591)",
        evals as f64 / 16.0
    );
    let mut g = c.benchmark_group("dsmpc_local_solve_n20_full_N3");
    g.bench_function("fast", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % problems.len();
            black_box(solve_fast(black_box(&problems[k])))
        })
    });
    g.bench_function("exhaustive", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % problems.len();
            black_box(solve_exhaustive(black_box(&problems[k])))
        })
    });
    g.finish();
    // Agents at an equilibrium of an aggregated swarm (the hard case for
    // pruning: costs differ at second order, staying in place ties).
    let eq: Vec<_> = (0..16)
        .map(|s| common::equilibrium(s, 3, swarm_config::Policy::Full))
        .collect();
    let evals: u64 = eq
        .iter()
        .map(|p| solve_fast_with_stats(p).1.evaluations)
        .sum();
    eprintln!(
        "fast solver at equilibrium: {:.1} stage evaluations per solve",
        evals as f64 / 16.0
    );
    let mut g = c.benchmark_group("dsmpc_local_solve_equilibrium_full_N3");
    g.bench_function("fast", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % eq.len();
            black_box(solve_fast(black_box(&eq[k])))
        })
    });
    g.bench_function("exhaustive", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % eq.len();
            black_box(solve_exhaustive(black_box(&eq[k])))
        })
    });
    g.finish();
    let dclf: Vec<_> = problems
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.horizon = 1;
            for nb in &mut q.neighbours {
                nb.positions.truncate(1);
            }
            q
        })
        .collect();
    c.bench_function("dclf_local_solve_n20", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % dclf.len();
            black_box(solve_fast(black_box(&dclf[k])))
        })
    });
    for (label, gap) in [("binding", 1.5), ("far", 30.0)] {
        let obst: Vec<_> = problems.iter().map(|p| with_obstacles(p, gap)).collect();
        let changed = problems
            .iter()
            .zip(&obst)
            .filter(|(a, b)| solve_fast(a).modes != solve_fast(b).modes)
            .count();
        eprintln!(
            "{label} obstacles change the plan of {changed} of {} problems",
            obst.len()
        );
        let mut g = c.benchmark_group(format!("dsmpc_local_solve_n20_obstacles_{label}"));
        g.bench_function("fast_without", |b| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) % problems.len();
                black_box(solve_fast(black_box(&problems[k])))
            })
        });
        g.bench_function("fast_with_two", |b| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) % obst.len();
                black_box(solve_fast(black_box(&obst[k])))
            })
        });
        g.finish();
        // The ratio from interleaved rounds (the machine's drift cancels).
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for _ in 0..15 {
            without.push(mean_solve_s(&problems, 200));
            with.push(mean_solve_s(&obst, 200));
        }
        let mut ratios: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a / b).collect();
        ratios.sort_by(f64::total_cmp);
        eprintln!(
            "solve time with two {label} obstacles / without: {:.2} (median of 15 interleaved rounds; range {:.2}-{:.2})",
            ratios[7], ratios[0], ratios[14]
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
