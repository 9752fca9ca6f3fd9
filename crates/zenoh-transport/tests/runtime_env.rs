//! `swarm_zenoh::runtime::check` agrees with Zenoh itself: every value it
//! passes opens a session, every value it refuses makes Zenoh (or Tokio)
//! panic. Each value is tried in a child process (this test binary run
//! again with only `open_a_session_under_the_env` and the value in
//! `ZENOH_RUNTIME`), since Zenoh reads the variable once per process.

use std::process::Command;

use swarm_ipc::ZenohMode;
use swarm_zenoh::{RunKey, Settings};

const CHILD: &str = "SWARM_ZENOH_RUNTIME_CHILD";

fn config(mode: ZenohMode, listen: &[String], connect: &[String]) -> zenoh::Config {
    Settings {
        mode,
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        key: RunKey::from_bytes([0; 16]),
    }
    .zenoh_config()
    .expect("a valid configuration")
}

/// In a child: two sessions over a loopback link and one message between
/// them, so that every pool Zenoh builds from the variable is used
/// (accepting, transmitting, receiving, the application's). In the
/// parent run of the suite: nothing.
#[test]
fn open_a_session_under_the_env() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    use zenoh::Wait;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let endpoint = vec![format!("tcp/127.0.0.1:{port}")];
    let a = zenoh::open(config(ZenohMode::Peer, &endpoint, &[]))
        .wait()
        .expect("a session");
    let (tx, rx) = std::sync::mpsc::channel();
    let _sub = a
        .declare_subscriber("runtime-env/ping")
        .callback(move |_| {
            let _ = tx.send(());
        })
        .wait()
        .expect("a subscriber");
    let b = zenoh::open(config(ZenohMode::Client, &[], &endpoint))
        .wait()
        .expect("a client session");
    // Repeated until it arrives: the subscription may still be on its way.
    let got = (0..100).any(|_| {
        b.put("runtime-env/ping", "x").wait().expect("a put");
        rx.recv_timeout(std::time::Duration::from_millis(100))
            .is_ok()
    });
    assert!(got, "no message over the loopback link");
    b.close().wait().expect("closed");
    a.close().wait().expect("closed");
}

#[test]
fn the_check_agrees_with_zenoh_on_every_value() {
    let exe = std::env::current_exe().expect("the test binary");
    let values = [
        ("()", true),
        ("(rx: (worker_threads: 1))", true),
        ("(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app))", true),
        ("(tx: (handover: Some(app)), app: (worker_threads: 2))", true),
        ("", false),
        ("garbage", false),
        ("(rx: (worker_threads: 0))", false),
        ("(app: (max_blocking_threads: 0))", false),
        ("(rx: (workers: 1))", false),
        ("(io: (worker_threads: 1))", false),
        ("(rx: Some((worker_threads: 1)))", false),
        ("(rx: (worker_threads: Some(1)))", false),
    ];
    for (value, valid) in values {
        assert_eq!(
            swarm_zenoh::runtime::check(value).is_ok(),
            valid,
            "the check on {value:?}"
        );
        let out = Command::new(&exe)
            .args(["--exact", "open_a_session_under_the_env", "--nocapture"])
            .env(CHILD, "1")
            .env(swarm_zenoh::runtime::ZENOH_RUNTIME_ENV, value)
            .output()
            .expect("the child runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.success(),
            valid,
            "Zenoh under ZENOH_RUNTIME={value:?}: {}\n{stderr}",
            out.status
        );
        if !valid {
            assert!(stderr.contains("panicked"), "{value:?}: {stderr}");
        }
    }
}
