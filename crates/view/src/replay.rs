//! A run directory turned into what the replay page carries: decimated,
//! quantised frames, the metric curves and the faults.
//!
//! **Frames.** A run of K steps has K + 1 recorded states per agent
//! (`trajectory.bin`). The page keeps at most F of them (the frame budget,
//! [`DEFAULT_FRAMES`] = 500 per run): frame j is state
//! `k_j = round(j K / (F - 1))`, j = 0..F-1, so the first and the last state
//! are always kept and the spacing is even to within one step. Every agent
//! moves at most vbar (0.1 m/s) per second of flight, so at the default
//! 100 s / 500 frames (one frame per 0.2 s) an agent moves at most 2 cm
//! between frames, 2.5% of dbar: nothing the eye could see is dropped. The
//! time, μa and μp shown at a frame are the exact values of state k_j.
//!
//! **Quantisation.** Positions are stored per axis as 16-bit unsigned
//! integers over the run's bounding box: `q = round((x - lo) / s)`,
//! `s = (hi - lo) / 65535`, decoded as `x = lo + q s`, so the error is at most
//! s / 2 (0.05 mm on a 6 m box). Frame-major, agent, axis; little-endian;
//! base64 in the page. 6 bytes per agent and frame: n = 150 at 500 frames is
//! 450 kB of positions (600 kB as base64).
//!
//! **Curves.** μa(t) and μp(t) from `metrics.csv`, at most
//! `clamp(2 F, 200, 1000)` points (evenly strided, the last state kept),
//! rounded to 5 decimals.
//!
//! **Faults.** From `summary.json`'s `faults`: an agent is drawn as failed
//! (a held-still obstacle, grey) from the step of a fault until a fault of
//! it whose cause starts with `rejoined`.

use crate::error::ViewError;
use serde::Serialize;
use std::path::Path;
use swarm_output::{MetricsRow, Summary, Trajectory};

/// Default frame budget of one run.
pub const DEFAULT_FRAMES: usize = 500;

/// Agent-frames one page holds at most (6 bytes each): the frames of every
/// run of an experiment directory are cut to `budget / sum(n)` (but at least
/// 2, the first and the last state), so a page stays under ~8 MB.
pub const PAGE_AGENT_FRAMES: usize = 1_000_000;

/// The states `k_j` kept as frames: `min(states, budget)` indices
/// `round(j (states - 1) / (F - 1))`, strictly increasing, first and last kept.
pub fn frame_indices(states: usize, budget: usize) -> Vec<usize> {
    if states == 0 {
        return Vec::new();
    }
    let f = states.min(budget.max(2));
    if f == 1 {
        return vec![0];
    }
    let last = (states - 1) as u128;
    (0..f as u128)
        .map(|j| ((2 * j * last + (f as u128 - 1)) / (2 * (f as u128 - 1))) as usize)
        .collect()
}

/// Per-axis quantisation of positions to `u16` over `[lo, lo + 65535 s]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantiser {
    /// Lower corner of the box, m.
    pub lo: [f64; 3],
    /// Step per unit, m (0 on an axis where every position is the same).
    pub scale: [f64; 3],
}

impl Quantiser {
    /// The quantiser of the box `[lo, hi]`.
    pub fn new(lo: [f64; 3], hi: [f64; 3]) -> Quantiser {
        Quantiser {
            lo,
            scale: std::array::from_fn(|d| (hi[d] - lo[d]).max(0.0) / 65535.0),
        }
    }

