//! `write_view` on synthetic run and experiment directories: what it writes,
//! and that bad input is refused with nothing written.

mod common;

use common::*;
use std::fs;
use swarm_view::{write_view, ViewError, ViewOptions};

fn opts() -> ViewOptions {
    ViewOptions::default()
}

/// The JSON data block of a page.
fn page_data(html: &str) -> serde_json::Value {
    let start = html.find("id=\"replay-data\">").unwrap() + "id=\"replay-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    serde_json::from_str(&html[start..end]).unwrap()
}

#[test]
fn run_directory_gets_a_page_and_a_gif() {
    let d = out_dir("run_page_and_gif");
    let run = d.join("r");
    write_run(&run, 8, 3000, vec![], ring(8, 3000));
    let files = write_view(&run, &opts()).unwrap();
    assert_eq!(
        files,
        vec![run.join("replay.html"), run.join("trajectories.gif")]
    );
    let html = fs::read_to_string(run.join("replay.html")).unwrap();
    let data = page_data(&html);
    assert_eq!(data["format"], "swarm-replay/1");
    let r = &data["runs"][0];
    assert_eq!(r["n"], 8);
    assert_eq!(r["dbar"], DBAR);
    let steps: Vec<u64> = serde_json::from_value(r["frame_step"].clone()).unwrap();
    assert_eq!(steps.len(), 500);
    assert_eq!((steps[0], *steps.last().unwrap()), (0, 3000));
    // Positions decode to within half a quantisation step of the truth.
    let pos = swarm_view::browser::base64_decode(r["pos"].as_str().unwrap()).unwrap();
    assert_eq!(pos.len(), 500 * 8 * 6);
    let lo: [f64; 3] = serde_json::from_value(r["lo"].clone()).unwrap();
    let sc: [f64; 3] = serde_json::from_value(r["scale"].clone()).unwrap();
    let truth = ring(8, 3000);
    for (j, &k) in steps.iter().enumerate() {
        for i in 0..8 {
            let p = truth(k as usize, i);
            for a in 0..3 {
                let o = ((j * 8 + i) * 3 + a) * 2;
                let q = u16::from_le_bytes([pos[o], pos[o + 1]]);
                let x = lo[a] + q as f64 * sc[a];
                assert!(
                    (x - p[a]).abs() <= sc[a] / 2.0 + 1e-12,
                    "frame {j} agent {i}"
                );
            }
        }
    }
    // μ at a frame is the exact row of that state.
    assert_eq!(r["mu_p"][499], 0.4);
    // The GIF: 480 × 360, 60 frames, the last held, looping, small.
    let bytes = fs::read(run.join("trajectories.gif")).unwrap();
    assert!(bytes.len() < 1_500_000, "{} bytes", bytes.len());
    let mut o = gif::DecodeOptions::new();
    o.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = o.read_info(bytes.as_slice()).unwrap();
    assert_eq!((dec.width(), dec.height()), (480, 360));
    let mut frames = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        frames.push((f.delay, f.buffer.to_vec()));
    }
    assert_eq!(frames.len(), swarm_view::anim::GIF_FRAMES);
    assert_eq!(frames.last().unwrap().0, swarm_view::anim::GIF_HOLD_CS);
    assert_ne!(frames[0].1, frames[30].1, "the animation moves");
    // Nothing else was left behind (no temporary files).
    assert_eq!(
        listing(&run),
        [
            "config.toml",
            "metrics.csv",
            "replay.html",
            "summary.json",
            "trajectories.gif",
            "trajectory.bin"
        ]
    );
}

#[test]
fn failed_agents_are_carried_as_spans() {
    let d = out_dir("failed_spans");
    let f = |agent, step, cause: &str| swarm_output::Fault {
        agent,
        step,
        cause: cause.into(),
    };
    write_run(
        &d,
        4,
        200,
        vec![
            f(1, 50, "process died"),
            f(1, 120, "rejoined: planning again"),
        ],
        ring(4, 200),
    );
    write_view(
        &d,
        &ViewOptions {
            frames: 50,
            gif: false,
        },
    )
    .unwrap();
    let data = page_data(&fs::read_to_string(d.join("replay.html")).unwrap());
    assert_eq!(
        data["runs"][0]["failed"],
        serde_json::json!([{"agent": 1, "from": 50, "until": 120}])
    );
    assert!(!d.join("trajectories.gif").exists(), "gif: false");
}

