//! The run directory (SPEC §6): what a finished run leaves behind.
//!
//! | file | content |
//! |---|---|
//! | `summary.json` | [`Summary`]: the headline metrics and the full configuration |
//! | `metrics.csv` | one [`MetricsRow`] per recorded state `x_0 .. x_K` |
//! | `final_state.csv` | `agent,px,py,pz,phi,theta,psi` of `x_K` |
//! | `trajectory.bin` | [`Trajectory`], bincode 2 (standard config, serde) |
//! | `config.toml` | the resolved configuration |
//!
//! A run writes into `DIR.partial` and renames it to `DIR` only when it has
//! completed ([`RunDir::finish`]), so an interrupted or failed run never
//! leaves a directory that looks finished. The trajectory is streamed to
//! disk as the run goes ([`RunDir::trajectory_states`],
//! [`RunDir::trajectory_step`]), not held in memory: a recorder's memory no
//! longer grows with the length of the run. An existing `DIR` is replaced
//! only if it is itself a run directory (it holds `summary.json`).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// One agent fault (SPEC issue 5): which agent, when, why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// Agent index.
    pub agent: usize,
    /// Step at which it was declared failed.
    pub step: u64,
    /// Cause, in words.
    pub cause: String,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub n_agents: usize,
    pub seed: u64,
    pub strategy: String,
    pub policy: String,
    pub solver: String,
    pub clock: String,
    pub steps: u64,
    pub duration_s: f64,
    pub mu_a: f64,
    pub mu_p: f64,
    pub mu_p_opt: Option<f64>,
    pub mu_p_opt_source: String,
    pub mu_delta: Option<f64>,
    pub mu_p_time_mean: f64,
    pub mu_delta_time_mean: Option<f64>,
    pub time_to_aggregate_s: Option<f64>,
    pub cost_j: f64,
    pub solve_time_mean_s: f64,
    pub solve_time_p50_s: f64,
    pub solve_time_p99_s: f64,
    pub solve_time_max_s: f64,
    pub solves: usize,
    pub min_distance_m: f64,
    /// Median nearest-neighbour distance at the end (absent in summaries
    /// written before it existed).
    #[serde(default)]
    pub nn_distance_median_m: Option<f64>,
    pub collisions: u64,
    pub infeasible_solves: u64,
    pub deadline_misses: u64,
    pub faults: Vec<Fault>,
    pub rejected_messages: BTreeMap<String, u64>,
    pub wall_time_s: f64,
    pub wall_time_per_step_s: f64,
    pub config: serde_json::Value,
}

/// One row of `metrics.csv`. Solve times are empty on the row of `x_0`
/// (no solve produced it); row k holds the solves of step k-1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    pub step: u64,
    pub time_s: f64,
    pub mu_a: f64,
    pub mu_p: f64,
    pub cost_v: f64,
    pub min_distance_m: f64,
    pub solve_time_mean_s: Option<f64>,
    pub solve_time_max_s: Option<f64>,
}

/// Header of `metrics.csv`.
pub const METRICS_HEADER: &str =
    "step,time_s,mu_a,mu_p,cost_v,min_distance_m,solve_time_mean_s,solve_time_max_s";

impl MetricsRow {
    fn csv(&self) -> String {
        let o = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
        format!(
            "{},{},{},{},{},{},{},{}",
            self.step,
            self.time_s,
            self.mu_a,
            self.mu_p,
            self.cost_v,
            self.min_distance_m,
            o(self.solve_time_mean_s),
            o(self.solve_time_max_s)
        )
    }

    /// Parse one CSV line (the inverse of what [`RunDir`] writes).
    pub fn parse(line: &str) -> Result<MetricsRow, String> {
        let f: Vec<&str> = line.trim().split(',').collect();
        if f.len() != 8 {
            return Err(format!("expected 8 fields, got {}: {line:?}", f.len()));
        }
        let num = |k: usize| {
            f[k].parse::<f64>()
                .map_err(|e| format!("field {k} {:?}: {e}", f[k]))
        };
        let opt = |k: usize| {
            if f[k].is_empty() {
                Ok(None)
            } else {
                num(k).map(Some)
            }
        };
        Ok(MetricsRow {
            step: f[0].parse().map_err(|e| format!("step {:?}: {e}", f[0]))?,
            time_s: num(1)?,
            mu_a: num(2)?,
            mu_p: num(3)?,
            cost_v: num(4)?,
            min_distance_m: num(5)?,
            solve_time_mean_s: opt(6)?,
            solve_time_max_s: opt(7)?,
        })
    }
}

