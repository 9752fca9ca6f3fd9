//! The truth integration with disturbances, and the measured states the
//! agents plan from (issue 20; `docs/robustness.md`).
//!
//! [`Truth::advance`] is the one place the swarm's true state moves: `swarm
//! sim` ([`crate::Simulation::apply`]) and the coordinator both call it, so
//! a lockstep `swarm run` stays byte-identical to `swarm sim` with every
//! disturbance. [`Truth::measure`] is the one place measured states are
//! made from the truth.
//!
//! Every random number is a pure function of (seed, stream, agent, step,
//! component) — a SplitMix64 hash, no generator state — so the two paths
//! draw the same numbers whatever order they visit the agents in. The only
//! state is a gust's (its direction and when it ends), advanced at every
//! step for every agent in both paths alike.
//!
//! With `disturbance = none` the truth is eq. 8 exactly ([`swarm_model::step`]);
//! with `noise = none` the measured state is the true state bit for bit.

use swarm_config::{Config, Disturbance, Noise};
use swarm_model::{step, Mode, ModelParams, State};

/// Stream tags: the disturbance, the gusts and the measurement noise draw
/// from separate streams.
const STREAM_DISTURBANCE: u64 = 0x6469_7374_7572_6231;
const STREAM_GUST: u64 = 0x6775_7374_7374_7231;
const STREAM_NOISE: u64 = 0x6e6f_6973_6573_7431;

use swarm_control::network::{hash, unit};

