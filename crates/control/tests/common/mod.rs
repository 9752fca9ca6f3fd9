//! Random local problems for the solver tests and benchmarks.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarm_config::Policy;
use swarm_control::{FarFieldSummary, LocalProblem, NeighbourTrack};
use swarm_model::ModelParams;

pub const DBAR: f64 = 0.7875;
pub const DLOW: f64 = 0.45;

fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.1 && n <= 1.0 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// One random problem. `tight` puts some members right at dlow, so that the
/// constraints bind and whole subtrees are infeasible.
pub fn problem(seed: u64, horizon: usize, policy: Policy) -> (LocalProblem, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = ModelParams::default();
    let step = model.vbar * model.dt;
    let p0 = [
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    ];
    // Attitudes up to and just inside the bounds (pi/6 = 0.5236), so angle
    // constraints bind for rotation modes.
    let near_bound = rng.gen_bool(0.3);
    let ang = |rng: &mut ChaCha8Rng, b: f64| {
        if near_bound {
            let s = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            s * (b - rng.gen_range(0.0..0.004))
        } else {
            rng.gen_range(-b..b)
        }
    };
    let state = [
        p0[0],
        p0[1],
        p0[2],
        ang(&mut rng, 0.52),
        ang(&mut rng, 0.52),
        rng.gen_range(-3.1..3.1),
    ];
    let tight = rng.gen_bool(0.2);
    let k = rng.gen_range(0..15);
    let mut neighbours = Vec::new();
    for a in 0..k {
        let dir = unit(&mut rng);
        let d = if tight && a < 3 {
            DLOW + rng.gen_range(0.0..0.006)
        } else {
            rng.gen_range(0.47..0.9)
        };
        let mut q = [p0[0] + d * dir[0], p0[1] + d * dir[1], p0[2] + d * dir[2]];
        let mut positions = Vec::new();
        let v = unit(&mut rng);
        let moving = rng.gen_bool(0.5);
        for _ in 0..horizon {
            if moving {
                for r in 0..3 {
                    q[r] += step * v[r];
                }
            }
            positions.push(q);
        }
        neighbours.push(NeighbourTrack {
            agent: a + 1,
            positions,
        });
    }
    let mut far_points = Vec::new();
    for _ in 0..rng.gen_range(0..40) {
        let dir = unit(&mut rng);
        let d = rng.gen_range(0.95..5.0);
        far_points.push([p0[0] + d * dir[0], p0[1] + d * dir[1], p0[2] + d * dir[2]]);
    }
    let weight = [1.0, 0.1, 0.02][rng.gen_range(0..3)];
    let far = FarFieldSummary::from_points(p0, far_points.iter(), DBAR, weight);
    let pb = LocalProblem {
        agent: 0,
        step: seed,
        state,
        horizon,
        policy,
        model,
        dbar: DBAR,
        dlow: DLOW,
        neighbours,
        far,
    };
    (pb, far_points)
}

/// An agent inside an aggregated swarm: about 12 members around dbar and
/// the rest of an n-agent swarm as far field.
pub fn aggregated(seed: u64, n: usize) -> LocalProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p0 = [0.05, -0.02, 0.03];
    let mut neighbours = Vec::new();
    let mut far = Vec::new();
    let mut a = 1;
    // Jittered close packing: fcc-like shell of 12 at about 0.75-0.85 m.
    let shell = [
        [1.0, 1.0, 0.0],
        [1.0, -1.0, 0.0],
        [-1.0, 1.0, 0.0],
        [-1.0, -1.0, 0.0],
        [1.0, 0.0, 1.0],
        [1.0, 0.0, -1.0],
        [-1.0, 0.0, 1.0],
        [-1.0, 0.0, -1.0],
        [0.0, 1.0, 1.0],
        [0.0, 1.0, -1.0],
        [0.0, -1.0, 1.0],
        [0.0, -1.0, -1.0],
    ];
    for s in shell {
        let d: f64 = rng.gen_range(0.74..0.86) / 2f64.sqrt();
        let q = [p0[0] + d * s[0], p0[1] + d * s[1], p0[2] + d * s[2]];
        neighbours.push(NeighbourTrack {
            agent: a,
            positions: vec![q; 3],
        });
        a += 1;
    }
    while a < n {
        let dir = unit(&mut rng);
        let d = rng.gen_range(1.2..2.5);
        far.push([d * dir[0], d * dir[1], d * dir[2]]);
        a += 1;
    }
    let farf = FarFieldSummary::from_points(p0, far.iter(), DBAR, 1.0);
    LocalProblem {
        agent: 0,
        step: 0,
        state: [p0[0], p0[1], p0[2], 0.0, 0.0, 0.0],
        horizon: 3,
        policy: Policy::Full,
        model: ModelParams::default(),
        dbar: DBAR,
        dlow: DLOW,
        neighbours,
        far: farf,
    }
}
