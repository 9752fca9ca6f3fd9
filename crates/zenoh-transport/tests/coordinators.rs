//! At most one coordinator per run id: a second one, started beside a
//! running one or at the same moment, refuses (`CoordinatorAlive`). Sessions
//! on loopback only, each test on its own port and run id.

use std::time::{Duration, Instant};

use swarm_ipc::ZenohMode;
use swarm_zenoh::{RunKey, Settings, ZenohCoordinator, ZenohError};

fn free_port() -> u16 {
    std::net::TcpListener::bind(("127.0.0.1", 0))
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

fn settings(mode: ZenohMode, listen: &[String], connect: &[String]) -> Settings {
    Settings {
        mode,
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        key: RunKey::from_bytes([3; 16]),
    }
}

/// Opens a client coordinator, retrying while the listener is not up yet.
fn open_client(run: &str, ep: &str) -> Result<ZenohCoordinator, ZenohError> {
    let s = settings(ZenohMode::Client, &[], &[ep.to_string()]);
    let t = Instant::now();
    loop {
        match ZenohCoordinator::open(run, 3, &s) {
            Err(ZenohError::Open(_)) if t.elapsed() < Duration::from_secs(20) => {
                std::thread::sleep(Duration::from_millis(2));
            }
            r => return r,
        }
    }
}

#[test]
fn a_second_coordinator_beside_a_running_one_refuses() {
    let run = format!("coord2-{}", std::process::id());
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let first = ZenohCoordinator::open(
        &run,
        3,
        &settings(ZenohMode::Peer, std::slice::from_ref(&ep), &[]),
    )
    .expect("the first coordinator");
    let e = open_client(&run, &ep).expect_err("a second coordinator went on");
    assert!(matches!(e, ZenohError::CoordinatorAlive { .. }), "{e}");
    assert!(e.to_string().contains("another coordinator"), "{e}");
    drop(first);
}

#[test]
fn of_two_coordinators_started_together_at_most_one_goes_on() {
    // The second connects while the first is still checking: before the
    // claim, both went on (the first's token came only after its check).
    for round in 0..3 {
        let run = format!("coord-race-{}-{round}", std::process::id());
        let ep = format!("tcp/127.0.0.1:{}", free_port());
        let second = {
            let (run, ep) = (run.clone(), ep.clone());
            std::thread::spawn(move || open_client(&run, &ep))
        };
        let first = ZenohCoordinator::open(
            &run,
            3,
            &settings(ZenohMode::Peer, std::slice::from_ref(&ep), &[]),
        );
        let second = second.join().expect("second coordinator's thread");
        assert!(
            first.is_err() || second.is_err(),
            "round {round}: two coordinators of one run went on"
        );
        for r in [first.as_ref().err(), second.as_ref().err()]
            .into_iter()
            .flatten()
        {
            assert!(matches!(r, ZenohError::CoordinatorAlive { .. }), "{r}");
        }
    }
}
