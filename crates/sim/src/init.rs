//! The initial condition (SPEC §1): n distinct points drawn uniformly at
//! random (seeded) from the grid of pitch `init_pitch` inside
//! `[-h, h]^3`, zero attitude. The seed fully determines a run.

use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarm_config::Config;
use swarm_model::State;

/// The start states of a validated configuration.
pub fn initial_states(cfg: &Config) -> Vec<State> {
    let g = cfg.grid_points_per_axis();
    let coord = |k: usize| -cfg.init_half_width + k as f64 * cfg.init_pitch;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let picks = sample(&mut rng, g * g * g, cfg.agents);
    picks
        .into_iter()
        .map(|idx| {
            let (x, y, z) = (idx % g, (idx / g) % g, idx / (g * g));
            [coord(x), coord(y), coord(z), 0.0, 0.0, 0.0]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distinct_grid_points_determined_by_seed() {
        let mut cfg = Config {
            agents: 150,
            ..Config::default()
        };
        let a = initial_states(&cfg);
        assert_eq!(a, initial_states(&cfg));
        for i in 0..a.len() {
            for v in &a[i][..3] {
                assert!(v.abs() <= 3.0 && (v - v.round()).abs() < 1e-12);
            }
            for j in 0..i {
                assert_ne!(a[i][..3], a[j][..3]);
            }
        }
        cfg.seed = 2;
        assert_ne!(a, initial_states(&cfg));
    }
}