/// Read a `metrics.csv`.
pub fn read_metrics(path: &Path) -> io::Result<Vec<MetricsRow>> {
    let text = fs::read_to_string(path)?;
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            MetricsRow::parse(l).map_err(|e| {
                io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("{}: {e}", path.display()),
                )
            })
        })
        .collect()
}

/// The full trajectory record: every agent's state at every step, the mode
/// applied, and the solve time of the plan it came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Number of agents n.
    pub n_agents: usize,
    /// Sampling time T.
    pub dt: f64,
    /// `states[k * n + i]` = agent i at step k, k = 0..=K.
    pub states: Vec<[f64; 6]>,
    /// `modes[k * n + i]` = mode applied to agent i at step k, k = 0..K-1.
    pub modes: Vec<u8>,
    /// `solve_times[k * n + i]` = wall time (s) of agent i's solve at step k
    /// (for cSMPC: the central solve, on every agent's slot); NaN where none.
    pub solve_times: Vec<f32>,
}

impl Trajectory {
    /// Number of recorded states per agent (K + 1).
    pub fn recorded_states(&self) -> usize {
        self.states.len().checked_div(self.n_agents).unwrap_or(0)
    }

    /// Agent i's state at step k.
    pub fn state(&self, k: usize, i: usize) -> Option<&[f64; 6]> {
        self.states.get(k * self.n_agents + i)
    }

    /// Read `trajectory.bin`.
    pub fn read(path: &Path) -> io::Result<Trajectory> {
        let f = io::BufReader::new(fs::File::open(path)?);
        let mut f = f;
        bincode::serde::decode_from_std_read(&mut f, bincode::config::standard()).map_err(|e| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: {e}", path.display()),
            )
        })
    }

    /// Write it as `trajectory.bin` (a run streams its trajectory instead:
    /// [`RunDir::trajectory_states`]).
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let mut f = BufWriter::new(fs::File::create(path)?);
        encode_into(self, &mut f)?;
        f.flush()
    }
}

/// Read a `summary.json`.
pub fn read_summary(path: &Path) -> io::Result<Summary> {
    let text = fs::read_to_string(path)?;
    serde_json::from_str(&text).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {e}", path.display()),
        )
    })
}

/// One field of `trajectory.bin` being streamed to a part file.
struct TrajectoryPart {
    path: PathBuf,
    out: BufWriter<fs::File>,
    len: u64,
}

/// Buffer of each trajectory part file: one `write` per ~100 steps of a
/// 150-agent swarm (the states take ~7 KiB per step).
const PART_BUFFER: usize = 1 << 20;

impl TrajectoryPart {
    fn create(path: PathBuf) -> io::Result<TrajectoryPart> {
        let out = BufWriter::with_capacity(PART_BUFFER, fs::File::create(&path)?);
        Ok(TrajectoryPart { path, out, len: 0 })
    }

    /// Appends elements, each encoded exactly as bincode encodes it inside a
    /// `Vec` (no per-element framing), so the part is the `Vec`'s body.
    fn extend<T: Serialize>(&mut self, items: impl IntoIterator<Item = T>) -> io::Result<()> {
        for x in items {
            encode_into(&x, &mut self.out)?;
            self.len += 1;
        }
        Ok(())
    }

    /// Writes the `Vec`'s length and then its body into `to`, and removes
    /// the part file.
    fn append_to(mut self, to: &mut impl Write) -> io::Result<()> {
        self.out.flush()?;
        encode_into(&self.len, to)?;
        io::copy(&mut io::BufReader::new(fs::File::open(&self.path)?), to)?;
        drop(self.out);
        fs::remove_file(&self.path)
    }
}

/// Encodes `x` with the configuration of `trajectory.bin` (bincode 2,
/// standard, serde).
fn encode_into<T: Serialize + ?Sized>(x: &T, to: &mut impl Write) -> io::Result<()> {
    bincode::serde::encode_into_std_write(x, to, bincode::config::standard())
        .map(|_| ())
        .map_err(|e| io::Error::other(e.to_string()))
}

/// `trajectory.bin` written while the run goes: each of the [`Trajectory`]'s
/// vectors streams into its own part file in the partial directory, and
/// [`RunDir::finish`] joins them into exactly the bytes bincode gives the
/// whole struct (fields in order; a `Vec` is its length, then its
/// elements), so [`Trajectory::read`] reads it unchanged.
struct TrajectoryWriter {
    n_agents: usize,
    dt: f64,
    states: TrajectoryPart,
    modes: TrajectoryPart,
    solve_times: TrajectoryPart,
}

