//! The replay page in a real headless Chromium (Debian's `chromium`; `.ci/run`
//! installs it where it is missing). Without a browser these tests FAIL,
//! saying how to install one: they never pass without having looked.
//!
//! What they check, from the page's own state (`window.replayState`, which
//! the page updates after every drawing) and from screenshots:
//! * every agent is drawn at the first and at the last frame: n discs on the
//!   canvas, and in the screenshot the pixel at each disc's centre has that
//!   agent's hue (no other agent's);
//! * dragging the slider with real mouse events moves them (every disc's
//!   position changes, the frame and time follow the thumb); play/pause,
//!   rotating by drag and seeking on the curves work;
//! * no network request is made: every request the page's DevTools session
//!   saw is its own `file://` document; the page reports no CSP violation;
//!   a `fetch` from inside the page is refused by its CSP; and in the
//!   browser's network log (`--log-net-log`) no request comes from a page
//!   other than a control page without the CSP, whose request is there —
//!   which shows the log would have caught one;
//! * an experiment page's run picker switches to a 150-agent run, all 150
//!   drawn at the first and the last frame.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;
use swarm_view::browser::{net_log_requests, Browser, LaunchOptions, Page};

const W: u32 = 1200;
const H: u32 = 900;

fn launch(net_log: Option<&Path>) -> Browser {
    Browser::launch(&LaunchOptions {
        net_log: net_log.map(Path::to_path_buf),
        extra_args: vec![],
    })
    .unwrap_or_else(|e| panic!("the replay page test needs a headless browser: {e}"))
}

fn file_url(p: &Path) -> String {
    format!("file://{}", p.canonicalize().unwrap().display())
}

fn state(b: &mut Browser, p: &Page) -> Value {
    b.eval(p, "window.replayState").unwrap()
}

/// Hue in degrees and saturation (HSL) of an sRGB pixel.
fn hue_sat(c: [u8; 3]) -> (f64, f64) {
    let [r, g, b] = c.map(|x| x as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let l = (max + min) / 2.0;
    let d = max - min;
    if d < 1e-9 {
        return (0.0, 0.0);
    }
    let s = d / (1.0 - (2.0 * l - 1.0).abs());
    let h = if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h, s)
}

fn hue_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The agents drawn in their own colour in the screenshot: of nine pixels
/// of each disc (its centre and eight at half its radius around it), at
/// least six have a saturated colour whose hue is nearer to that agent's
/// than to any other agent's (a nearer disc may cover a side of it).
fn agents_seen_in_screenshot(
    png: &[u8],
    st: &Value,
    canvas_left: f64,
    canvas_top: f64,
) -> Vec<usize> {
    let img = image::load_from_memory(png).unwrap().to_rgb8();
    let discs = st["discs"].as_array().unwrap();
    let hues: Vec<(usize, f64)> = discs
        .iter()
        .map(|d| {
            let c: [u8; 3] = serde_json::from_value(d["rgb"].clone()).unwrap();
            (d["i"].as_u64().unwrap() as usize, hue_sat(c).0)
        })
        .collect();
    let mut seen = Vec::new();
    for d in discs {
        let i = d["i"].as_u64().unwrap() as usize;
        let r = d["r"].as_f64().unwrap();
        let mut hits = 0;
        for k in 0..9 {
            let (dx, dy) = if k == 0 {
                (0.0, 0.0)
            } else {
                let a = (k - 1) as f64 * std::f64::consts::FRAC_PI_4;
                (0.5 * r * a.cos(), 0.5 * r * a.sin())
            };
            let x = (canvas_left + d["x"].as_f64().unwrap() + dx).round();
            let y = (canvas_top + d["y"].as_f64().unwrap() + dy).round();
            if x < 0.0 || y < 0.0 || x >= img.width() as f64 || y >= img.height() as f64 {
                continue;
            }
            let (h, s) = hue_sat(img.get_pixel(x as u32, y as u32).0);
            if s < 0.25 {
                continue;
            }
            let nearest = hues
                .iter()
                .min_by(|a, b| hue_gap(a.1, h).total_cmp(&hue_gap(b.1, h)))
                .unwrap()
                .0;
            if nearest == i {
                hits += 1;
            }
        }
        if hits >= 6 {
            seen.push(i);
        }
    }
    seen.sort();
    seen
}

