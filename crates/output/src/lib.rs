//! The run directory (SPEC §6): what a finished run leaves behind.
//!
//! | file | content |
//! |---|---|
//! | `summary.json` | [`Summary`]: the headline metrics and the full configuration |
//! | `metrics.csv` | one [`MetricsRow`] per recorded state `x_0 .. x_K` |
//! | `final_state.csv` | `agent,px,py,pz,phi,theta,psi` of `x_K` |
//! | `trajectory.bin` | the header `SWTRAJ` + format version (u16 LE, [`TRAJECTORY_FORMAT_VERSION`]), then [`Trajectory`] in bincode 2 (standard config, serde) |
//! | `config.toml` | the resolved configuration |
//!
//! A run writes into `DIR.partial` and renames it to `DIR` only when it has
//! completed ([`RunDir::finish`]), so an interrupted or failed run never
//! leaves a directory that looks finished. The trajectory is streamed to
//! disk as the run goes ([`RunDir::trajectory_states`],
//! [`RunDir::trajectory_step`]), not held in memory: a recorder's memory no
//! longer grows with the length of the run. The streamed files are written
//! by a background thread (see `stream.rs`), so that the thread recording
//! the run never waits on the disk.
//!
//! Nothing is deleted that a run did not write:
//!
//! * an existing `DIR` is replaced only if it is recognisably a previous
//!   run: a directory holding nothing but regular files of the names a run
//!   writes ([`is_run_file`]; an empty directory too), checked again right
//!   before it is replaced;
//! * `DIR.partial` carries a marker file ([`PARTIAL_MARKER`]) naming the
//!   process writing it ([`ProcessStamp`]). One left behind by a killed
//!   run (its writer is gone) is removed by the next run, which says so;
//!   one whose writer is alive, or one without the marker that holds
//!   anything but a run's files, is refused;
//! * a [`RunDir`] dropped unfinished (a panic unwinding) removes its
//!   partial directory, like [`RunDir::abandon`].

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use stream::{StreamBuf, Streams};

mod stream;

mod misses;
pub use misses::{read_misses, MissPhase, MissRow, MISSES_FILE, MISSES_HEADER};

/// A process, told apart from a later one with the same pid: its pid and
/// its start time (clock ticks since boot, `/proc/PID/stat` field 22).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProcessStamp {
    /// Process id.
    pub pid: u32,
    /// Start time in clock ticks since boot.
    pub start: u64,
}

impl ProcessStamp {
    /// The stamp of process `pid` if it exists and is not a zombie.
    pub fn of(pid: u32) -> Option<ProcessStamp> {
        let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // After the command name (which may hold spaces and parentheses).
        let rest = stat.rsplit_once(')')?.1;
        let fields: Vec<&str> = rest.split_whitespace().collect();
        // fields[0] is field 3 (state); field 22 (starttime) is fields[19].
        if fields.first() == Some(&"Z") || fields.first() == Some(&"X") {
            return None;
        }
        let start = fields.get(19)?.parse().ok()?;
        Some(ProcessStamp { pid, start })
    }

    /// This process's stamp.
    pub fn current() -> Option<ProcessStamp> {
        ProcessStamp::of(std::process::id())
    }

    /// Whether this very process is still running.
    pub fn is_alive(&self) -> bool {
        ProcessStamp::of(self.pid) == Some(*self)
    }

    /// `PID START`, as [`ProcessStamp::parse`] reads it.
    pub fn to_text(&self) -> String {
        format!("{} {}", self.pid, self.start)
    }

