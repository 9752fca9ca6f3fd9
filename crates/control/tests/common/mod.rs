//! Random local problems for the solver tests and benchmarks.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarm_config::FarFieldNorm;
use swarm_config::Policy;
use swarm_control::{FarFieldSummary, FarWeight, LocalProblem, NeighbourTrack};
use swarm_model::ModelParams;

pub const DBAR: f64 = 0.7875;
pub const DLOW: f64 = 0.45;

/// A random unit vector (uniform on the sphere, by rejection).
pub fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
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

/// A state at `p0` with roll and pitch drawn by `ang` (bound 0.52 rad, just
/// inside pi/6) and a random yaw, drawn in that order.
fn state_at(
    p0: [f64; 3],
    rng: &mut ChaCha8Rng,
    ang: impl Fn(&mut ChaCha8Rng, f64) -> f64,
) -> [f64; 6] {
    [
        p0[0],
        p0[1],
        p0[2],
        ang(rng, 0.52),
        ang(rng, 0.52),
        rng.gen_range(-3.1..3.1),
    ]
}

/// A neighbour's `horizon` predicted positions from `q`: at rest, or
/// `step` further along `v` at every step (the first one step on).
fn track(mut q: [f64; 3], v: [f64; 3], moving: bool, step: f64, horizon: usize) -> Vec<[f64; 3]> {
    let mut positions = Vec::new();
    for _ in 0..horizon {
        if moving {
            for r in 0..3 {
                q[r] += step * v[r];
            }
        }
        positions.push(q);
    }
    positions
}

/// A far-field weight: a fixed one (1, 0.1, 0.02) or one of the normalised
/// rules with a random constant c in [0.5, 20) (which can weigh a few far
/// agents well above 1).
pub fn random_far_weight(rng: &mut ChaCha8Rng) -> FarWeight {
    const RULES: [FarFieldNorm; 10] = [
        FarFieldNorm::Count,
        FarFieldNorm::FirstMoment,
        FarFieldNorm::SecondMoment,
        FarFieldNorm::Spread,
        FarFieldNorm::Radial,
        FarFieldNorm::RadialCore,
        FarFieldNorm::RadialDepth,
        FarFieldNorm::Saturated,
        FarFieldNorm::Shell,
        FarFieldNorm::ShellFloor,
    ];
    match rng.gen_range(0..13) {
        k @ 0..=2 => FarWeight::Fixed([1.0, 0.1, 0.02][k]),
        k => FarWeight::Normalised {
            norm: RULES[k - 3],
            gain: rng.gen_range(0.5..20.0),
        },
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
    let state = state_at(p0, &mut rng, ang);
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
        let q = [p0[0] + d * dir[0], p0[1] + d * dir[1], p0[2] + d * dir[2]];
        let v = unit(&mut rng);
        let moving = rng.gen_bool(0.5);
        neighbours.push(NeighbourTrack {
            agent: a + 1,
            positions: track(q, v, moving, step, horizon),
        });
    }
    let mut far_points = Vec::new();
    for _ in 0..rng.gen_range(0..40) {
        let dir = unit(&mut rng);
        let d = rng.gen_range(0.95..5.0);
        far_points.push([p0[0] + d * dir[0], p0[1] + d * dir[1], p0[2] + d * dir[2]]);
    }
    let weight = random_far_weight(&mut rng);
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
        obstacles: Vec::new(),
    };
    (pb, far_points)
}

/// The 12 directions of a face-centred cubic shell (the nearest neighbours
/// of a close packing), unnormalised.
const FCC_SHELL: [[f64; 3]; 12] = [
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

/// An agent inside an aggregated swarm: about 12 members around dbar and
/// the rest of an n-agent swarm as far field.
pub fn aggregated(seed: u64, n: usize) -> LocalProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p0 = [0.05, -0.02, 0.03];
    let mut neighbours = Vec::new();
    let mut far = Vec::new();
    let mut a = 1;
    // Jittered close packing: fcc-like shell of 12 at about 0.75-0.85 m.
    for s in FCC_SHELL {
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
        obstacles: Vec::new(),
    }
}

