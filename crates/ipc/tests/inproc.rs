//! End-to-end tests inside one process: separate iceoryx2 nodes (one per
//! port set), agents on their own threads. Each test has its own namespace.

use std::sync::{Arc, Barrier};
use std::thread;
use std::time::{Duration, Instant};

use swarm_ipc::testing::{echo_plan, stamped, test_agents};

/// What readers see of a plan this (test) process wrote.
fn ours(plan: PlanMsg) -> PlanMsg {
    stamped(plan, std::process::id())
}
use swarm_ipc::*;

const T: Duration = Duration::from_secs(10);

fn finish(ns: &RunNamespace) {
    ns.remove_files().expect("remove files");
    assert!(ns.leftover_files().is_empty(), "{:?}", ns.leftover_files());
}

#[test]
fn round_trip_n3_with_cluster_plan() {
    let ns = RunNamespace::unique("rt-n3");
    let n = 3;
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let subscribed = Arc::new(Barrier::new(n + 1));

    let handles: Vec<_> = (0..n)
        .map(|i| {
            let ns = ns.clone();
            let subscribed = subscribed.clone();
            thread::spawn(move || -> Vec<PlanMsg> {
                let mut ports = AgentPorts::open(&ns, i, n).unwrap();
                if i == 1 {
                    ports.open_plan_reader(2).unwrap();
                }
                subscribed.wait();
                let mut seen = Vec::new();
                loop {
                    let state = ports.wait_state(T).unwrap().expect("state in time");
                    if state.is_stop() {
                        return seen;
                    }
                    assert_eq!(state.n_agents as usize, n);
                    if i == 1 {
                        // wait for agent 2's plan of this step. Within the
                        // resync window after a new subscription a wait
                        // returns `TimedOut` after a 1 ms poll (documented on
                        // `wait_woken`): only the overall wait is bounded.
                        let t0 = Instant::now();
                        let p = loop {
                            if let Some(p) = ports.latest_plan(2).unwrap() {
                                if p.step == state.step {
                                    break p;
                                }
                            }
                            assert!(
                                t0.elapsed() < T,
                                "no plan of agent 2 at step {}",
                                state.step
                            );
                            ports.wait_woken(T).unwrap();
                        };
                        seen.push(p);
                    }
                    let plan = echo_plan(&state, i);
                    ports.publish_plan(&plan).unwrap();
                    if i == 2 {
                        ports.wake_agents(&[1]).unwrap();
                    }
                    ports.wake_coordinator().unwrap();
                }
            })
        })
        .collect();

    coord.wait_for_agents(T).unwrap();
    assert_eq!(coord.attached_agents(), n);
    assert_eq!(coord.connected_publishers(), n);
    subscribed.wait();

    let steps = 20u64;
    for step in 0..steps {
        let agents = test_agents(step, n);
        coord
            .publish_state(step, 4, Command::Plan, &agents)
            .unwrap();
        assert_eq!(coord.wake_all().unwrap(), n);
        let mut plans = Vec::new();
        let t0 = Instant::now();
        while plans.len() < n {
            coord.drain_plans(&mut plans).unwrap();
            if plans.len() < n {
                assert!(t0.elapsed() < T, "plans missing at step {step}: {plans:?}");
                coord.wait_woken(T).unwrap();
            }
        }
        assert_eq!(plans.len(), n);
        let mut sent = SwarmStateMsg::ZERO;
        sent.step = step;
        sent.n_agents = n as u32;
        sent.horizon = 4;
        sent.agents[..n].copy_from_slice(&agents);
        for p in &plans {
            assert_eq!(*p, ours(echo_plan(&sent, p.agent as usize)));
        }
    }
    coord
        .publish_state(steps, 4, Command::Stop, &test_agents(steps, n))
        .unwrap();
    coord.wake_all().unwrap();
    let seen_by_1: Vec<Vec<PlanMsg>> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(seen_by_1[1].len(), steps as usize);
    for (k, p) in seen_by_1[1].iter().enumerate() {
        let mut sent = SwarmStateMsg::ZERO;
        sent.step = k as u64;
        sent.n_agents = n as u32;
        sent.horizon = 4;
        sent.agents[..n].copy_from_slice(&test_agents(k as u64, n));
        assert_eq!(
            *p,
            ours(echo_plan(&sent, 2)),
            "agent 1 got exactly agent 2's plan"
        );
    }
    drop(coord);
    finish(&ns);
}