impl TrajectoryWriter {
    fn create(dir: &Path, n_agents: usize, dt: f64) -> io::Result<TrajectoryWriter> {
        Ok(TrajectoryWriter {
            n_agents,
            dt,
            states: TrajectoryPart::create(dir.join("trajectory.states.part"))?,
            modes: TrajectoryPart::create(dir.join("trajectory.modes.part"))?,
            solve_times: TrajectoryPart::create(dir.join("trajectory.solve_times.part"))?,
        })
    }

    fn finish(self, path: &Path) -> io::Result<()> {
        let mut f = BufWriter::new(fs::File::create(path)?);
        encode_into(&self.n_agents, &mut f)?;
        encode_into(&self.dt, &mut f)?;
        self.states.append_to(&mut f)?;
        self.modes.append_to(&mut f)?;
        self.solve_times.append_to(&mut f)?;
        f.flush()
    }
}

/// A run directory being written.
pub struct RunDir {
    target: PathBuf,
    partial: PathBuf,
    metrics: BufWriter<fs::File>,
    trajectory: Option<TrajectoryWriter>,
}

/// Why a run directory cannot be used.
#[derive(Debug)]
pub enum RunDirError {
    /// `DIR` exists and is not a previous run's directory.
    NotARunDirectory(PathBuf),
    /// The file system refused.
    Io(PathBuf, io::Error),
}

impl std::fmt::Display for RunDirError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunDirError::NotARunDirectory(p) => write!(
                f,
                "refusing to overwrite {}: it exists and is not a run directory (no summary.json)",
                p.display()
            ),
            RunDirError::Io(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

impl std::error::Error for RunDirError {}

/// Check that `dir` may be (over)written by a run, without touching it.
pub fn check_target(dir: &Path) -> Result<(), RunDirError> {
    if dir.exists() {
        let empty = fs::read_dir(dir)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false);
        if !(dir.is_dir() && (empty || dir.join("summary.json").is_file())) {
            return Err(RunDirError::NotARunDirectory(dir.to_path_buf()));
        }
    }
    Ok(())
}

fn partial_path(dir: &Path) -> PathBuf {
    let mut name = dir
        .file_name()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| "run".into());
    name.push(".partial");
    dir.with_file_name(name)
}

impl RunDir {
    /// Start writing a run that will end up in `dir`.
    pub fn create(dir: &Path) -> Result<RunDir, RunDirError> {
        check_target(dir)?;
        let partial = partial_path(dir);
        let io = |e| RunDirError::Io(partial.clone(), e);
        if partial.exists() {
            fs::remove_dir_all(&partial).map_err(io)?;
        }
        fs::create_dir_all(&partial).map_err(io)?;
        let mut metrics =
            BufWriter::new(fs::File::create(partial.join("metrics.csv")).map_err(io)?);
        writeln!(metrics, "{METRICS_HEADER}").map_err(io)?;
        Ok(RunDir {
            target: dir.to_path_buf(),
            partial,
            metrics,
            trajectory: None,
        })
    }

    /// Start streaming `trajectory.bin` for `n_agents` agents sampled every
    /// `dt` seconds (replaces a trajectory started before). Without it the
    /// finished directory has no `trajectory.bin`.
    pub fn start_trajectory(&mut self, n_agents: usize, dt: f64) -> io::Result<()> {
        self.trajectory = Some(TrajectoryWriter::create(&self.partial, n_agents, dt)?);
        Ok(())
    }

    /// Append the states of one recorded step (`x_k`, every agent in order).
    pub fn trajectory_states(&mut self, states: &[[f64; 6]]) -> io::Result<()> {
        match &mut self.trajectory {
            Some(t) => t.states.extend(states),
            None => Ok(()),
        }
    }

    /// Append one step's applied mode indices and solve times (every agent in
    /// order; NaN where none).
    pub fn trajectory_step(
        &mut self,
        modes: impl IntoIterator<Item = u8>,
        solve_times: impl IntoIterator<Item = f32>,
    ) -> io::Result<()> {
        match &mut self.trajectory {
            Some(t) => {
                t.modes.extend(modes)?;
                t.solve_times.extend(solve_times)
            }
            None => Ok(()),
        }
    }

    /// Where files are being written now.
    pub fn partial_dir(&self) -> &Path {
        &self.partial
    }

    /// Append one metrics row.
    pub fn metrics_row(&mut self, row: &MetricsRow) -> io::Result<()> {
        writeln!(self.metrics, "{}", row.csv())
    }

