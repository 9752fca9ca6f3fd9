//! One local solve in an aggregated 20-agent swarm (12 cluster members, the
//! rest far field): fast vs exhaustive (full policy, N = 3), and dCLF (N = 1).
//! Run: `cargo bench -p swarm-control --bench local_solve`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use swarm_control::{solve_exhaustive, solve_fast, solve_fast_with_stats};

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
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
