//! One centralised solve at n = 20, N = 3 (paper parameters: dbar = 0.7875,
//! dlow = 0.45, vbar = 0.1, T = 0.01, wbar = 0.2, bounds pi/6, pi/6, pi).
//!
//! - `aggregated_hold`: a near-close-packed cluster (jittered 0.8 m grid),
//!   every agent holding (the first step of a run);
//! - `spread_hold`: 20 points in [-3, 3]^3 at least 1 m apart, holding;
//! - `*_moving`: the same swarms after 200 closed-loop cSMPC steps, so the
//!   previous modes are the ones cSMPC itself applied (the steady state of
//!   a run).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use swarm_csmpc::scenarios::{aggregated, paper_cost, paper_model, spread};
use swarm_csmpc::{solve, CentralProblem};
use swarm_model::{Mode, State};

fn run_in(states: &mut [State], prev: &mut [Mode], steps: usize) {
    for _ in 0..steps {
        let p = CentralProblem {
            pair_weights: None,
            states,
            prev_modes: prev,
            horizon: 3,
            model: paper_model(),
            cost: paper_cost(),
        };
        let plan = solve(&p).expect("valid problem");
        for i in 0..states.len() {
            prev[i] = plan.modes[i][0];
            states[i] = plan.predicted[i][0];
        }
    }
}

fn bench(c: &mut Criterion) {
    let n = 20;
    let mut group = c.benchmark_group("csmpc_n20_h3");
    for (name, start) in [("aggregated", aggregated(n, 1)), ("spread", spread(n, 1))] {
        for warm in [0usize, 200] {
            let mut states = start.clone();
            let mut prev = vec![Mode::HOLD; n];
            run_in(&mut states, &mut prev, warm);
            let label = if warm == 0 { "hold" } else { "moving" };
            let p = CentralProblem {
                pair_weights: None,
                states: &states,
                prev_modes: &prev,
                horizon: 3,
                model: paper_model(),
                cost: paper_cost(),
            };
            group.bench_with_input(BenchmarkId::new(name, label), &p, |b, p| {
                b.iter(|| solve(p).expect("valid"))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