/// A uniform number in (0, 1] (for logarithms).
#[inline]
fn open_unit(h: u64) -> f64 {
    ((h >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Three independent standard normal numbers (Box-Muller) from `base`.
fn normal3(base: &[u64; 4]) -> [f64; 3] {
    let u = |c: u64| hash(&[base[0], base[1], base[2], base[3], c]);
    let (r1, a1) = (
        (-2.0 * open_unit(u(0)).ln()).sqrt(),
        std::f64::consts::TAU * unit(u(1)),
    );
    let (r2, a2) = (
        (-2.0 * open_unit(u(2)).ln()).sqrt(),
        std::f64::consts::TAU * unit(u(3)),
    );
    [r1 * a1.cos(), r1 * a1.sin(), r2 * a2.cos()]
}

/// A uniform direction (unit vector) from `base`.
fn direction(base: &[u64; 4]) -> [f64; 3] {
    let z = 2.0 * unit(hash(&[base[0], base[1], base[2], base[3], 10])) - 1.0;
    let a = std::f64::consts::TAU * unit(hash(&[base[0], base[1], base[2], base[3], 11]));
    let r = (1.0 - z * z).max(0.0).sqrt();
    [r * a.cos(), r * a.sin(), z]
}

/// A uniform point of the ball of radius `radius` from `base`.
fn in_ball(base: &[u64; 4], radius: f64) -> [f64; 3] {
    let d = direction(base);
    let r = radius * unit(hash(&[base[0], base[1], base[2], base[3], 12])).cbrt();
    [r * d[0], r * d[1], r * d[2]]
}

/// An isotropic Gaussian vector of RMS norm `rms` (per axis rms / sqrt 3).
fn gaussian(base: &[u64; 4], rms: f64) -> [f64; 3] {
    let s = rms / 3f64.sqrt();
    let g = normal3(base);
    [s * g[0], s * g[1], s * g[2]]
}

/// One agent's current gust.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Gust {
    /// Index of the gust (0, 1, ...).
    index: u64,
    /// First step after it.
    until: u64,
    /// Its velocity (m/s).
    v: [f64; 3],
}

/// The swarm's true dynamics: eq. 8 plus the configured disturbance, and
/// the measurement of the states the agents plan from.
#[derive(Clone, Debug)]
pub struct Truth {
    model: ModelParams,
    disturbance: Disturbance,
    magnitude: f64,
    dist_seed: u64,
    gust_mean_steps: f64,
    gusts: Vec<Option<Gust>>,
    noise: Noise,
    noise_magnitude: f64,
    noise_seed: u64,
}

impl Truth {
    /// The dynamics of `cfg` (validated).
    pub fn new(cfg: &Config) -> Truth {
        Truth {
            model: swarm_control::model_params(cfg),
            disturbance: cfg.disturbance,
            magnitude: cfg.disturbance_magnitude,
            dist_seed: hash(&[cfg.seed, cfg.disturbance_seed]),
            gust_mean_steps: cfg.gust_mean_s / cfg.dt,
            gusts: vec![None; cfg.agents],
            noise: cfg.noise,
            noise_magnitude: cfg.noise_magnitude,
            noise_seed: hash(&[cfg.seed, cfg.noise_seed]),
        }
    }

    /// Whether the measured states differ from the truth.
    pub fn is_noisy(&self) -> bool {
        self.noise != Noise::None
    }

    /// The disturbance velocity (world frame, m/s) on `agent` over step `k`
    /// (call with k = 0, 1, 2, ... for every agent: a gust is stateful).
    pub fn disturbance(&mut self, agent: usize, k: u64) -> [f64; 3] {
        let base = [self.dist_seed, STREAM_DISTURBANCE, agent as u64, k];
        match self.disturbance {
            Disturbance::None => [0.0; 3],
            Disturbance::Uniform => in_ball(&base, self.magnitude),
            Disturbance::Gaussian => gaussian(&base, self.magnitude),
            Disturbance::Gust => {
                let (seed, mean, mag) = (self.dist_seed, self.gust_mean_steps, self.magnitude);
                let Some(slot) = self.gusts.get_mut(agent) else {
                    return [0.0; 3];
                };
                let mut g = slot.unwrap_or(Gust {
                    index: u64::MAX,
                    until: 0,
                    v: [0.0; 3],
                });
                while k >= g.until {
                    let index = g.index.wrapping_add(1);
                    let b = [seed, STREAM_GUST, agent as u64, index];
                    // Exponential hold time, at least one step.
                    let hold = (-mean * open_unit(hash(&[b[0], b[1], b[2], b[3], 20])).ln())
                        .round()
                        .clamp(1.0, 1e12) as u64;
                    let d = direction(&b);
                    g = Gust {
                        index,
                        until: g.until.saturating_add(hold),
                        v: [mag * d[0], mag * d[1], mag * d[2]],
                    };
                }
                *slot = Some(g);
                g.v
            }
        }
    }

    /// Advances the true states over step `k`: eq. 8 under each agent's
    /// applied mode, plus `T d` on the position for the disturbance `d`.
    pub fn advance(&mut self, states: &mut [State], applied: &[Mode], k: u64) {
        let none = self.disturbance == Disturbance::None;
        for (i, x) in states.iter_mut().enumerate() {
            let mode = applied.get(i).copied().unwrap_or(Mode::HOLD);
            *x = step(x, mode, &self.model);
            if !none {
                let d = self.disturbance(i, k);
                for (v, dv) in x.iter_mut().zip(d) {
                    *v += self.model.dt * dv;
                }
            }
        }
    }

    /// The states the agents plan from at step `k`: the truth, plus the
    /// measurement noise on each position, into `out`.
    pub fn measure(&self, truth: &[State], k: u64, out: &mut Vec<State>) {
        out.clear();
        out.extend_from_slice(truth);
        if self.noise == Noise::None {
            return;
        }
        for (i, x) in out.iter_mut().enumerate() {
            let base = [self.noise_seed, STREAM_NOISE, i as u64, k];
            let e = match self.noise {
                Noise::None => [0.0; 3],
                Noise::Uniform => in_ball(&base, self.noise_magnitude),
                Noise::Gaussian => gaussian(&base, self.noise_magnitude),
            };
            for (v, ev) in x.iter_mut().zip(e) {
                *v += ev;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(d: &str, mag: &str) -> Config {
        let mut c = Config {
            agents: 4,
            ..Config::default()
        };
        c.set("disturbance", d).unwrap();
        c.set("disturbance_magnitude", mag).unwrap();
        c.validate().unwrap();
        c
    }

    fn norm(v: [f64; 3]) -> f64 {
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    #[test]
    fn no_disturbance_is_eq_8_exactly() {
        let c = Config::default();
        let mut t = Truth::new(&c);
        let model = swarm_control::model_params(&c);
        let x0: State = [0.3, -1.0, 2.0, 0.1, -0.2, 0.5];
        let mut xs = vec![x0; 3];
        let modes = [Mode::ALL[1], Mode::ALL[5], Mode::ALL[9]];
        t.advance(&mut xs, &modes, 0);
        for (x, m) in xs.iter().zip(modes) {
            assert_eq!(x.map(f64::to_bits), step(&x0, m, &model).map(f64::to_bits));
        }
        let mut out = Vec::new();
        t.measure(&xs, 0, &mut out);
        assert!(out == xs);
    }

    #[test]
    fn uniform_is_bounded_and_gaussian_has_its_rms() {
        let mut t = Truth::new(&cfg("uniform", "0.05"));
        let mut max: f64 = 0.0;
        for k in 0..2000 {
            for i in 0..4 {
                max = max.max(norm(t.disturbance(i, k)));
            }
        }
        assert!(max <= 0.05 && max > 0.045, "max {max}");
        let mut t = Truth::new(&cfg("gaussian", "0.05"));
        let mut sq = 0.0;
        let mut mean = [0.0; 3];
        let count = 8000.0;
        for k in 0..2000 {
            for i in 0..4 {
                let d = t.disturbance(i, k);
                sq += norm(d).powi(2);
                for (m, dv) in mean.iter_mut().zip(d) {
                    *m += dv / count;
                }
            }
        }
        let rms = (sq / count).sqrt();
        assert!((rms - 0.05).abs() < 0.002, "rms {rms}");
        assert!(mean.iter().all(|m| m.abs() < 0.002), "mean {mean:?}");
    }

    #[test]
    fn gusts_hold_a_direction_for_a_random_time() {
        let mut c = cfg("gust", "0.03");
        c.set("gust_mean_s", "0.2").unwrap(); // 20 steps
        let mut t = Truth::new(&c);
        let mut changes = 0;
        let mut prev = t.disturbance(0, 0);
        assert!((norm(prev) - 0.03).abs() < 1e-12);
        for k in 1..4000 {
            let d = t.disturbance(0, k);
            assert!((norm(d) - 0.03).abs() < 1e-12);
            if d != prev {
                changes += 1;
            }
            prev = d;
        }
        // About 4000 / 20 = 200 gusts.
        assert!((120..300).contains(&changes), "{changes} changes");
        // Another agent has its own gusts.
        let mut t2 = Truth::new(&c);
        assert_ne!(t2.disturbance(1, 0), t2.disturbance(0, 0));
    }

    #[test]
    fn draws_depend_on_agent_step_and_seed_only() {
        let c = cfg("uniform", "0.05");
        let mut a = Truth::new(&c);
        let mut b = Truth::new(&c);
        // Visiting order does not matter.
        let fwd: Vec<_> = (0..4).map(|i| a.disturbance(i, 9)).collect();
        let back: Vec<_> = (0..4).rev().map(|i| b.disturbance(i, 9)).collect();
        assert!(fwd.iter().eq(back.iter().rev()));
        assert_ne!(fwd[0], fwd[1]);
        let mut c2 = c.clone();
        c2.set("disturbance_seed", "1").unwrap();
        assert_ne!(Truth::new(&c2).disturbance(0, 9), fwd[0]);
        let mut c3 = c.clone();
        c3.seed = 2;
        assert_ne!(Truth::new(&c3).disturbance(0, 9), fwd[0]);
    }

    #[test]
    fn measurement_noise_moves_positions_only_within_its_bound() {
        let mut c = Config::default();
        c.set("noise", "uniform").unwrap();
        c.set("noise_magnitude", "0.02").unwrap();
        let t = Truth::new(&c);
        let truth = vec![[1.0, 2.0, 3.0, 0.1, 0.2, 0.3]; 20];
        let mut m = Vec::new();
        t.measure(&truth, 5, &mut m);
        let mut again = Vec::new();
        t.measure(&truth, 5, &mut again);
        assert!(m == again, "not deterministic");
        for (x, y) in m.iter().zip(&truth) {
            let e = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
            assert!(norm(e) <= 0.02 && norm(e) > 0.0);
            assert_eq!(&x[3..], &y[3..]);
        }
        t.measure(&truth, 6, &mut again);
        assert!(m != again, "the same noise at two steps");
    }
}