    /// Reads `PID START`.
    pub fn parse(text: &str) -> Option<ProcessStamp> {
        let mut it = text.split_whitespace();
        let pid = it.next()?.parse().ok()?;
        let start = it.next()?.parse().ok()?;
        Some(ProcessStamp { pid, start })
    }
}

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
    /// Infinite (`null` in JSON, which has no infinity) when a state of the
    /// last N had a pair at or below dlow.
    #[serde(deserialize_with = "null_is_infinite")]
    pub cost_j: f64,
    pub solve_time_mean_s: f64,
    pub solve_time_p50_s: f64,
    pub solve_time_p99_s: f64,
    pub solve_time_max_s: f64,
    pub solves: usize,
    /// Infinite (`null` in JSON) with fewer than two agents.
    #[serde(deserialize_with = "null_is_infinite")]
    pub min_distance_m: f64,
    /// Median nearest-neighbour distance at the end (absent in summaries
    /// written before it existed).
    #[serde(default)]
    pub nn_distance_median_m: Option<f64>,
    /// How far the barycentre moved from 60% of the configured run to its
    /// end (m): a packed swarm that travels as a whole shows here (absent
    /// for runs stopped before 60%, and in summaries written before it
    /// existed).
    #[serde(default)]
    pub barycentre_drift_m: Option<f64>,
    pub collisions: u64,
    pub infeasible_solves: u64,
    pub deadline_misses: u64,
    /// Realtime: deadline misses per agent, only the agents with any (the
    /// rows of `misses.csv` counted; empty in lockstep and in summaries
    /// written before it existed).
    #[serde(default)]
    pub deadline_misses_by_agent: BTreeMap<usize, u64>,
    /// Realtime: the p99 and the largest, over the steps, of the step's
    /// critical path: its last counted plan's stamp after the step's start
    /// (s; the period is the budget). Absent in lockstep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critical_path_p99_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critical_path_max_s: Option<f64>,
    /// Plans an agent made without the plan of a cluster member it could
    /// not read (no reader left for it), that member held still instead
    /// (`swarm run`; absent from summaries written before it existed).
    #[serde(default)]
    pub degraded_plans: u64,
    /// Recorded states in which an agent was within an obstacle's radius
    /// plus dlow / 2 of its centre (only with obstacles).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_collisions: Option<u64>,
    /// Smallest distance from an agent to an obstacle's surface over the
    /// run, m (only with obstacles).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_obstacle_clearance_m: Option<f64>,
    pub faults: Vec<Fault>,
    pub rejected_messages: BTreeMap<String, u64>,
    pub wall_time_s: f64,
    pub wall_time_per_step_s: f64,
    pub config: serde_json::Value,
}

/// Reads a number, or `null` as +infinity: serde_json writes every
/// non-finite `f64` as `null`, and the fields read with this one are
/// finite or +infinite.
fn null_is_infinite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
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

    /// Read `trajectory.bin`. A file that is truncated, or whose lengths
    /// do not match its size, is refused with a message that says so
    /// (checked before anything is allocated: a corrupt length cannot
    /// make the reader reserve terabytes).
    pub fn read(path: &Path) -> io::Result<Trajectory> {
        let bad = |m: String| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: {m}", path.display()),
            )
        };
        let bytes = fs::read(path)?;
        let body = trajectory_body(&bytes).map_err(bad)?;
        check_trajectory_lengths(body).map_err(bad)?;
        bincode::serde::decode_from_slice(body, bincode::config::standard())
            .map(|(t, _)| t)
            .map_err(|e| bad(decode_error_text(&e)))
    }

    /// Write it as `trajectory.bin` (a run streams its trajectory instead:
    /// [`RunDir::trajectory_states`]).
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let mut f = BufWriter::new(fs::File::create(path)?);
        f.write_all(&TRAJECTORY_HEADER)?;
        encode_into(self, &mut f)?;
        f.flush()
    }
}

/// The format version of `trajectory.bin`, raised whenever its layout
/// changes: a reader refuses any other version, with a message, rather
/// than misread it.
pub const TRAJECTORY_FORMAT_VERSION: u16 = 1;