#[test]
fn state_wait_skips_to_newest() {
    let ns = RunNamespace::unique("newest");
    let mut coord = CoordinatorPorts::create(&ns, 2).unwrap();
    let mut a = AgentPorts::open(&ns, 0, 2).unwrap();
    for step in 0..5 {
        coord
            .publish_state(step, 1, Command::Plan, &test_agents(step, 2))
            .unwrap();
    }
    coord.wake_all().unwrap();
    let s = a.wait_state(T).unwrap().unwrap();
    assert_eq!(s.step, 4, "skips to the newest queued broadcast");
    assert_eq!(s.agents[1], test_agents(4, 2)[1]);
    assert_eq!(
        s.agents[2],
        AgentStateMsg::ZERO,
        "entries beyond n are zero"
    );
    drop(s);
    assert!(a.wait_state(Duration::from_millis(20)).unwrap().is_none());
    // The timeout path returns (it does not wait for a wake-up forever):
    // a bound 100x the timeout, which no loaded machine reaches.
    let t0 = Instant::now();
    assert_eq!(
        a.wait_woken(Duration::from_millis(50)).unwrap(),
        Wake::TimedOut
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    drop(a);
    drop(coord);
    finish(&ns);
}

#[test]
fn late_reader_sees_the_current_plan_at_once() {
    // Agent 1 subscribes to agent 2 only *after* 2 wrote its plan, while 2
    // blocks: the blackboard hands the current plan to the new reader with
    // no action of the writer (a publish-subscribe history would reach it
    // only at 2's next send).
    let ns = RunNamespace::unique("late-reader");
    let n = 3;
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let published = Arc::new(Barrier::new(2));
    let p2 = published.clone();
    let ns2 = ns.clone();
    let t2 = thread::spawn(move || {
        let mut ports = AgentPorts::open(&ns2, 2, n).unwrap();
        let s = ports.wait_state(T).unwrap().unwrap();
        ports.publish_plan(&echo_plan(&s, 2)).unwrap();
        drop(s);
        p2.wait();
        // now block waiting for the next state (as in lockstep)
        let s = ports.wait_state(T).unwrap().unwrap();
        assert!(s.is_stop());
    });
    let mut a1 = AgentPorts::open(&ns, 1, n).unwrap();
    let _a0 = AgentPorts::open(&ns, 0, n).unwrap();
    coord.wait_for_agents(T).unwrap();
    coord
        .publish_state(0, 2, Command::Plan, &test_agents(0, n))
        .unwrap();
    coord.wake_all().unwrap();
    let s = a1.wait_state(T).unwrap().unwrap();
    published.wait();
    assert_eq!(a1.latest_plan(2), Err(ReceiveError::NoReader { agent: 2 }));
    let t_sub = Instant::now();
    a1.open_plan_reader(2).unwrap();
    eprintln!("open_plan_reader took {:?}", t_sub.elapsed());
    assert_eq!(a1.latest_plan(2).unwrap(), Some(ours(echo_plan(&s, 2))));
    // Agent 0 never planned: its board holds only its hello.
    a1.open_plan_reader(0).unwrap();
    assert_eq!(a1.latest_plan(0).unwrap(), None);
    drop(s);
    coord
        .publish_state(1, 2, Command::Stop, &test_agents(1, n))
        .unwrap();
    coord.wake_all().unwrap();
    t2.join().unwrap();
    drop((a1, _a0, coord));
    finish(&ns);
}

#[test]
fn n150_sizing_one_full_step_and_wide_fan_in() {
    let limit = raise_fd_limit().unwrap();
    assert!(limit >= 4096, "fd limit {limit}");
    let ns = RunNamespace::unique("n150");
    let n = 150;
    let t0 = Instant::now();
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let created = t0.elapsed();
    // All 150 agents in this thread (ports are not Send).
    let mut agents: Vec<AgentPorts> = (0..n)
        .map(|i| AgentPorts::open(&ns, i, n).unwrap())
        .collect();
    coord.wait_for_agents(T).unwrap();
    // every other agent subscribes to agent 0: coordinator + 149 subscribers
    for a in agents.iter_mut().skip(1) {
        a.open_plan_reader(0).unwrap();
    }
    coord
        .publish_state(0, 8, Command::Plan, &test_agents(0, n))
        .unwrap();
    assert_eq!(coord.wake_all().unwrap(), n);
    let mut states = Vec::new();
    for a in agents.iter_mut() {
        let s = a.wait_state(T).unwrap().unwrap();
        let p = echo_plan(&s, a.agent());
        a.publish_plan(&p).unwrap();
        a.wake_coordinator().unwrap();
        states.push(s);
    }
    let mut plans = Vec::new();
    while plans.len() < n {
        coord.drain_plans(&mut plans).unwrap();
        if plans.len() < n {
            coord.wait_woken(T).unwrap();
        }
    }
    assert_eq!(plans.len(), n);
    for p in &plans {
        assert_eq!(
            *p,
            ours(echo_plan(&states[p.agent as usize], p.agent as usize))
        );
    }
    for a in agents.iter_mut().skip(1) {
        assert_eq!(a.latest_plan(0).unwrap().unwrap(), plans[0]);
    }
    // one more agent 0 port set is refused: exactly one publisher per plan service
    match AgentPorts::open(&ns, 0, n) {
        Err(OpenError::AgentAlreadyAttached { agent: 0 }) => {}
        other => panic!("expected AgentAlreadyAttached, got {other:?}"),
    }
    eprintln!(
        "n=150: created in {created:?}, fd limit {limit}, open fds {}",
        std::fs::read_dir("/proc/self/fd").unwrap().count()
    );
    drop(states);
    drop(agents);
    drop(coord);
    finish(&ns);
}

#[test]
fn n2_minimal_run() {
    let ns = RunNamespace::unique("n2");
    let mut coord = CoordinatorPorts::create(&ns, 2).unwrap();
    let mut a0 = AgentPorts::open(&ns, 0, 2).unwrap();
    let mut a1 = AgentPorts::open(&ns, 1, 2).unwrap();
    a0.open_plan_reader(1).unwrap();
    a1.open_plan_reader(0).unwrap();
    coord.wait_for_agents(T).unwrap();
    for step in 0..10 {
        coord
            .publish_state(step, 3, Command::Plan, &test_agents(step, 2))
            .unwrap();
        coord.wake_all().unwrap();
        let s1 = a1.wait_state(T).unwrap().unwrap();
        a1.publish_plan(&echo_plan(&s1, 1)).unwrap();
        a1.wake_agents(&[0]).unwrap();
        a1.wake_coordinator().unwrap();
        let s0 = a0.wait_state(T).unwrap().unwrap();
        let p1 = loop {
            match a0.latest_plan(1).unwrap() {
                Some(p) if p.step == step => break p,
                _ => {
                    a0.wait_woken(T).unwrap();
                }
            }
        };
        assert_eq!(p1, ours(echo_plan(&s1, 1)));
        a0.publish_plan(&echo_plan(&s0, 0)).unwrap();
        a0.wake_coordinator().unwrap();
        let mut plans = Vec::new();
        while plans.len() < 2 {
            coord.drain_plans(&mut plans).unwrap();
            if plans.len() < 2 {
                coord.wait_woken(T).unwrap();
            }
        }
        assert_eq!(plans.len(), 2);
    }
    // errors are specific
    assert_eq!(
        a0.open_plan_reader(0),
        Err(OpenReaderError::InvalidAgent { agent: 0 })
    );
    assert_eq!(
        a0.latest_plan(5).unwrap_err(),
        ReceiveError::NoReader { agent: 5 }
    );
    assert!(a0.close_plan_reader(1));
    assert!(!a0.close_plan_reader(1));
    assert!(matches!(
        AgentPorts::open(&ns, 2, 2),
        Err(OpenError::InvalidAgent { agent: 2, n: 2 })
    ));
    assert!(matches!(
        CoordinatorPorts::create(&ns, 2),
        Err(CreateError::AlreadyExists { .. })
    ));
    // The refused coordinator left the live run's wake board alone (a
    // restarted agent must still find it).
    assert!(swarm_ipc::WakeBoard::open(&ns, 2).is_ok());
    assert!(matches!(
        CoordinatorPorts::create(&ns, 0),
        Err(CreateError::InvalidAgentCount { n: 0 })
    ));
    assert!(matches!(
        ns.remove_files(),
        Err(RemoveError::NodesAlive { .. })
    ));
    drop((a0, a1, coord));
    finish(&ns);
}

#[test]
fn namespaces_side_by_side_do_not_meet() {
    let a = RunNamespace::unique("side-a");
    let b = RunNamespace::unique("side-b");
    let mut ca = CoordinatorPorts::create(&a, 2).unwrap();
    // b has no services yet: an agent of b cannot open a's
    match AgentPorts::open(&b, 0, 2) {
        Err(OpenError::ServiceMissing { service }) => assert_eq!(service, "swarm/state"),
        other => panic!("expected ServiceMissing, got {other:?}"),
    }
    // the same service names can be created in b
    let mut cb = CoordinatorPorts::create(&b, 2).unwrap();
    let mut aa = AgentPorts::open(&a, 0, 2).unwrap();
    let mut ab = AgentPorts::open(&b, 0, 2).unwrap();
    ca.publish_state(7, 1, Command::Plan, &test_agents(7, 2))
        .unwrap();
    ca.wake_all().unwrap();
    assert_eq!(aa.wait_state(T).unwrap().unwrap().step, 7);
    assert!(ab.wait_state(Duration::from_millis(150)).unwrap().is_none());
    cb.publish_state(9, 1, Command::Plan, &test_agents(9, 2))
        .unwrap();
    cb.wake_all().unwrap();
    assert_eq!(ab.wait_state(T).unwrap().unwrap().step, 9);
    assert!(aa.wait_state(Duration::from_millis(50)).unwrap().is_none());
    // hellos counted per namespace
    ca.wait_for_agents(Duration::from_millis(100)).unwrap_err();
    assert_eq!(ca.attached_agents(), 1);
    assert_eq!(cb.attached_agents(), 0);
    cb.drain_plans(&mut Vec::new()).unwrap();
    assert_eq!(cb.attached_agents(), 1);
    drop((aa, ab, ca, cb));
    finish(&a);
    finish(&b);
}

#[test]
fn raw_iceoryx2_history_needs_publisher_activity() {
    // Characterises iceoryx2 0.10 (why the coordinator refreshes its state publisher while it waits): a
    // subscriber created after a send receives the history sample only once
    // the publisher sends again or refreshes its connections; samples sent
    // after the subscriber exists need no extra call.
    use iceoryx2::port::update_connections::UpdateConnections;
    use iceoryx2::prelude::*;
    let ns = RunNamespace::unique("raw-history");
    let node = NodeBuilder::new()
        .config(ns.config())
        .create::<ipc::Service>()
        .unwrap();
    let svc = node
        .service_builder(&"swarm/raw".try_into().unwrap())
        .publish_subscribe::<u64>()
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .create()
        .unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    publisher.send_copy(1).unwrap();
    let sub = svc.subscriber_builder().create().unwrap();
    assert!(
        sub.receive().unwrap().is_none(),
        "history not yet delivered"
    );
    publisher.update_connections().unwrap();
    assert_eq!(
        *sub.receive().unwrap().unwrap(),
        1,
        "history after update_connections"
    );
    publisher.send_copy(2).unwrap();
    assert_eq!(
        *sub.receive().unwrap().unwrap(),
        2,
        "new samples arrive without extra calls"
    );
    let late = svc.subscriber_builder().create().unwrap();
    publisher.send_copy(3).unwrap();
    let got: Vec<u64> = std::iter::from_fn(|| late.receive().unwrap().map(|s| *s)).collect();
    assert_eq!(
        got,
        vec![2, 3],
        "history then the new sample, on the next send"
    );
    drop((late, sub, publisher, svc, node));
    finish(&ns);
}

#[test]
fn tmpfs_base_round_trip() {
    let id = RunNamespace::unique("tmpfs").run_id().to_string();
    let ns = RunNamespace::with_base(&id, namespace::FAST_ROOT_BASE).unwrap();
    let mut coord = CoordinatorPorts::create(&ns, 2).unwrap();
    let mut a = AgentPorts::open(&ns, 1, 2).unwrap();
    coord.drain_plans(&mut Vec::new()).unwrap();
    assert!(coord.is_attached(1));
    coord
        .publish_state(3, 2, Command::Plan, &test_agents(3, 2))
        .unwrap();
    coord.wake_all().unwrap();
    let s = a.wait_state(T).unwrap().unwrap();
    a.publish_plan(&echo_plan(&s, 1)).unwrap();
    a.wake_coordinator().unwrap();
    coord.wait_woken(T).unwrap();
    let mut plans = Vec::new();
    coord.drain_plans(&mut plans).unwrap();
    assert_eq!(plans, vec![ours(echo_plan(&s, 1))]);
    assert!(ns.root_path().exists());
    // the same run id under the default base is a different namespace
    assert!(matches!(
        AgentPorts::open(&RunNamespace::new(&id).unwrap(), 0, 2),
        Err(OpenError::ServiceMissing { .. })
    ));
    drop((s, a, coord));
    finish(&ns);
    let _ = RunNamespace::new(&id).unwrap().remove_files();
}
