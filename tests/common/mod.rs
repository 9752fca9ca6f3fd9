//! Helpers for the workspace integration tests: run the real binaries in
//! scratch directories, each test in its own directory (and, for
//! multi-process runs, its own iceoryx2 namespace via a unique run id).
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Lines};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Output};
use std::sync::atomic::{AtomicU64, Ordering};

pub fn swarm_bin() -> &'static str {
    env!("CARGO_BIN_EXE_swarm")
}

/// A number no other call in this test process returns (0, 1, 2, ...).
pub fn unique() -> u64 {
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// A fresh scratch directory under the target directory, unique per call.
pub fn scratch(name: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let d = base.join(format!("{name}-{}-{}", std::process::id(), unique()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// Run `swarm ARGS` and return its output.
pub fn swarm(args: &[&str]) -> Output {
    Command::new(swarm_bin())
        .args(args)
        .output()
        .expect("start swarm")
}

/// Run `swarm ARGS`, assert success, return stdout.
pub fn swarm_ok(args: &[&str]) -> String {
    let o = swarm(args);
    assert!(
        o.status.success(),
        "swarm {args:?} failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `swarm sim --out OUT --no-plots --quiet FLAGS`, asserted to succeed.
pub fn sim_quietly(out: &Path, flags: &[&str]) {
    let o = out.to_string_lossy();
    let mut a = vec!["sim", "--out", &o, "--no-plots", "--quiet"];
    a.extend_from_slice(flags);
    swarm_ok(&a);
}

/// `swarm run TRANSPORT` with run id `id` into `base/run` and `swarm sim`
/// into `base/sim`, both with `flags` (`run_only` goes to `swarm run`
/// alone), each asserted to succeed; returns (run dir, sim dir).
pub fn run_and_sim_in(
    base: &Path,
    id: &str,
    transport: &[&str],
    flags: &[&str],
    run_only: &[&str],
) -> (PathBuf, PathBuf) {
    let (r, s) = (base.join("run"), base.join("sim"));
    let rs = r.to_string_lossy();
    let mut a = vec!["run"];
    a.extend_from_slice(transport);
    a.extend_from_slice(&["--run-id", id, "--out", &rs, "--no-plots", "--quiet"]);
    a.extend_from_slice(flags);
    a.extend_from_slice(run_only);
    swarm_ok(&a);
    sim_quietly(&s, flags);
    (r, s)
}

/// The run in `r` flew the simulation in `s`: `final_state.csv` byte for
/// byte, every state and applied mode of `trajectory.bin`, and someone moved.
pub fn assert_same_flight(r: &Path, s: &Path) {
    let fr = std::fs::read(r.join("final_state.csv")).expect("run final_state.csv");
    let fs = std::fs::read(s.join("final_state.csv")).expect("sim final_state.csv");
    assert!(
        fr == fs,
        "final_state.csv differs between swarm run and swarm sim ({} vs {})",
        r.display(),
        s.display()
    );
    let tr = swarm_output::Trajectory::read(&r.join("trajectory.bin")).expect("run trajectory");
    let ts = swarm_output::Trajectory::read(&s.join("trajectory.bin")).expect("sim trajectory");
    assert_eq!(tr.states.len(), ts.states.len());
    assert!(tr.states == ts.states, "states differ");
    assert!(tr.modes == ts.modes, "applied modes differ");
    assert!(tr.modes.iter().any(|&m| m != 1), "nobody moved");
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json parses")
}

pub fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

/// PIDs of the live processes whose parent is `pid` (from /proc; a
/// function, not a re-export, so that a test that does not use it is not
/// warned of an unused import).
pub fn children_of(pid: u32) -> Vec<u32> {
    swarm_sched::children_of(pid)
}

/// Whether a process exists and is not a zombie.
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s.contains(") Z "))
        .unwrap_or(false)
}

/// A wall-clock bound of the system's contract (e.g. agents exit within 2 s
/// of the coordinator's death), stretched by the environment variable
/// `SWARM_TEST_TIME_SCALE` (a factor >= 1, default 1) for machines slower
/// than the ones the contract is stated for.
#[allow(dead_code)]
pub fn contract_bound(d: std::time::Duration) -> std::time::Duration {
    let scale = std::env::var("SWARM_TEST_TIME_SCALE")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|f| f.is_finite() && *f >= 1.0)
        .unwrap_or(1.0);
    d.mul_f64(scale)
}

/// The command `swarm run --manual-agent I` prints for agent `i` to start
/// by hand (the line after `MANUAL AGENT i`), read from the launcher's
/// piped stdout. The rest of that stdout comes with it: keep it open while
/// the run goes on (the launcher may still write).
pub fn manual_agent_command(
    child: &mut Child,
    i: usize,
) -> (String, Lines<BufReader<ChildStdout>>) {
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let mut cmdline = None;
    let mark = format!("MANUAL AGENT {i}");
    while let Some(Ok(line)) = lines.next() {
        if line.starts_with(&mark) {
            cmdline = lines.next().and_then(Result::ok);
            break;
        }
    }
    let cmdline = cmdline.expect("the launcher printed the manual agent's command");
    (cmdline, lines)
}
