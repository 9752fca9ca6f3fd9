//! Where the obstacles are (issue 20; `docs/robustness.md`): a pure
//! function of the step, computed by `swarm sim` and by the coordinator
//! (which broadcasts it), and the check that no agent starts inside one.

use swarm_config::{Config, ConfigError, Num, Obstacle};
use swarm_control::ObstacleState;

/// `a + s (b - a)`.
fn lerp(a: &[f64; 3], b: &[f64; 3], s: f64) -> [f64; 3] {
    [
        a[0] + s * (b[0] - a[0]),
        a[1] + s * (b[1] - a[1]),
        a[2] + s * (b[2] - a[2]),
    ]
}

/// Obstacle `o` at time `t` (s): its centre and velocity.
pub fn obstacle_at(o: &Obstacle, t: f64) -> ObstacleState {
    if o.waypoints.is_empty() {
        return ObstacleState {
            centre: [
                o.centre[0] + o.velocity[0] * t,
                o.centre[1] + o.velocity[1] * t,
                o.centre[2] + o.velocity[2] * t,
            ],
            velocity: o.velocity,
            radius: o.radius,
        };
    }
    // The loop centre -> w_0 -> ... -> w_last -> centre at `speed`.
    let mut points = Vec::with_capacity(o.waypoints.len() + 2);
    points.push(o.centre);
    points.extend_from_slice(&o.waypoints);
    points.push(o.centre);
    let lengths: Vec<f64> = points
        .windows(2)
        .map(|w| swarm_model::distance(&w[0], &w[1]))
        .collect();
    let total: f64 = lengths.iter().sum();
    if total <= 0.0 || o.speed <= 0.0 {
        return ObstacleState {
            centre: o.centre,
            velocity: [0.0; 3],
            radius: o.radius,
        };
    }
    let mut s = (o.speed * t).rem_euclid(total);
    for (w, &len) in points.windows(2).zip(&lengths) {
        if s <= len && len > 0.0 {
            let u = [
                (w[1][0] - w[0][0]) / len,
                (w[1][1] - w[0][1]) / len,
                (w[1][2] - w[0][2]) / len,
            ];
            return ObstacleState {
                centre: lerp(&w[0], &w[1], s / len),
                velocity: [o.speed * u[0], o.speed * u[1], o.speed * u[2]],
                radius: o.radius,
            };
        }
        s -= len;
    }
    ObstacleState {
        centre: o.centre,
        velocity: [0.0; 3],
        radius: o.radius,
    }
}

/// Every obstacle of `cfg` at step `k`, into `out`.
pub fn obstacles_at(cfg: &Config, k: u64, out: &mut Vec<ObstacleState>) {
    out.clear();
    let t = k as f64 * cfg.dt;
    out.extend(cfg.obstacles.iter().map(|o| obstacle_at(o, t)));
}

/// [`Config::validate`] plus what needs the start states: no agent starts
/// within an obstacle's radius plus `obstacle_margin` (exit 2, naming the
/// obstacle, its radius and the agent's start point).
pub fn validate(cfg: &Config) -> Result<(), ConfigError> {
    cfg.validate()?;
    if cfg.obstacles.is_empty() {
        return Ok(());
    }
    let starts = crate::initial_states(cfg);
    for (i, o) in cfg.obstacles.iter().enumerate() {
        for (a, x) in starts.iter().enumerate() {
            let p = swarm_model::position(x);
            let d = swarm_model::distance(&p, &o.centre);
            if d <= o.radius + cfg.obstacle_margin {
                return Err(ConfigError::Invalid {
                    key: format!("obstacle[{i}].radius"),
                    value: Num(o.radius).to_string(),
                    reason: format!(
                        "agent {a} starts at [{}, {}, {}], {} m from the centre [{}, {}, {}]: \
                         inside the obstacle's radius plus obstacle_margin = {}",
                        Num(p[0]),
                        Num(p[1]),
                        Num(p[2]),
                        Num(d),
                        Num(o.centre[0]),
                        Num(o.centre[1]),
                        Num(o.centre[2]),
                        Num(cfg.obstacle_margin)
                    ),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacle(centre: [f64; 3]) -> Obstacle {
        Obstacle {
            centre,
            radius: 0.3,
            velocity: [0.0; 3],
            waypoints: Vec::new(),
            speed: 0.0,
        }
    }

    #[test]
    fn fixed_moving_and_looping_obstacles_move_as_described() {
        let o = obstacle([1.0, 2.0, 3.0]);
        assert_eq!(obstacle_at(&o, 50.0).centre, [1.0, 2.0, 3.0]);
        let mut v = o.clone();
        v.velocity = [0.1, 0.0, -0.2];
        let s = obstacle_at(&v, 10.0);
        assert!((s.centre[0] - 2.0).abs() < 1e-12 && (s.centre[2] - 1.0).abs() < 1e-12);
        assert_eq!(s.velocity, [0.1, 0.0, -0.2]);
        // A square loop of side 1 at 0.5 m/s: 8 s per lap.
        let mut w = obstacle([0.0; 3]);
        w.waypoints = vec![[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        w.speed = 0.5;
        let at = |t: f64| obstacle_at(&w, t).centre;
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-9);
        assert!(close(at(1.0), [0.5, 0.0, 0.0]));
        assert!(close(at(3.0), [1.0, 0.5, 0.0]));
        assert!(close(at(7.0), [0.0, 0.5, 0.0]));
        assert!(close(at(9.0), [0.5, 0.0, 0.0]));
        assert!(close(obstacle_at(&w, 3.0).velocity, [0.0, 0.5, 0.0]));
    }

    #[test]
    fn an_agent_starting_inside_an_obstacle_is_refused_naming_it() {
        let mut cfg = Config {
            agents: 10,
            ..Config::default()
        };
        let start = swarm_model::position(&crate::initial_states(&cfg)[3]);
        cfg.obstacles = vec![obstacle([start[0] + 0.1, start[1], start[2]])];
        cfg.validate().unwrap();
        let e = validate(&cfg).unwrap_err().to_string();
        assert!(
            e.contains("obstacle[0].radius") && e.contains("agent 3"),
            "{e}"
        );
        // Between the grid points it is fine.
        cfg.obstacles = vec![obstacle([0.5, 0.5, 0.5])];
        validate(&cfg).unwrap();
    }
}
