//! Seeded swarm configurations for tests and benchmarks.

use swarm_clf::PairCost;
use swarm_model::{ModelParams, State};

/// SplitMix64: a small seeded generator (no dependency, stable across versions).
#[derive(Clone, Debug)]
pub struct SplitMix(u64);

impl SplitMix {
    /// Generator seeded with `seed`.
    pub fn new(seed: u64) -> SplitMix {
        SplitMix(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Paper Table I model parameters with the project's angle bounds.
pub fn paper_model() -> ModelParams {
    ModelParams::default()
}

/// Paper pair cost: `dbar = 3.5 l = 0.7875`, `dlow = 2 l = 0.45`.
pub fn paper_cost() -> PairCost {
    PairCost::new(3.5 * 0.225, 2.0 * 0.225)
}

/// An aggregated swarm: the `n` points of a cubic grid of pitch 0.8 m
/// nearest its centre, each jittered by up to 0.05 m per axis, level
/// attitude with a random yaw (neighbour distances about 0.7-0.9 m).
pub fn aggregated(n: usize, seed: u64) -> Vec<State> {
    let mut rng = SplitMix::new(seed);
    let side = (n as f64).cbrt().ceil() as i64 + 1;
    let c = (side - 1) as f64 / 2.0;
    let mut pts: Vec<[f64; 3]> = Vec::new();
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                pts.push([
                    (i as f64 - c) * 0.8,
                    (j as f64 - c) * 0.8,
                    (k as f64 - c) * 0.8,
                ]);
            }
        }
    }
    pts.sort_by(|a, b| {
        let na = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        let nb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
        na.total_cmp(&nb).then(a.partial_cmp(b).expect("finite"))
    });
    pts.truncate(n);
    pts.iter()
        .map(|p| {
            [
                p[0] + rng.range(-0.05, 0.05),
                p[1] + rng.range(-0.05, 0.05),
                p[2] + rng.range(-0.05, 0.05),
                0.0,
                0.0,
                rng.range(-std::f64::consts::PI, std::f64::consts::PI),
            ]
        })
        .collect()
}

/// A spread swarm: `n` uniform points in `[-3, 3]^3` at least 1 m apart
/// (rejection sampling), level attitude with a random yaw.
pub fn spread(n: usize, seed: u64) -> Vec<State> {
    let mut rng = SplitMix::new(seed);
    let mut out: Vec<State> = Vec::with_capacity(n);
    while out.len() < n {
        let p = [
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
        ];
        let far = out.iter().all(|q| {
            let d = [(p[0] - q[0]), (p[1] - q[1]), (p[2] - q[2])];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= 1.0
        });
        if far {
            out.push([
                p[0],
                p[1],
                p[2],
                0.0,
                0.0,
                rng.range(-std::f64::consts::PI, std::f64::consts::PI),
            ]);
        }
    }
    out
}