/// An agent at (or very near) a local minimum of its stage cost inside an
/// aggregated swarm: about 12 cluster members of a jittered close packing
/// at 0.55-0.85 m, most holding still, some drifting by one step per step,
/// and a weak far field. Near such an equilibrium the costs of sequences
/// differ only at second order and staying in place (hold or any rotation)
/// is often optimal, with exact ties between the many sequences that never
/// move: the hard case for pruning, which [`problem`] rarely produces.
pub fn equilibrium(seed: u64, horizon: usize, policy: Policy) -> LocalProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = ModelParams::default();
    let step = model.vbar * model.dt;
    let cost = swarm_clf::PairCost::new(DBAR, DLOW);
    let shell = FCC_SHELL;
    let centre = [
        rng.gen_range(-2.0..2.0),
        rng.gen_range(-2.0..2.0),
        rng.gen_range(-2.0..2.0),
    ];
    let keep = rng.gen_range(9..=12);
    let mut members: Vec<[f64; 3]> = Vec::new();
    for s in shell.iter().take(keep) {
        let d: f64 = rng.gen_range(0.55..0.85);
        let j = unit(&mut rng);
        let a = rng.gen_range(0.0..0.15);
        let n = [
            s[0] / 2f64.sqrt() + a * j[0],
            s[1] / 2f64.sqrt() + a * j[1],
            s[2] / 2f64.sqrt() + a * j[2],
        ];
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        members.push([
            centre[0] + d * n[0] / l,
            centre[1] + d * n[1] / l,
            centre[2] + d * n[2] / l,
        ]);
    }
    let mut far_points = Vec::new();
    for _ in 0..rng.gen_range(0..12) {
        let dir = unit(&mut rng);
        let d = rng.gen_range(1.2..3.0);
        far_points.push([
            centre[0] + d * dir[0],
            centre[1] + d * dir[1],
            centre[2] + d * dir[2],
        ]);
    }
    let weight = [0.02, 0.05, 0.1][rng.gen_range(0..3)];
    // Descend to the local minimum of the stage cost (members and exact far
    // field), with a backtracking step.
    let f = |p: &[f64; 3]| -> (f64, [f64; 3]) {
        let mut v = 0.0;
        let mut g = [0.0; 3];
        for (q, w) in members
            .iter()
            .map(|q| (q, 1.0))
            .chain(far_points.iter().map(|q| (q, weight)))
        {
            let r = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            if d <= DLOW + 1e-3 {
                return (f64::INFINITY, g);
            }
            v += w * cost.value(d);
            let v1 = w * cost.derivative(d);
            for k in 0..3 {
                g[k] += v1 * r[k] / d;
            }
        }
        (v, g)
    };
    let mut p = centre;
    let (mut fv, mut g) = f(&p);
    let mut alpha = 0.01;
    for _ in 0..600 {
        let trial = [
            p[0] - alpha * g[0],
            p[1] - alpha * g[1],
            p[2] - alpha * g[2],
        ];
        let (tv, tg) = f(&trial);
        if tv < fv {
            p = trial;
            fv = tv;
            g = tg;
            alpha *= 1.5;
        } else {
            alpha *= 0.5;
            if alpha < 1e-12 {
                break;
            }
        }
    }
    // Exactly at the minimum, or off it by up to a few steps.
    let off = [0.0, 1e-6, 1e-5, 1e-4, 1e-3, 3e-3][rng.gen_range(0..6)];
    let j = unit(&mut rng);
    let p0 = [p[0] + off * j[0], p[1] + off * j[1], p[2] + off * j[2]];
    let mut neighbours = Vec::new();
    for (a, q0) in members.iter().enumerate() {
        let v = unit(&mut rng);
        let moving = rng.gen_bool(0.15);
        neighbours.push(NeighbourTrack {
            agent: a + 1,
            positions: track(*q0, v, moving, step, horizon),
        });
    }
    let far = FarFieldSummary::from_points(p0, far_points.iter(), DBAR, weight);
    let ang = |rng: &mut ChaCha8Rng, b: f64| {
        if rng.gen_bool(0.2) {
            let s = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            s * (b - rng.gen_range(0.0..0.004))
        } else if rng.gen_bool(0.3) {
            0.0
        } else {
            rng.gen_range(-b..b)
        }
    };
    let state = state_at(p0, &mut rng, ang);
    LocalProblem {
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
        obstacles: Vec::new(),
    }
}