#[test]
fn experiment_directory_gets_one_page_with_every_replayable_run() {
    let d = out_dir("experiment_page");
    write_run(&d.join("runs/b-n150"), 150, 400, vec![], grid(150, 400));
    write_run(&d.join("runs/a-n8"), 8, 400, vec![], ring(8, 400));
    // A run without a trajectory is left out, a directory without a
    // summary is not a run.
    write_run(&d.join("runs/c-notraj"), 3, 10, vec![], ring(3, 10));
    fs::remove_file(d.join("runs/c-notraj/trajectory.bin")).unwrap();
    fs::create_dir_all(d.join("runs/d.partial")).unwrap();
    let files = write_view(&d, &opts()).unwrap();
    assert_eq!(files, vec![d.join("replay.html")]);
    let data = page_data(&fs::read_to_string(d.join("replay.html")).unwrap());
    let names: Vec<&str> = data["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["a-n8", "b-n150"]);
    assert!(!d.join("trajectories.gif").exists());
}

#[test]
fn experiment_frames_are_cut_to_the_page_budget() {
    let d = out_dir("experiment_budget");
    // 40 runs of n = 150: 6000 agents, so 1e6 / 6000 = 166 frames each.
    for s in 0..40 {
        write_run(
            &d.join(format!("runs/n150-seed{s}")),
            150,
            300,
            vec![],
            grid(150, 300),
        );
    }
    write_view(&d, &opts()).unwrap();
    let html = fs::read_to_string(d.join("replay.html")).unwrap();
    let data = page_data(&html);
    for r in data["runs"].as_array().unwrap() {
        assert_eq!(r["frame_step"].as_array().unwrap().len(), 166);
    }
    assert!(html.len() < 8_500_000, "{} bytes", html.len());
}

#[test]
fn bad_input_is_refused_and_nothing_is_written() {
    let d = out_dir("bad_input");
    // No such directory.
    let e = write_view(&d.join("nope"), &opts()).unwrap_err();
    assert!(
        matches!(e, ViewError::NoDirectory(_)) && e.is_bad_input(),
        "{e}"
    );
    // An empty directory.
    let empty = d.join("empty");
    fs::create_dir_all(&empty).unwrap();
    let e = write_view(&empty, &opts()).unwrap_err();
    assert!(
        matches!(e, ViewError::NotARunDirectory(_)) && e.is_bad_input(),
        "{e}"
    );
    assert!(listing(&empty).is_empty());
    // A run without trajectory.bin.
    let run = d.join("notraj");
    write_run(&run, 3, 20, vec![], ring(3, 20));
    fs::remove_file(run.join("trajectory.bin")).unwrap();
    let before = listing(&run);
    let e = write_view(&run, &opts()).unwrap_err();
    assert!(e.to_string().contains("trajectory.bin"), "{e}");
    assert!(matches!(e, ViewError::MissingFile(_)) && e.is_bad_input());
    assert_eq!(listing(&run), before);
    // A corrupt trajectory.bin (garbage; truncated; inconsistent with the
    // summary): refused, an earlier replay.html kept as it was.
    let run = d.join("corrupt");
    write_run(&run, 3, 20, vec![], ring(3, 20));
    fs::write(run.join("replay.html"), "earlier").unwrap();
    let good = fs::read(run.join("trajectory.bin")).unwrap();
    let before = listing(&run);
    for bad in [
        b"\xff\xfe garbage".to_vec(),
        good[..good.len() / 2].to_vec(),
        Vec::new(),
    ] {
        fs::write(run.join("trajectory.bin"), &bad).unwrap();
        let e = write_view(&run, &opts()).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("trajectory.bin"),
            "{e}"
        );
        assert_eq!(listing(&run), before);
        assert_eq!(
            fs::read_to_string(run.join("replay.html")).unwrap(),
            "earlier"
        );
    }
    // Decodable, but for another n than the summary's.
    write_run(&d.join("other"), 4, 20, vec![], ring(4, 20));
    fs::copy(d.join("other/trajectory.bin"), run.join("trajectory.bin")).unwrap();
    let e = write_view(&run, &opts()).unwrap_err();
    assert!(e.to_string().contains("n_agents = 4"), "{e}");
    // An experiment directory without any replayable run.
    let exp = d.join("exp");
    write_run(&exp.join("runs/x"), 3, 10, vec![], ring(3, 10));
    fs::remove_file(exp.join("runs/x/trajectory.bin")).unwrap();
    let e = write_view(&exp, &opts()).unwrap_err();
    assert!(matches!(e, ViewError::NoRuns(_)) && e.is_bad_input(), "{e}");
    assert!(!exp.join("replay.html").exists());
    // Too few frames.
    let e = write_view(
        &d.join("other"),
        &ViewOptions {
            frames: 1,
            gif: true,
        },
    )
    .unwrap_err();
    assert!(matches!(e, ViewError::BadOption(_)) && e.to_string().contains("--frames 1"));
}

#[test]
fn a_refused_write_leaves_no_temporary_file() {
    let d = out_dir("refused_write");
    write_run(&d, 3, 20, vec![], ring(3, 20));
    // replay.html is a directory: the rename into place fails.
    fs::create_dir_all(d.join("replay.html")).unwrap();
    let before = listing(&d);
    let e = write_view(&d, &opts()).unwrap_err();
    assert!(
        matches!(e, ViewError::Io { .. }) && !e.is_bad_input(),
        "{e}"
    );
    assert!(e.to_string().contains("replay.html"), "{e}");
    assert_eq!(
        listing(&d),
        before,
        "no temporary file left, no gif renamed"
    );
}