/// `trajectory.bin` starts with these 8 bytes: the magic `SWTRAJ` and
/// [`TRAJECTORY_FORMAT_VERSION`] (u16, little endian); the bincode body
/// follows.
const TRAJECTORY_HEADER: [u8; 8] = {
    let v = TRAJECTORY_FORMAT_VERSION.to_le_bytes();
    [b'S', b'W', b'T', b'R', b'A', b'J', v[0], v[1]]
};

/// The bincode body of a `trajectory.bin`, after its header is checked.
fn trajectory_body(bytes: &[u8]) -> Result<&[u8], String> {
    if bytes.len() < TRAJECTORY_HEADER.len() {
        return Err(format!(
            "truncated or not a trajectory: {} bytes, shorter than its 8-byte header",
            bytes.len()
        ));
    }
    if bytes[..6] != TRAJECTORY_HEADER[..6] {
        return Err(
            "not a trajectory.bin of this project: no `SWTRAJ` header (files written before \
             format version 1 have none; re-run to write one)"
                .into(),
        );
    }
    let version = u16::from_le_bytes([bytes[6], bytes[7]]);
    if version != TRAJECTORY_FORMAT_VERSION {
        return Err(format!(
            "trajectory format version {version}; this build reads version \
             {TRAJECTORY_FORMAT_VERSION} only"
        ));
    }
    Ok(&bytes[TRAJECTORY_HEADER.len()..])
}

/// Reads one bincode (standard configuration) varint at `*at`.
fn read_varint(bytes: &[u8], at: &mut usize) -> Option<u64> {
    let first = *bytes.get(*at)?;
    *at += 1;
    let width = match first {
        0..=250 => return Some(u64::from(first)),
        251 => 2,
        252 => 4,
        253 => 8,
        _ => return None,
    };
    let raw = bytes.get(*at..*at + width)?;
    *at += width;
    let mut v = [0u8; 8];
    v[..width].copy_from_slice(raw);
    Some(u64::from_le_bytes(v))
}

/// Checks the framing of an encoded [`Trajectory`] (`n_agents`, `dt`, then
/// three vectors: a varint length and fixed-size elements of 48, 1 and 4
/// bytes): every announced vector fits in what the file holds, and nothing
/// is left over.
fn check_trajectory_lengths(bytes: &[u8]) -> Result<(), String> {
    let truncated = || {
        format!(
            "truncated or not a trajectory: {} bytes, shorter than its own header says",
            bytes.len()
        )
    };
    let mut at = 0;
    read_varint(bytes, &mut at).ok_or_else(truncated)?;
    at += 8;
    for (field, size) in [("states", 48u64), ("modes", 1), ("solve_times", 4)] {
        let len = read_varint(bytes, &mut at).ok_or_else(truncated)?;
        let need = len.checked_mul(size).ok_or_else(truncated)?;
        let left = bytes.len().saturating_sub(at) as u64;
        if need > left {
            return Err(format!(
                "truncated: {field} needs {need} bytes, the file has {left} left ({} bytes in all)",
                bytes.len()
            ));
        }
        at += need as usize;
    }
    if at != bytes.len() {
        return Err(format!(
            "not a trajectory: {} bytes after its last field",
            bytes.len() - at
        ));
    }
    Ok(())
}