    /// `round((x - lo) / s)`, clamped to the `u16` range.
    pub fn encode(&self, p: [f64; 3]) -> [u16; 3] {
        std::array::from_fn(|d| {
            if self.scale[d] > 0.0 {
                ((p[d] - self.lo[d]) / self.scale[d])
                    .round()
                    .clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
    }

    /// `lo + q s`.
    pub fn decode(&self, q: [u16; 3]) -> [f64; 3] {
        std::array::from_fn(|d| self.lo[d] + q[d] as f64 * self.scale[d])
    }
}

/// One failure interval of an agent, in steps: failed from `from` until
/// `until` (exclusive; `None`: to the end).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FailedSpan {
    /// Agent index.
    pub agent: usize,
    /// First failed step.
    pub from: u64,
    /// Step at which it rejoined.
    pub until: Option<u64>,
}

/// Headline numbers of the run shown beside the replay.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Headline {
    /// Final μa.
    pub mu_a: f64,
    /// Final μp.
    pub mu_p: f64,
    /// Smallest pair distance over the run, m.
    pub min_distance_m: f64,
    /// States with a pair at or below dlow.
    pub collisions: u64,
    /// First time μa reached 1, s.
    pub time_to_aggregate_s: Option<f64>,
    /// Mean solve time, s.
    pub solve_time_mean_s: f64,
}

/// What the page carries of one run (serialised into it as JSON).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReplay {
    /// Name in the run picker (the directory's name).
    pub name: String,
    /// Strategy as the paper spells it (`dSMPC`, ...).
    pub strategy: String,
    /// Number of agents n.
    pub n: usize,
    /// Seed of the initial condition.
    pub seed: u64,
    /// Sampling time T, s.
    pub dt: f64,
    /// Steps K of the run (K + 1 recorded states).
    pub steps: u64,
    /// Reference distance dbar, m: the diameter the agents are drawn with.
    pub dbar: f64,
    /// Lower bound dlow, m (shown only).
    pub dlow: Option<f64>,
    /// Best-known packing density μp* for n, if known.
    pub mu_p_opt: Option<f64>,
    /// State index `k_j` of each frame.
    pub frame_step: Vec<u64>,
    /// Quantiser lower corner.
    pub lo: [f64; 3],
    /// Quantiser step per axis.
    pub scale: [f64; 3],
    /// Positions: base64 of `u16` little-endian, `[frame][agent][axis]`.
    pub pos: String,
    /// μa at each frame's state (None where `metrics.csv` has no row).
    pub mu_a: Vec<Option<f64>>,
    /// μp at each frame's state.
    pub mu_p: Vec<Option<f64>>,
    /// Curve times, s.
    pub curve_t: Vec<f64>,
    /// μa curve.
    pub curve_mu_a: Vec<f64>,
    /// μp curve.
    pub curve_mu_p: Vec<f64>,
    /// Failure intervals.
    pub failed: Vec<FailedSpan>,
    /// Headline numbers.
    pub headline: Headline,
}

/// The paper's spelling of a strategy name.
pub(crate) fn strategy_name(s: &str) -> String {
    match s.to_ascii_lowercase().as_str() {
        "dsmpc" => "dSMPC".into(),
        "csmpc" => "cSMPC".into(),
        "dclf" => "dCLF".into(),
        _ => s.to_string(),
    }
}

fn round5(x: f64) -> f64 {
    (x * 1e5).round() / 1e5
}

/// A run directory's files, read and checked.
pub struct RunFiles {
    /// `summary.json`.
    pub summary: Summary,
    /// `trajectory.bin`.
    pub trajectory: Trajectory,
    /// `metrics.csv`.
    pub metrics: Vec<MetricsRow>,
    /// dbar from the summary's configuration.
    pub dbar: f64,
}

impl RunFiles {
    /// Read `summary.json`, `trajectory.bin` and `metrics.csv` of `dir` and
    /// check that they fit together: n ≥ 1 agents, whole states, positions
    /// finite, dt > 0, dbar > 0, the same n in the summary.
    pub fn read(dir: &Path) -> Result<RunFiles, ViewError> {
        let spath = dir.join("summary.json");
        let summary = swarm_output::read_summary(&spath)
            .map_err(|e| ViewError::from_read(spath.clone(), e))?;
        let dbar = summary
            .config
            .get("dbar")
            .and_then(|v| v.as_f64())
            .filter(|d| d.is_finite() && *d > 0.0)
            .ok_or_else(|| {
                ViewError::bad(&spath, "config.dbar is missing or not a positive number")
            })?;
        let tpath = dir.join("trajectory.bin");
        let trajectory = Trajectory::read(&tpath).map_err(|e| {
            match ViewError::from_read(tpath.clone(), e) {
                // bincode's own words for a short file are its Debug text.
                ViewError::BadData { path, message } if message.contains("UnexpectedEof") => {
                    ViewError::BadData {
                        path,
                        message: "the file ends before the data it announces (truncated, or not \
                                  a trajectory.bin written by swarm)"
                            .into(),
                    }
                }
                other => other,
            }
        })?;
        check_trajectory(&trajectory, summary.n_agents).map_err(|m| ViewError::bad(&tpath, m))?;
        let mpath = dir.join("metrics.csv");
        let metrics = swarm_output::read_metrics(&mpath)
            .map_err(|e| ViewError::from_read(mpath.clone(), e))?;
        if metrics.is_empty() {
            return Err(ViewError::bad(&mpath, "no data rows"));
        }
        Ok(RunFiles {
            summary,
            trajectory,
            metrics,
            dbar,
        })
    }
}