fn rect(b: &mut Browser, p: &Page, id: &str) -> [f64; 4] {
    let v = b
        .eval(
            p,
            &format!(
                "(() => {{ const r = document.getElementById('{id}').getBoundingClientRect(); \
                 return [r.left, r.top, r.width, r.height]; }})()"
            ),
        )
        .unwrap();
    serde_json::from_value(v).unwrap()
}

fn click(b: &mut Browser, p: &Page, x: f64, y: f64) {
    b.mouse(p, "mousePressed", x, y).unwrap();
    b.mouse(p, "mouseReleased", x, y).unwrap();
}

fn positions(st: &Value) -> Vec<(f64, f64)> {
    let mut v: Vec<(usize, f64, f64)> = st["discs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            (
                d["i"].as_u64().unwrap() as usize,
                d["x"].as_f64().unwrap(),
                d["y"].as_f64().unwrap(),
            )
        })
        .collect();
    v.sort_by_key(|t| t.0);
    v.into_iter().map(|t| (t.1, t.2)).collect()
}

#[test]
fn run_page_draws_every_agent_and_its_slider_moves_them_without_network() {
    let d = out_dir("chromium_run_page");
    let run = d.join("ring8");
    let n = 8;
    write_run(&run, n, 3000, vec![], ring(n, 3000));
    swarm_view::write_view(
        &run,
        &swarm_view::ViewOptions {
            frames: 500,
            gif: false,
        },
    )
    .unwrap();
    // A control page without a CSP that does make a request.
    let control = d.join("control.html");
    std::fs::write(
        &control,
        "<!DOCTYPE html><title>control</title><script>fetch('http://127.0.0.1:9/control-probe')\
         .catch(() => 0).then(() => { document.title = 'done'; });</script>",
    )
    .unwrap();
    let net_log = d.join("netlog.json");
    let mut b = launch(Some(&net_log));
    let p = b.new_page(W, H).unwrap();
    b.navigate(&p, &file_url(&run.join("replay.html"))).unwrap();
    b.wait_for(
        &p,
        "window.replayState && window.replayState.firstFrameMs",
        Duration::from_secs(30),
    )
    .unwrap();
    let canvas = rect(&mut b, &p, "scene");
    // Trails off (a real click on the checkbox), so that the screenshot
    // shows the discs alone.
    let tr = rect(&mut b, &p, "trails");
    click(&mut b, &p, tr[0] + tr[2] / 2.0, tr[1] + tr[3] / 2.0);
    assert_eq!(state(&mut b, &p)["trails"], false);

    // First frame: n agents drawn, each visible in its own colour.
    let s0 = state(&mut b, &p);
    assert_eq!(s0["n"], n);
    assert_eq!(s0["frame"], 0);
    assert_eq!(s0["frames"], 500);
    assert_eq!(s0["drawn"], n, "{s0}");
    assert_eq!(s0["violations"], serde_json::json!([]));
    let shot0 = b.screenshot(&p).unwrap();
    assert_eq!(
        agents_seen_in_screenshot(&shot0, &s0, canvas[0], canvas[1]),
        (0..n).collect::<Vec<_>>(),
        "first frame"
    );

    // Drag the slider's thumb from the left end past the right end.
    let sl = rect(&mut b, &p, "slider");
    let y = sl[1] + sl[3] / 2.0;
    b.mouse(&p, "mousePressed", sl[0] + 6.0, y).unwrap();
    for k in 1..=12 {
        b.mouse(
            &p,
            "mouseMoved",
            sl[0] + 6.0 + (sl[2] + 20.0) * k as f64 / 12.0,
            y,
        )
        .unwrap();
    }
    b.mouse(&p, "mouseReleased", sl[0] + sl[2] + 26.0, y)
        .unwrap();
    let s1 = state(&mut b, &p);
    assert_eq!(s1["frame"], 499, "{s1}");
    assert_eq!(s1["step"], 3000);
    assert!((s1["t"].as_f64().unwrap() - 30.0).abs() < 1e-9);
    assert_eq!(s1["drawn"], n);
    let (a, z) = (positions(&s0), positions(&s1));
    for i in 0..n {
        let moved = ((a[i].0 - z[i].0).powi(2) + (a[i].1 - z[i].1).powi(2)).sqrt();
        assert!(moved > 5.0, "agent {i} moved only {moved} px");
    }
    let shot1 = b.screenshot(&p).unwrap();
    assert_eq!(
        agents_seen_in_screenshot(&shot1, &s1, canvas[0], canvas[1]),
        (0..n).collect::<Vec<_>>(),
        "last frame"
    );
    assert_ne!(shot0, shot1);
    // Trails on again: the same frame, now with trails behind the discs.
    click(&mut b, &p, tr[0] + tr[2] / 2.0, tr[1] + tr[3] / 2.0);
    let st = state(&mut b, &p);
    assert_eq!(
        (st["trails"].clone(), st["frame"].clone()),
        (true.into(), 499.into())
    );
    assert_ne!(b.screenshot(&p).unwrap(), shot1, "trails drawn");

    // A click in the middle of the slider goes to the middle frame.
    click(&mut b, &p, sl[0] + sl[2] / 2.0, y);
    let sm = state(&mut b, &p);
    let fm = sm["frame"].as_i64().unwrap();
    assert!((fm - 250).abs() <= 15, "{sm}");
    let mid = positions(&sm);
    assert!((0..n).all(|i| mid[i] != a[i] && mid[i] != z[i]));

    // Seeking on the curves: a click at a quarter of the time axis.
    let cv = rect(&mut b, &p, "curves");
    let x_quarter = cv[0] + 44.0 + (cv[2] - 44.0 - 12.0) * 0.25;
    click(&mut b, &p, x_quarter, cv[1] + cv[3] / 2.0);
    let sq = state(&mut b, &p);
    assert!((sq["t"].as_f64().unwrap() - 7.5).abs() < 0.2, "{sq}");

    // Rotating: a drag on the canvas moves the discs, not the time.
    let before = positions(&sq);
    let (cx, cy) = (canvas[0] + canvas[2] / 2.0, canvas[1] + canvas[3] / 2.0);
    b.mouse(&p, "mousePressed", cx, cy).unwrap();
    b.mouse(&p, "mouseMoved", cx + 60.0, cy + 10.0).unwrap();
    b.mouse(&p, "mouseMoved", cx + 120.0, cy + 20.0).unwrap();
    b.mouse(&p, "mouseReleased", cx + 120.0, cy + 20.0).unwrap();
    let sr = state(&mut b, &p);
    assert_eq!(sr["frame"], sq["frame"]);
    assert_ne!(positions(&sr), before);
    assert_eq!(sr["drawn"], n);

    // Play, then pause.
    let pb = rect(&mut b, &p, "play");
    let f0 = sr["frame"].as_i64().unwrap();
    click(&mut b, &p, pb[0] + pb[2] / 2.0, pb[1] + pb[3] / 2.0);
    b.wait_for(
        &p,
        &format!("window.replayState.playing && window.replayState.frame > {f0}"),
        Duration::from_secs(30),
    )
    .unwrap();
    click(&mut b, &p, pb[0] + pb[2] / 2.0, pb[1] + pb[3] / 2.0);
    let sp = state(&mut b, &p);
    assert_eq!(sp["playing"], false);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(state(&mut b, &p)["frame"], sp["frame"], "paused");

    // The page has made no request but its own document, and reports no
    // CSP violation.
    let urls: Vec<String> = b
        .events()
        .iter()
        .filter(|e| {
            e["method"] == "Network.requestWillBeSent" && e["sessionId"] == p.session.as_str()
        })
        .map(|e| {
            e["params"]["request"]["url"]
                .as_str()
                .unwrap_or("")
                .to_string()
        })
        .collect();
    assert_eq!(urls, vec![file_url(&run.join("replay.html"))]);
    assert_eq!(state(&mut b, &p)["violations"], serde_json::json!([]));
    // Its CSP refuses a fetch from inside the page.
    let r = b
        .eval(
            &p,
            "fetch('http://127.0.0.1:9/blocked-by-csp').then(() => 'fetched', (e) => 'refused: ' + e)",
        )
        .unwrap();
    assert!(r.as_str().unwrap().starts_with("refused"), "{r}");
    let v = b
        .wait_for(
            &p,
            "window.replayState.violations.length > 0 && window.replayState.violations",
            Duration::from_secs(10),
        )
        .unwrap();
    assert!(v[0].as_str().unwrap().starts_with("connect-src"), "{v}");

    // The control page's request reaches the network stack.
    let c = b.new_page(400, 300).unwrap();
    b.navigate(&c, &file_url(&control)).unwrap();
    b.wait_for(&c, "document.title === 'done'", Duration::from_secs(30))
        .unwrap();
    b.close().unwrap();

    let reqs = net_log_requests(&net_log).unwrap();
    let from_pages: Vec<&str> = reqs
        .iter()
        .filter(|r| r.is_from_page())
        .map(|r| r.url.as_str())
        .collect();
    for r in reqs.iter().filter(|r| !r.is_from_page()) {
        eprintln!(
            "the browser's own request (not a page's): {} [{}]",
            r.url, r.isolation_key
        );
    }
    assert_eq!(
        from_pages,
        vec!["http://127.0.0.1:9/control-probe"],
        "only the control page's request may come from a page"
    );
}