/// A decoding error in words (bincode's own text is its Debug form).
fn decode_error_text(e: &bincode::error::DecodeError) -> String {
    use bincode::error::DecodeError as D;
    match e {
        D::UnexpectedEnd { additional } => {
            format!("truncated: {additional} more bytes expected")
        }
        D::Io { inner, additional } if inner.kind() == io::ErrorKind::UnexpectedEof => {
            format!("truncated: {additional} more bytes expected")
        }
        D::Io { inner, .. } => inner.to_string(),
        D::OutsideUsizeRange(v) => format!("a length of {v} does not fit this machine"),
        D::LimitExceeded => "a length exceeds the size limit".into(),
        D::Other(m) => format!("malformed: {m}"),
        D::OtherString(m) => format!("malformed: {m}"),
        _ => "malformed: not a trajectory written by this version".into(),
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
    out: StreamBuf,
    len: u64,
}

impl TrajectoryPart {
    fn create(streams: &mut Streams, path: PathBuf) -> io::Result<TrajectoryPart> {
        let out = streams.open(path.clone())?;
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
    /// the part file (whose streams must have been closed).
    fn append_to(self, to: &mut impl Write) -> io::Result<()> {
        encode_into(&self.len, to)?;
        io::copy(&mut io::BufReader::new(fs::File::open(&self.path)?), to)?;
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
    fn create(
        streams: &mut Streams,
        dir: &Path,
        n_agents: usize,
        dt: f64,
    ) -> io::Result<TrajectoryWriter> {
        let mut part = |name: &str| TrajectoryPart::create(streams, dir.join(name));
        Ok(TrajectoryWriter {
            n_agents,
            dt,
            states: part("trajectory.states.part")?,
            modes: part("trajectory.modes.part")?,
            solve_times: part("trajectory.solve_times.part")?,
        })
    }

    /// Hands every buffered byte to the writer thread.
    fn flush(&mut self) -> io::Result<()> {
        self.states.out.flush()?;
        self.modes.out.flush()?;
        self.solve_times.out.flush()
    }

    /// Joins the parts into `path` (the streams must have been closed).
    fn finish(self, path: &Path) -> io::Result<()> {
        let mut f = BufWriter::new(fs::File::create(path)?);
        f.write_all(&TRAJECTORY_HEADER)?;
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
    streams: Streams,
    metrics: StreamBuf,
    trajectory: Option<TrajectoryWriter>,
    /// Finished or abandoned: nothing left for `Drop` to remove.
    done: bool,
}

/// Why a run directory cannot be used.
#[derive(Debug)]
pub enum RunDirError {
    /// `DIR` exists and is not recognisably a previous run's directory.
    NotARunDirectory {
        /// `DIR`.
        path: PathBuf,
        /// What in it no run writes, in words.
        why: String,
    },
    /// `DIR.partial` is being written by a live process (another run with
    /// the same output directory).
    PartialInUse {
        /// `DIR.partial`.
        path: PathBuf,
        /// Its writer.
        pid: u32,
    },
    /// The file system refused.
    Io(PathBuf, io::Error),
}

impl std::fmt::Display for RunDirError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunDirError::NotARunDirectory { path, why } => write!(
                f,
                "refusing to overwrite {}: it is not a run directory ({why}); remove it or choose another --out",
                path.display()
            ),
            RunDirError::PartialInUse { path, pid } => write!(
                f,
                "{} is being written by process {pid} (another run with this output directory?)",
                path.display()
            ),
            RunDirError::Io(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

impl std::error::Error for RunDirError {}

/// Name of the marker file in `DIR.partial`: `swarm partial run directory`
/// and the writer's [`ProcessStamp`].
pub const PARTIAL_MARKER: &str = ".swarm-partial";

/// Whether `name` is a file a run directory holds: what [`RunDir::finish`]
/// writes, the figures (`swarm plot`; `NAME.tmp.png` while they are
/// drawn) and problem dumps.
pub fn is_run_file(name: &str) -> bool {
    // Figures being drawn: `metrics.tmp.png` for `metrics.png`.
    let name = name.replacen(".tmp.", ".", 1);
    let name = name.as_str();
    matches!(
        name,
        "summary.json"
            | "metrics.csv"
            | "final_state.csv"
            | "misses.csv"
            | "trajectory.bin"
            | "config.toml"
            | "metrics.png"
            | "metrics.svg"
            | "trajectories.png"
            | "trajectories.svg"
    ) || (name.starts_with("problem-agent") && name.ends_with(".json"))
}

/// Whether `name` is a file a partial run directory holds: a run's files,
/// the trajectory's part files and the marker.
fn is_partial_file(name: &str) -> bool {
    is_run_file(name)
        || name == PARTIAL_MARKER
        || (name.starts_with("trajectory.") && name.ends_with(".part"))
}

/// The first entry of `dir` that `allowed` refuses (or that is not a
/// regular file), in words; `None` when every entry is allowed.
fn foreign_entry(dir: &Path, allowed: fn(&str) -> bool) -> Result<Option<String>, io::Error> {
    for e in fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        let ft = e.file_type()?;
        if !ft.is_file() {
            let kind = if ft.is_dir() {
                "directory"
            } else if ft.is_symlink() {
                "symbolic link"
            } else {
                "special file"
            };
            return Ok(Some(format!("it holds the {kind} {name:?}")));
        }
        if !allowed(&name) {
            return Ok(Some(format!("it holds {name:?}, which no run writes")));
        }
    }
    Ok(None)
}

/// Check that `dir` may be (over)written by a run, without touching it:
/// it does not exist, or it is recognisably a previous run's directory
/// (see the crate doc), and `DIR.partial` is not being written by a live
/// process nor foreign ([`check_partial`]).
pub fn check_target(dir: &Path) -> Result<(), RunDirError> {
    check_replaceable(dir)?;
    check_partial(dir).map(|_| ())
}

fn check_replaceable(dir: &Path) -> Result<(), RunDirError> {
    let meta = match fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(RunDirError::Io(dir.to_path_buf(), e)),
    };
    let not_run = |why: String| RunDirError::NotARunDirectory {
        path: dir.to_path_buf(),
        why,
    };
    if meta.file_type().is_symlink() {
        return Err(not_run("it is a symbolic link".into()));
    }
    if !meta.is_dir() {
        return Err(not_run("it is not a directory".into()));
    }
    match foreign_entry(dir, is_run_file) {
        Ok(None) => Ok(()),
        Ok(Some(why)) => Err(not_run(why)),
        Err(e) => Err(RunDirError::Io(dir.to_path_buf(), e)),
    }
}

/// A partial directory left by a run that is gone.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StalePartial {
    /// `DIR.partial`.
    pub path: PathBuf,
    /// Its writer, if its marker names one.
    pub writer: Option<ProcessStamp>,
}

/// The state of `DIR.partial`: `Ok(None)` absent, `Ok(Some(..))` left by a
/// run that is gone (safe to remove: its marker names a writer that is not
/// running, or it holds nothing but a run's files); an error when its
/// writer is alive or it holds anything else.
pub fn check_partial(dir: &Path) -> Result<Option<StalePartial>, RunDirError> {
    let partial = partial_path(dir);
    let meta = match fs::symlink_metadata(&partial) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(RunDirError::Io(partial, e)),
    };
    let not_run = |why: String| RunDirError::NotARunDirectory {
        path: partial.clone(),
        why,
    };
    if meta.file_type().is_symlink() || !meta.is_dir() {
        return Err(not_run(
            "it is a symbolic link or not a directory".to_string(),
        ));
    }
    let writer = fs::read_to_string(partial.join(PARTIAL_MARKER))
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("writer ").and_then(ProcessStamp::parse))
        });
    if let Some(w) = writer {
        if w.is_alive() {
            return Err(RunDirError::PartialInUse {
                path: partial,
                pid: w.pid,
            });
        }
    }
    match foreign_entry(&partial, is_partial_file) {
        Ok(None) => Ok(Some(StalePartial {
            path: partial,
            writer,
        })),
        Ok(Some(why)) => Err(not_run(why)),
        Err(e) => Err(RunDirError::Io(partial, e)),
    }
}

