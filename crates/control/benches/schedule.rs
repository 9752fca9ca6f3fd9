//! The coordinator's per-step wake schedule (`Schedule::new`) for a packed
//! swarm of 150 (the serial part of a multi-process step: no agent runs
//! while the coordinator computes it). Run:
//! `cargo bench -p swarm-control --bench schedule`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use swarm_config::Config;
use swarm_control::{schedule::Schedule, Controller, StepView};
use swarm_model::State;

/// 150 agents on a jittered 0.55 m lattice (5 x 5 x 6): about the packed
/// phase's spacing, ~20-30 cluster members each at r_cl = 0.9 m.
fn packed(n: usize) -> Vec<State> {
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut jitter = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1
    };
    (0..n)
        .map(|i| {
            let (x, y, z) = (i % 5, (i / 5) % 5, i / 25);
            [
                0.55 * x as f64 + jitter(),
                0.55 * y as f64 + jitter(),
                0.55 * z as f64 + jitter(),
                0.0,
                0.0,
                0.0,
            ]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cfg = Config::default();
    let ctl = Controller::new(&cfg);
    for n in [20, 150] {
        let states = packed(n);
        let ranks = ctl.ranks(&states);
        let failed = vec![false; n];
        let previous = vec![Vec::new(); n];
        let view = StepView {
            step: 0,
            states: &states,
            ranks: &ranks,
            failed: &failed,
            previous: &previous,
        };
        let s = Schedule::new(&ctl, &view, 2);
        let deps: usize = s.deps.iter().map(Vec::len).sum();
        eprintln!("n = {n}: {} levels, {deps} dependencies", s.levels);
        c.bench_function(&format!("schedule_packed_n{n}"), |b| {
            b.iter(|| black_box(Schedule::new(&ctl, black_box(&view), 2)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