/// Why a decoded trajectory cannot be replayed, if it cannot.
fn check_trajectory(t: &Trajectory, n_summary: usize) -> Result<(), String> {
    let n = t.n_agents;
    if n == 0 {
        return Err("n_agents is 0".into());
    }
    if n != n_summary {
        return Err(format!(
            "n_agents = {n} but summary.json says n_agents = {n_summary}"
        ));
    }
    if !(t.dt.is_finite() && t.dt > 0.0) {
        return Err(format!("dt = {} is not a positive number", t.dt));
    }
    if t.states.is_empty() || !t.states.len().is_multiple_of(n) {
        return Err(format!(
            "{} states is not a positive multiple of n_agents = {n}",
            t.states.len()
        ));
    }
    if let Some(k) = t
        .states
        .iter()
        .position(|s| !(s[0].is_finite() && s[1].is_finite() && s[2].is_finite()))
    {
        return Err(format!(
            "agent {} at step {} has a non-finite position",
            k % n,
            k / n
        ));
    }
    Ok(())
}

/// Failure intervals from the summary's faults.
pub(crate) fn failed_spans(summary: &Summary) -> Vec<FailedSpan> {
    let mut faults = summary.faults.clone();
    faults.sort_by_key(|f| (f.agent, f.step));
    let mut out: Vec<FailedSpan> = Vec::new();
    for f in faults {
        let open = out
            .iter_mut()
            .rev()
            .find(|s| s.agent == f.agent && s.until.is_none());
        if f.cause.starts_with("rejoined") {
            if let Some(s) = open {
                s.until = Some(f.step);
            }
        } else if f.cause.starts_with("restarted") {
            // A new process said hello; it is failed until it plans again.
        } else if open.is_none() {
            out.push(FailedSpan {
                agent: f.agent,
                from: f.step,
                until: None,
            });
        }
    }
    out
}

/// Base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