/// Removes `DIR.partial` if it was left by a run that is gone and holds
/// nothing but a run's files ([`check_partial`]); returns what was removed.
pub fn remove_stale_partial(dir: &Path) -> Result<Option<StalePartial>, RunDirError> {
    let stale = check_partial(dir)?;
    if let Some(s) = &stale {
        fs::remove_dir_all(&s.path).map_err(|e| RunDirError::Io(s.path.clone(), e))?;
    }
    Ok(stale)
}

/// Removes `DIR.partial` if its marker names `writer` (a process the
/// caller started, now gone) and it holds nothing but a run's files: how
/// `swarm run` cleans up after a coordinator that was killed or aborted.
/// Returns whether it removed it.
pub fn remove_partial_of(dir: &Path, writer: u32) -> bool {
    match check_partial(dir) {
        Ok(Some(s)) if s.writer.is_some_and(|w| w.pid == writer) => {
            fs::remove_dir_all(&s.path).is_ok()
        }
        _ => false,
    }
}

/// `DIR.partial` for a run directory `DIR`.
pub fn partial_path(dir: &Path) -> PathBuf {
    let mut name = dir
        .file_name()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| "run".into());
    name.push(".partial");
    dir.with_file_name(name)
}

impl RunDir {
    /// Start writing a run that will end up in `dir`. A `DIR.partial` left
    /// by a run that is gone is removed first, with a warning on stderr.
    pub fn create(dir: &Path) -> Result<RunDir, RunDirError> {
        check_replaceable(dir)?;
        let partial = partial_path(dir);
        let io = |e| RunDirError::Io(partial.clone(), e);
        if let Some(stale) = remove_stale_partial(dir)? {
            let by = stale
                .writer
                .map(|w| format!(" (its writer, process {}, is gone)", w.pid))
                .unwrap_or_default();
            eprintln!(
                "warning: removed {}: the partial output of an interrupted run{by}",
                stale.path.display()
            );
        }
        if let Some(parent) = partial.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(io)?;
        }
        // Exclusive: a concurrent run creating the same one fails here.
        fs::create_dir(&partial).map_err(io)?;
        let started = Streams::start().and_then(|mut streams| {
            let metrics = streams.open(partial.join("metrics.csv"))?;
            Ok((streams, metrics))
        });
        let (streams, metrics) = match started {
            Ok(s) => s,
            Err(e) => {
                // The directory is ours (created just above) and empty.
                let _ = fs::remove_dir_all(&partial);
                return Err(io(e));
            }
        };
        // From here on the guard removes the partial directory on failure.
        let mut dir_guard = RunDir {
            target: dir.to_path_buf(),
            partial: partial.clone(),
            streams,
            metrics,
            trajectory: None,
            done: false,
        };
        let stamp = ProcessStamp::current()
            .map(|s| s.to_text())
            .unwrap_or_else(|| format!("{} 0", std::process::id()));
        fs::write(
            partial.join(PARTIAL_MARKER),
            format!("swarm partial run directory\nwriter {stamp}\n"),
        )
        .map_err(io)?;
        writeln!(dir_guard.metrics, "{METRICS_HEADER}").map_err(io)?;
        Ok(dir_guard)
    }

    /// Start streaming `trajectory.bin` for `n_agents` agents sampled every
    /// `dt` seconds (once per run directory). Without it the finished
    /// directory has no `trajectory.bin`.
    pub fn start_trajectory(&mut self, n_agents: usize, dt: f64) -> io::Result<()> {
        if self.trajectory.is_some() {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                "the trajectory of this run directory has been started already",
            ));
        }
        let t = TrajectoryWriter::create(&mut self.streams, &self.partial, n_agents, dt)?;
        self.trajectory = Some(t);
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

    /// Write the remaining files and move the directory into place. An
    /// existing `DIR` is checked again first (it must still be a previous
    /// run's, see the crate doc).
    pub fn finish(
        mut self,
        summary: &Summary,
        final_states: &[[f64; 6]],
        config_toml: &str,
    ) -> Result<PathBuf, RunDirError> {
        let p = self.partial.clone();
        let io = |e| RunDirError::Io(p.clone(), e);
        self.metrics.flush().map_err(io)?;
        if let Some(t) = &mut self.trajectory {
            t.flush().map_err(io)?;
        }
        self.streams.close().map_err(io)?;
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
        fs::remove_file(p.join(PARTIAL_MARKER)).map_err(io)?;
        check_replaceable(&self.target)?;
        if self.target.exists() {
            fs::remove_dir_all(&self.target)
                .map_err(|e| RunDirError::Io(self.target.clone(), e))?;
        }
        fs::rename(&p, &self.target).map_err(|e| RunDirError::Io(self.target.clone(), e))?;
        self.done = true;
        Ok(self.target.clone())
    }

    /// Give up: remove the partial directory.
    pub fn abandon(mut self) {
        self.remove_partial();
    }

    fn remove_partial(&mut self) {
        if !self.done {
            self.done = true;
            // Stop the writer before its files go.
            let _ = self.streams.close();
            let _ = fs::remove_dir_all(&self.partial);
        }
    }
}