    /// Write the remaining files and move the directory into place.
    pub fn finish(
        mut self,
        summary: &Summary,
        final_states: &[[f64; 6]],
        config_toml: &str,
    ) -> Result<PathBuf, RunDirError> {
        let p = self.partial.clone();
        let io = |e| RunDirError::Io(p.clone(), e);
        self.metrics.flush().map_err(io)?;
        let json = serde_json::to_string_pretty(summary)
            .map_err(|e| io(io::Error::other(e.to_string())))?;
        fs::write(p.join("summary.json"), json + "\n").map_err(io)?;
        let mut fs_csv = String::from("agent,px,py,pz,phi,theta,psi\n");
        for (i, x) in final_states.iter().enumerate() {
            fs_csv.push_str(&format!(
                "{i},{},{},{},{},{},{}\n",
                x[0], x[1], x[2], x[3], x[4], x[5]
            ));
        }
        fs::write(p.join("final_state.csv"), fs_csv).map_err(io)?;
        if let Some(t) = self.trajectory.take() {
            t.finish(&p.join("trajectory.bin")).map_err(io)?;
        }
        fs::write(p.join("config.toml"), config_toml).map_err(io)?;
        if self.target.exists() {
            fs::remove_dir_all(&self.target)
                .map_err(|e| RunDirError::Io(self.target.clone(), e))?;
        }
        fs::rename(&p, &self.target).map_err(|e| RunDirError::Io(self.target.clone(), e))?;
        Ok(self.target.clone())
    }

    /// Give up: remove the partial directory.
    pub fn abandon(self) {
        let _ = fs::remove_dir_all(&self.partial);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_row_round_trips() {
        let r = MetricsRow {
            step: 3,
            time_s: 0.03,
            mu_a: 0.5,
            mu_p: 0.1234567890123,
            cost_v: 12.5,
            min_distance_m: 0.9,
            solve_time_mean_s: Some(2.5e-6),
            solve_time_max_s: None,
        };
        assert_eq!(MetricsRow::parse(&r.csv()).unwrap(), r);
        assert!(MetricsRow::parse("1,2,3").is_err());
    }

    /// A trajectory with `n` agents and `steps` steps; every value distinct,
    /// some solve times NaN.
    fn sample_trajectory(n: usize, steps: usize) -> Trajectory {
        let states = (0..(steps + 1) * n)
            .map(|k| std::array::from_fn(|c| k as f64 * 0.25 - c as f64 / 3.0))
            .collect();
        let modes = (0..steps * n).map(|k| (k % 13) as u8 + 1).collect();
        let solve_times = (0..steps * n)
            .map(|k| {
                if k % 7 == 0 {
                    f32::NAN
                } else {
                    k as f32 * 1e-6
                }
            })
            .collect();
        Trajectory {
            n_agents: n,
            dt: 0.01,
            states,
            modes,
            solve_times,
        }
    }

    #[test]
    fn streamed_trajectory_is_byte_identical_to_the_whole_struct() {
        let d = std::env::temp_dir().join(format!("swarm-output-traj-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        // Lengths on both sides of bincode's varint thresholds (251, 2^16).
        for (n, steps) in [(1, 0), (2, 3), (7, 40), (300, 250)] {
            let t = sample_trajectory(n, steps);
            let whole = d.join("whole.bin");
            t.write(&whole).unwrap();
            let mut w = TrajectoryWriter::create(&d, n, t.dt).unwrap();
            for k in 0..=steps {
                w.states.extend(&t.states[k * n..(k + 1) * n]).unwrap();
                if k < steps {
                    w.modes.extend(&t.modes[k * n..(k + 1) * n]).unwrap();
                    w.solve_times
                        .extend(&t.solve_times[k * n..(k + 1) * n])
                        .unwrap();
                }
            }
            let streamed = d.join("trajectory.bin");
            w.finish(&streamed).unwrap();
            assert_eq!(
                fs::read(&whole).unwrap(),
                fs::read(&streamed).unwrap(),
                "n = {n}, steps = {steps}"
            );
            let back = Trajectory::read(&streamed).unwrap();
            assert_eq!((back.n_agents, back.dt), (n, t.dt));
            assert_eq!(back.states, t.states);
            assert_eq!(back.modes, t.modes);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&back.solve_times), bits(&t.solve_times));
            let mut left: Vec<_> = fs::read_dir(&d)
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            left.sort();
            assert_eq!(left, ["trajectory.bin", "whole.bin"], "part files removed");
        }
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn refuses_to_overwrite_foreign_directory() {
        let d = std::env::temp_dir().join(format!("swarm-output-test-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        fs::write(d.join("precious.txt"), "x").unwrap();
        assert!(matches!(
            check_target(&d),
            Err(RunDirError::NotARunDirectory(_))
        ));
        fs::remove_dir_all(&d).unwrap();
        assert!(check_target(&d).is_ok());
    }
}