impl RunReplay {
    /// The replay of a run's files with at most `frames` frames.
    pub fn from_files(name: &str, f: &RunFiles, frames: usize) -> RunReplay {
        let t = &f.trajectory;
        let n = t.n_agents;
        let k1 = t.recorded_states();
        let idx = frame_indices(k1, frames);
        let (lo, hi) = position_bounds(t);
        let q = Quantiser::new(lo, hi);
        let mut bytes = Vec::with_capacity(idx.len() * n * 6);
        for &k in &idx {
            for s in &t.states[k * n..(k + 1) * n] {
                for v in q.encode([s[0], s[1], s[2]]) {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        // Metrics by step (rows are x_0..x_K, but look them up by step).
        let mut by_step: Vec<Option<&MetricsRow>> = vec![None; k1];
        for r in &f.metrics {
            if let Some(slot) = usize::try_from(r.step)
                .ok()
                .and_then(|s| by_step.get_mut(s))
            {
                *slot = Some(r);
            }
        }
        let at = |k: usize, g: fn(&MetricsRow) -> f64| {
            by_step[k].map(g).filter(|v| v.is_finite()).map(round5)
        };
        let curve_max = (2 * idx.len()).clamp(200, 1000);
        let ci = frame_indices(f.metrics.len(), curve_max);
        let rows: Vec<&MetricsRow> = ci
            .iter()
            .map(|&i| &f.metrics[i])
            .filter(|r| r.time_s.is_finite() && r.mu_a.is_finite() && r.mu_p.is_finite())
            .collect();
        let s = &f.summary;
        RunReplay {
            name: name.to_string(),
            strategy: strategy_name(&s.strategy),
            n,
            seed: s.seed,
            dt: t.dt,
            steps: (k1 - 1) as u64,
            dbar: f.dbar,
            dlow: s.config.get("dlow").and_then(|v| v.as_f64()),
            mu_p_opt: s.mu_p_opt,
            frame_step: idx.iter().map(|&k| k as u64).collect(),
            lo: q.lo,
            scale: q.scale,
            pos: base64(&bytes),
            mu_a: idx.iter().map(|&k| at(k, |r| r.mu_a)).collect(),
            mu_p: idx.iter().map(|&k| at(k, |r| r.mu_p)).collect(),
            curve_t: rows.iter().map(|r| round5(r.time_s)).collect(),
            curve_mu_a: rows.iter().map(|r| round5(r.mu_a)).collect(),
            curve_mu_p: rows.iter().map(|r| round5(r.mu_p)).collect(),
            failed: failed_spans(s),
            headline: Headline {
                mu_a: s.mu_a,
                mu_p: s.mu_p,
                min_distance_m: s.min_distance_m,
                collisions: s.collisions,
                time_to_aggregate_s: s.time_to_aggregate_s,
                solve_time_mean_s: s.solve_time_mean_s,
            },
        }
    }
}

/// The smallest box holding every recorded position of a trajectory:
/// `(lo, hi)` per axis (infinite bounds when it holds no state).
pub(crate) fn position_bounds(t: &Trajectory) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for s in &t.states {
        for d in 0..3 {
            lo[d] = lo[d].min(s[d]);
            hi[d] = hi[d].max(s[d]);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_keep_first_and_last_and_are_even() {
        assert!(frame_indices(0, 500).is_empty());
        assert_eq!(frame_indices(1, 500), vec![0]);
        assert_eq!(frame_indices(3, 500), vec![0, 1, 2]);
        assert_eq!(frame_indices(10, 2), vec![0, 9]);
        // budget below 2 still keeps first and last
        assert_eq!(frame_indices(10, 0), vec![0, 9]);
        for (states, budget) in [
            (10_001, 500),
            (10_001, 33),
            (777, 500),
            (501, 500),
            (2, 500),
        ] {
            let v = frame_indices(states, budget);
            assert_eq!(v.len(), states.min(budget));
            assert_eq!(v[0], 0);
            assert_eq!(*v.last().unwrap(), states - 1);
            let ideal = (states - 1) as f64 / (v.len() - 1) as f64;
            for w in v.windows(2) {
                let gap = (w[1] - w[0]) as f64;
                assert!(w[1] > w[0]);
                assert!(
                    (gap - ideal).abs() <= 1.0,
                    "{states} {budget}: gap {gap} vs {ideal}"
                );
            }
        }
        // 100 s at T = 0.01: one frame every 20 steps (0.2 s), give or take one.
        let v = frame_indices(10_001, 500);
        assert!(v.windows(2).all(|w| (20..=21).contains(&(w[1] - w[0]))));
    }

    #[test]
    fn quantiser_error_is_half_a_step() {
        let q = Quantiser::new([-3.0, -2.0, 5.0], [3.0, 4.5, 5.0]);
        let mut worst = [0.0f64; 3];
        for k in 0..10_000 {
            let t = k as f64 / 9999.0;
            let p = [-3.0 + 6.0 * t, -2.0 + 6.5 * (1.0 - t).powi(3), 5.0];
            let back = q.decode(q.encode(p));
            for d in 0..3 {
                worst[d] = worst[d].max((back[d] - p[d]).abs());
            }
        }
        assert!(worst[0] <= q.scale[0] / 2.0 * (1.0 + 1e-9), "{worst:?}");
        assert!(worst[1] <= q.scale[1] / 2.0 * (1.0 + 1e-9), "{worst:?}");
        assert_eq!(worst[2], 0.0, "a flat axis decodes exactly");
        assert!(q.scale[0] / 2.0 < 5e-5, "0.05 mm on a 6 m box");
        assert_eq!(q.encode([-10.0, 100.0, 5.0]), [0, 65535, 0], "clamped");
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn faults_become_failure_spans() {
        use swarm_output::Fault;
        let mut s: Summary = serde_json::from_value(serde_json::json!({
            "n_agents": 3, "seed": 1, "strategy": "dsmpc", "policy": "full", "solver": "fast",
            "clock": "realtime", "steps": 100, "duration_s": 1.0, "mu_a": 1.0, "mu_p": 0.3,
            "mu_p_opt": null, "mu_p_opt_source": "", "mu_delta": null, "mu_p_time_mean": 0.2,
            "mu_delta_time_mean": null, "time_to_aggregate_s": null, "cost_j": 1.0,
            "solve_time_mean_s": 0.0, "solve_time_p50_s": 0.0, "solve_time_p99_s": 0.0,
            "solve_time_max_s": 0.0, "solves": 0, "min_distance_m": 1.0, "collisions": 0,
            "infeasible_solves": 0, "deadline_misses": 0, "faults": [], "rejected_messages": {},
            "wall_time_s": 1.0, "wall_time_per_step_s": 0.01, "config": {}
        }))
        .unwrap();
        let f = |agent, step, cause: &str| Fault {
            agent,
            step,
            cause: cause.into(),
        };
        s.faults = vec![
            f(2, 10, "process died"),
            f(2, 12, "restarted: a new process said hello"),
            f(2, 15, "rejoined: planning again"),
            f(0, 40, "3 consecutive deadline misses"),
            f(2, 60, "3 consecutive deadline misses"),
        ];
        assert_eq!(
            failed_spans(&s),
            vec![
                FailedSpan {
                    agent: 0,
                    from: 40,
                    until: None
                },
                FailedSpan {
                    agent: 2,
                    from: 10,
                    until: Some(15)
                },
                FailedSpan {
                    agent: 2,
                    from: 60,
                    until: None
                },
            ]
        );
    }
}