impl Drop for RunDir {
    /// An unfinished run directory (a panic unwinding, an early return)
    /// leaves no partial output behind.
    fn drop(&mut self) {
        self.remove_partial();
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
            let mut streams = Streams::start().unwrap();
            let mut w = TrajectoryWriter::create(&mut streams, &d, n, t.dt).unwrap();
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
            w.flush().unwrap();
            streams.close().unwrap();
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
    fn truncated_or_corrupt_trajectories_are_refused_in_words() {
        let d = scratch("truncated");
        let t = sample_trajectory(7, 40);
        let p = d.join("trajectory.bin");
        t.write(&p).unwrap();
        let whole = fs::read(&p).unwrap();
        for cut in [0, 1, 5, 12, whole.len() / 2, whole.len() - 1] {
            fs::write(&p, &whole[..cut]).unwrap();
            let e = Trajectory::read(&p).unwrap_err().to_string();
            assert!(
                e.contains("truncated") && !e.contains('{'),
                "cut {cut}: {e}"
            );
        }
        // A length field claiming 2^60 states is refused before any allocation.
        let mut forged = TRAJECTORY_HEADER.to_vec();
        forged.push(7);
        forged.extend_from_slice(&0.01f64.to_le_bytes());
        forged.push(253);
        forged.extend_from_slice(&(1u64 << 60).to_le_bytes());
        fs::write(&p, &forged).unwrap();
        assert!(Trajectory::read(&p)
            .unwrap_err()
            .to_string()
            .contains("truncated"));
        fs::write(&p, [whole.as_slice(), b"xx"].concat()).unwrap();
        assert!(Trajectory::read(&p).is_err());
        fs::write(&p, &whole).unwrap();
        assert_eq!(Trajectory::read(&p).unwrap().states, t.states);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_trajectory_of_another_format_version_or_without_header_is_refused() {
        let d = scratch("version");
        let t = sample_trajectory(3, 5);
        let p = d.join("trajectory.bin");
        t.write(&p).unwrap();
        let whole = fs::read(&p).unwrap();
        assert_eq!(&whole[..6], b"SWTRAJ");
        assert_eq!(
            u16::from_le_bytes([whole[6], whole[7]]),
            TRAJECTORY_FORMAT_VERSION
        );
        let mut next = whole.clone();
        next[6..8].copy_from_slice(&(TRAJECTORY_FORMAT_VERSION + 1).to_le_bytes());
        fs::write(&p, &next).unwrap();
        let e = Trajectory::read(&p).unwrap_err().to_string();
        assert!(
            e.contains(&format!("version {}", TRAJECTORY_FORMAT_VERSION + 1))
                && e.contains(&format!("reads version {TRAJECTORY_FORMAT_VERSION}")),
            "{e}"
        );
        // The body alone, as written before the header existed.
        fs::write(&p, &whole[8..]).unwrap();
        let e = Trajectory::read(&p).unwrap_err().to_string();
        assert!(e.contains("no `SWTRAJ` header"), "{e}");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn refuses_to_overwrite_foreign_directory() {
        let d = std::env::temp_dir().join(format!("swarm-output-test-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        fs::write(d.join("precious.txt"), "x").unwrap();
        assert!(matches!(
            check_target(&d),
            Err(RunDirError::NotARunDirectory { .. })
        ));
        fs::remove_dir_all(&d).unwrap();
        assert!(check_target(&d).is_ok());
    }

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swarm-output-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn only_a_previous_runs_own_files_may_be_replaced() {
        let base = scratch("own-files");
        let d = base.join("out");
        fs::create_dir(&d).unwrap();
        // A summary.json does not make a directory a run's.
        fs::write(d.join("summary.json"), "{}").unwrap();
        fs::create_dir(d.join("src")).unwrap();
        fs::write(d.join("src").join("main.rs"), "fn main() {}").unwrap();
        let e = check_target(&d).unwrap_err().to_string();
        assert!(e.contains("src"), "{e}");
        assert!(RunDir::create(&d).is_err());
        assert!(d.join("src/main.rs").is_file(), "foreign files touched");
        fs::remove_dir_all(d.join("src")).unwrap();
        // A run's files only (figures, dumps included): replaceable.
        for f in [
            "metrics.csv",
            "trajectory.bin",
            "metrics.png",
            "problem-agent1-step2.json",
        ] {
            fs::write(d.join(f), "x").unwrap();
        }
        check_target(&d).unwrap();
        // A symbolic link in place of a run file: refused.
        std::os::unix::fs::symlink("/etc/hostname", d.join("config.toml")).unwrap();
        assert!(check_target(&d).is_err());
        fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_stale_partial_is_removed_a_live_or_foreign_one_refused() {
        let base = scratch("partials");
        let d = base.join("out");
        let partial = partial_path(&d);
        // Live writer (this process): refused, untouched.
        {
            let run = RunDir::create(&d).unwrap();
            assert!(matches!(
                check_target(&d),
                Err(RunDirError::PartialInUse { pid, .. }) if pid == std::process::id()
            ));
            assert!(RunDir::create(&d).is_err());
            assert!(run.partial_dir().join("metrics.csv").is_file());
            // Dropped unfinished: the partial directory goes with it.
        }
        assert!(!partial.exists(), "drop left the partial directory");
        // A marker naming a process that is gone: stale, removed by the next run.
        fs::create_dir(&partial).unwrap();
        fs::write(partial.join("metrics.csv"), "x").unwrap();
        fs::write(
            partial.join(PARTIAL_MARKER),
            "swarm partial run directory\nwriter 4194304 1\n",
        )
        .unwrap();
        let stale = check_partial(&d).unwrap().expect("stale");
        assert_eq!(stale.writer.map(|w| w.pid), Some(4194304));
        let run = RunDir::create(&d).unwrap();
        let header = fs::read_to_string(run.partial_dir().join("metrics.csv")).unwrap();
        assert_ne!(header, "x", "the stale file was kept");
        run.abandon();
        assert!(!partial.exists());
        // A foreign directory of that name: refused and untouched.
        fs::create_dir(&partial).unwrap();
        fs::write(partial.join("notes.txt"), "mine").unwrap();
        assert!(RunDir::create(&d).is_err());
        assert_eq!(
            fs::read_to_string(partial.join("notes.txt")).unwrap(),
            "mine"
        );
        fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn process_stamps_tell_a_live_process_from_a_gone_one() {
        let me = ProcessStamp::current().unwrap();
        assert!(me.is_alive());
        assert_eq!(ProcessStamp::parse(&me.to_text()), Some(me));
        let older = ProcessStamp {
            start: me.start.wrapping_sub(1),
            ..me
        };
        assert!(!older.is_alive(), "a reused pid is not the same process");
    }
}
