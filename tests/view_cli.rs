//! `swarm view` end to end, and the replay written at the end of `swarm sim`
//! (the page itself is tested in a real browser in
//! `crates/view/tests/replay_in_chromium.rs`).

mod common;
use common::*;
use std::fs;
use std::path::Path;

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A short real run, with or without its figures and replay.
fn sim(dir: &Path, plots: bool) {
    let d = dir.to_string_lossy().into_owned();
    let mut args = vec!["sim", "-n", "4", "--duration", "3", "--out", &d, "--quiet"];
    if !plots {
        args.push("--no-plots");
    }
    swarm_ok(&args);
}

fn assert_refused(args: &[&str], needle: &str) {
    let o = swarm(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "swarm {args:?}: {err}");
    assert!(
        err.contains(needle),
        "swarm {args:?}: {err:?} lacks {needle:?}"
    );
    assert!(o.stdout.is_empty());
}

#[test]
fn sim_writes_the_replay_unless_no_plots() {
    let base = scratch("view-sim");
    let with = base.join("with");
    sim(&with, true);
    for f in [
        "replay.html",
        "trajectories.gif",
        "metrics.png",
        "trajectories.png",
    ] {
        assert!(with.join(f).is_file(), "{f} missing");
    }
    let html = fs::read_to_string(with.join("replay.html")).unwrap();
    assert!(html.contains("Content-Security-Policy"));
    assert!(html.contains("\"n\":4"));
    let without = base.join("without");
    sim(&without, false);
    assert!(!without.join("replay.html").exists());
    assert!(!without.join("trajectories.gif").exists());
    // `swarm view` writes them afterwards and prints their paths.
    let out = swarm_ok(&["view", &without.to_string_lossy()]);
    assert_eq!(
        out.lines().collect::<Vec<_>>(),
        [
            without.join("replay.html").to_string_lossy(),
            without.join("trajectories.gif").to_string_lossy()
        ]
    );
    let _ = fs::remove_dir_all(&base);
}

#[test]
fn view_refuses_bad_input_with_exit_2_and_writes_nothing() {
    let base = scratch("view-bad");
    // No such directory; an empty directory.
    assert_refused(
        &["view", &base.join("nope").to_string_lossy()],
        "no such directory",
    );
    let empty = base.join("empty");
    fs::create_dir_all(&empty).unwrap();
    assert_refused(&["view", &empty.to_string_lossy()], "not a run directory");
    assert!(names(&empty).is_empty());
    // A run without trajectory.bin.
    let run = base.join("run");
    sim(&run, false);
    let traj = fs::read(run.join("trajectory.bin")).unwrap();
    fs::remove_file(run.join("trajectory.bin")).unwrap();
    let before = names(&run);
    assert_refused(
        &["view", &run.to_string_lossy()],
        "trajectory.bin: no such file",
    );
    assert_eq!(names(&run), before);
    // A corrupt trajectory.bin: truncated, or garbage.
    for bad in [
        traj[..traj.len() / 3].to_vec(),
        b"not a trajectory".to_vec(),
    ] {
        fs::write(run.join("trajectory.bin"), bad).unwrap();
        let before = names(&run);
        assert_refused(
            &["view", &run.to_string_lossy()],
            "trajectory.bin: bad data",
        );
        assert_eq!(names(&run), before, "nothing written, no temporary file");
    }
    // An experiment directory whose runs have no trajectory.
    let exp = base.join("exp");
    fs::create_dir_all(exp.join("runs")).unwrap();
    fs::rename(&run, exp.join("runs/a")).unwrap();
    fs::remove_file(exp.join("runs/a/trajectory.bin")).unwrap();
    assert_refused(
        &["view", &exp.to_string_lossy()],
        "no run under it has a trajectory.bin",
    );
    assert!(!exp.join("replay.html").exists());
    // A frame budget below 2.
    assert_refused(
        &["view", &exp.to_string_lossy(), "--frames", "1"],
        "invalid --frames 1",
    );
    let _ = fs::remove_dir_all(&base);
}

#[test]
fn view_of_an_experiment_directory_has_a_picker_of_its_runs() {
    let base = scratch("view-exp");
    sim(&base.join("runs/first"), false);
    sim(&base.join("runs/second"), false);
    let out = swarm_ok(&["view", &base.to_string_lossy()]);
    assert_eq!(out.trim(), base.join("replay.html").to_string_lossy());
    let html = fs::read_to_string(base.join("replay.html")).unwrap();
    assert!(html.contains("\"name\":\"first\"") && html.contains("\"name\":\"second\""));
    assert!(!base.join("trajectories.gif").exists());
    let _ = fs::remove_dir_all(&base);
}

#[test]
fn a_write_the_file_system_refuses_exits_1_and_leaves_nothing_half_done() {
    let base = scratch("view-refused");
    let run = base.join("run");
    sim(&run, false);
    // replay.html is a directory: the file cannot be renamed into place.
    fs::create_dir_all(run.join("replay.html")).unwrap();
    let before = names(&run);
    let o = swarm(&["view", &run.to_string_lossy()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("replay.html"), "{err}");
    assert_eq!(
        names(&run),
        before,
        "no temporary file, no gif without its page"
    );
    let _ = fs::remove_dir_all(&base);
}