#[test]
fn experiment_page_picks_a_150_agent_run_and_draws_all_of_them() {
    let d = out_dir("chromium_experiment_page");
    write_run(&d.join("runs/a-ring8"), 8, 600, vec![], ring(8, 600));
    let f = swarm_output::Fault {
        agent: 3,
        step: 300,
        cause: "process died".into(),
    };
    write_run(&d.join("runs/b-grid150"), 150, 600, vec![f], grid(150, 600));
    swarm_view::write_view(&d, &swarm_view::ViewOptions::default()).unwrap();
    let mut b = launch(None);
    let p = b.new_page(W, H).unwrap();
    b.navigate(&p, &file_url(&d.join("replay.html"))).unwrap();
    b.wait_for(
        &p,
        "window.replayState && window.replayState.firstFrameMs",
        Duration::from_secs(30),
    )
    .unwrap();
    let s = state(&mut b, &p);
    assert_eq!(
        (s["runs"].clone(), s["run"].clone(), s["n"].clone()),
        (2.into(), "a-ring8".into(), 8.into())
    );
    assert_eq!(s["drawn"], 8);
    // Pick the second run in the picker.
    b.eval(
        &p,
        "(() => { const s = document.getElementById('run'); s.value = '1'; \
         s.dispatchEvent(new Event('change')); })()",
    )
    .unwrap();
    let s = state(&mut b, &p);
    assert_eq!(
        (s["run"].clone(), s["n"].clone(), s["frame"].clone()),
        ("b-grid150".into(), 150.into(), 0.into())
    );
    assert_eq!(s["drawn"], 150, "first frame");
    assert_eq!(s["failed"], 0);
    // End: the last frame, all 150 drawn, agent 3 failed since step 300.
    b.key(&p, "End", "End", 35).unwrap();
    let s = state(&mut b, &p);
    assert_eq!(s["frame"], s["frames"].as_i64().unwrap() - 1);
    assert_eq!(s["step"], 600);
    assert_eq!(s["drawn"], 150, "last frame");
    assert_eq!(s["failed"], 1);
    let failed: Vec<u64> = s["discs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["failed"] == true)
        .map(|d| d["i"].as_u64().unwrap())
        .collect();
    assert_eq!(failed, vec![3]);
    assert_eq!(s["violations"], serde_json::json!([]));
    b.close().unwrap();
}
