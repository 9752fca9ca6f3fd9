//! The coordinator's state machine over the in-memory transport, without
//! processes: the test plays the agents (`MemoryCoordinator::on_publish`),
//! answering each broadcast with valid plans of its choosing, staying
//! silent, forging, dying or restarting, and checks what the clock's rules
//! make of it (SPEC §5: deadline misses, failures, rejoins, rejected
//! messages).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use swarm_config::{Clock, Config};
use swarm_coordinator::{Coordinator, Rules, StepReport};
use swarm_ipc::memory::{memory_pid, MemoryBus};
use swarm_ipc::{CoordinatorTransport, PlanMsg, SwarmStateMsg, AGENT_FAILED, MAX_HORIZON};
use swarm_model::{step, Mode, ModelParams};

/// What the scripted agent `i` does at step `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Act {
    /// A valid plan whose modes are `m, m+1, m+2, ...`.
    Plan(u8),
    /// Nothing.
    Silent,
    /// First a forged plan in its name (modes `m...`, but predicted states
    /// that are not their rollout), then, while the coordinator collects,
    /// its honest plan `Plan(m)`.
    ForgedThenPlan(u8),
    /// A valid plan `Plan(m)` that says it was made without the plans of
    /// `u` members (`PlanMsg::unread`: no reader for them).
    PlanUnread(u8, u8),
    /// First bytes that are no plan (another process scribbling into the
    /// board: a made-up agent id and pid), then, while the coordinator
    /// collects, its honest plan `Plan(m)`.
    GarbageThenPlan(u8),
    /// A valid plan `Plan(m)` stamped `published_ns = cutoff_ns + d` of
    /// the broadcast (realtime: `d >= 0` is at or after the plan cut-off).
    PlanStamped(u8, i64),
    /// `PlanStamped(m, d)` whose agent also stamped a waiting marker at
    /// `cutoff_ns + r` (`PlanMsg::released_ns`), after which its plan
    /// counts if the marker was before `C + 2g`.
    PlanReleased(u8, i64, i64),
    /// A valid plan `Plan(m)` that does not wake the coordinator (a member
    /// some sink waits for; [`MemoryBus::write_plan_quietly`]).
    PlanQuietly(u8),
}

/// A valid plan of agent `i` for the broadcast `msg`: modes `m, m+1, ...`
/// and their exact rollout (eq. 8) from the measured state.
fn plan_for(msg: &SwarmStateMsg, i: usize, m: u8, pid: u32, model: &ModelParams) -> PlanMsg {
    let h = msg.horizon as usize;
    let mut p = PlanMsg::ZERO;
    p.step = msg.step;
    p.agent = i as u32;
    p.horizon = h as u32;
    p.pid = pid;
    p.state = msg.agents[i].state;
    let mut x = p.state;
    for t in 0..h.min(MAX_HORIZON) {
        let mode = (m - 1 + t as u8) % 13 + 1;
        p.modes[t] = mode;
        x = step(&x, Mode::new(mode).expect("1..=13"), model);
        p.predicted[t] = x;
    }
    p
}

fn mode(m: u8) -> Mode {
    Mode::new(m).expect("a mode index")
}

fn config(n: usize, clock: Clock, steps: u64) -> Config {
    let mut cfg = Config {
        agents: n,
        clock,
        ..Config::default()
    };
    cfg.duration_s = steps as f64 * cfg.dt;
    cfg.validate().expect("test configuration");
    assert_eq!(cfg.steps(), steps);
    cfg
}

/// A run of `cfg` whose agents follow `script(k, i)`; returns every step's
/// report, the broadcasts seen and the summary.
struct Outcome {
    reports: Vec<StepReport>,
    broadcasts: Vec<SwarmStateMsg>,
    summary: swarm_output::Summary,
}

fn fly(
    cfg: &Config,
    rules: Rules,
    script: impl Fn(u64, usize) -> Act + Send + 'static,
    on_step: impl Fn(u64, &MemoryBus, &mut Vec<u32>) + Send + 'static,
) -> Outcome {
    let n = cfg.agents;
    let bus = MemoryBus::new(n);
    let model = swarm_control::model_params(cfg);
    let seen = Arc::new(Mutex::new(Vec::new()));
    let seen_in = seen.clone();
    // Each agent's process id (a test may restart one).
    let mut pids: Vec<u32> = (0..n).map(memory_pid).collect();
    let t = bus.coordinator().on_publish(move |msg, bus| {
        if msg.is_stop() {
            return;
        }
        seen_in.lock().unwrap().push(*msg);
        on_step(msg.step, bus, &mut pids);
        for (i, &pid) in pids.iter().enumerate() {
            match script(msg.step, i) {
                Act::Plan(m) => bus.write_plan(plan_for(msg, i, m, pid, &model)),
                Act::Silent => {}
                Act::PlanQuietly(m) => bus.write_plan_quietly(plan_for(msg, i, m, pid, &model)),
                Act::ForgedThenPlan(m) => {
                    let honest = plan_for(msg, i, m, pid, &model);
                    let mut forged = honest;
                    forged.predicted[0][0] += 1e-9;
                    bus.write_plan(forged);
                    bus.hold_plan(honest);
                }
                Act::PlanStamped(m, d) => {
                    let mut p = plan_for(msg, i, m, pid, &model);
                    p.published_ns = (msg.cutoff_ns as i64 + d) as u64;
                    bus.write_plan(p);
                }
                Act::PlanReleased(m, d, r) => {
                    let mut p = plan_for(msg, i, m, pid, &model);
                    p.published_ns = (msg.cutoff_ns as i64 + d) as u64;
                    p.released_ns = (msg.cutoff_ns as i64 + r) as u64;
                    // The marker first, as an agent publishes it.
                    let mut marker = PlanMsg::ZERO;
                    marker.step = msg.step;
                    marker.agent = i as u32;
                    marker.pid = pid;
                    marker.status = swarm_ipc::PLAN_WAITING;
                    marker.released_ns = p.released_ns;
                    bus.write_plan(marker);
                    bus.hold_plan(p);
                }
                Act::PlanUnread(m, u) => {
                    let mut p = plan_for(msg, i, m, pid, &model);
                    p.unread = u;
                    bus.write_plan(p);
                }
                Act::GarbageThenPlan(m) => {
                    let honest = plan_for(msg, i, m, pid, &model);
                    let mut garbage = honest;
                    garbage.agent = 1_024_823_997;
                    garbage.pid = 0x5eed;
                    garbage.horizon = 77;
                    garbage.predicted[1][2] = f64::from_bits(0x7ff8_dead_beef_0001);
                    bus.write_plan(garbage);
                    bus.hold_plan(honest);
                }
            }
        }
    });
    for i in 0..n {
        bus.say_hello(i, memory_pid(i));
    }
    let mut c = Coordinator::new(cfg, rules, t).expect("coordinator");
    c.start(Duration::from_secs(5), None).expect("start");
    let mut reports = Vec::new();
    while !c.is_done() {
        reports.push(c.step().expect("step"));
    }
    let summary = c.stop(Ok(()), Instant::now()).expect("stop");
    let broadcasts = seen.lock().unwrap().clone();
    Outcome {
        reports,
        broadcasts,
        summary,
    }
}

fn realtime_rules() -> Rules {
    Rules {
        max_misses: 3,
        ..Rules::default()
    }
}

/// Agent 1 silent at the steps in `silent`, everyone else planning `2, 3, 4`.
fn realtime_with_silent_agent_1(silent: &'static [u64], steps: u64) -> Outcome {
    let cfg = config(3, Clock::Realtime, steps);
    fly(
        &cfg,
        realtime_rules(),
        move |k, i| {
            if i == 1 && silent.contains(&k) {
                Act::Silent
            } else {
                Act::Plan(2)
            }
        },
        |_, _, _| {},
    )
}

#[test]
fn a_missed_deadline_applies_the_previous_plans_next_mode() {
    let o = realtime_with_silent_agent_1(&[5], 10);
    // Every plan is `2, 3, 4`: the one of step 4, shifted, gives mode 3.
    assert_eq!(o.reports[4].applied[1], mode(2));
    assert_eq!(o.reports[5].missed, vec![1]);
    assert_eq!(o.reports[5].applied[1], mode(3));
    assert_eq!(o.reports[5].applied[0], mode(2));
    assert_eq!(o.reports[6].applied[1], mode(2), "back on its own plan");
    assert_eq!(o.summary.deadline_misses, 1);
    assert!(o.summary.faults.is_empty(), "{:?}", o.summary.faults);
    // The broadcast after the miss carries the shifted plan, agent active.
    let b6 = &o.broadcasts[6].agents[1];
    assert_eq!(&b6.last_modes[..3], &[3, 4, 1]);
    assert_ne!(b6.status, AGENT_FAILED);
}

/// Issue 17: a plan stamped at or after its step's cut-off is a miss (the
/// agents waiting for it planned with its previous plan shifted, so that
/// is what the coordinator applies), one stamped just before it counts.
#[test]
fn a_plan_stamped_after_the_cut_off_is_a_miss() {
    let cfg = config(3, Clock::Realtime, 10);
    // A marker stamped before C + 2g releases (g = GRACE_FRACTION T).
    let period = std::time::Duration::from_secs_f64(cfg.dt);
    let two_g =
        2 * swarm_ipc::cutoff::fraction_ns(period, swarm_ipc::cutoff::GRACE_FRACTION) as i64;
    let o = fly(
        &cfg,
        realtime_rules(),
        move |k, i| match (k, i) {
            (5, 1) => Act::PlanStamped(7, 0),
            (6, 1) => Act::PlanStamped(7, -1),
            (7, 2) => Act::PlanStamped(7, 1_000_000),
            (8, 0) => Act::PlanReleased(7, 3_000_000, two_g - 1),
            (9, 0) => Act::PlanReleased(7, 3_000_000, two_g),
            _ => Act::Plan(2),
        },
        |_, _, _| {},
    );
    // The realtime broadcasts carry a cut-off from step 1 on (step 0 is
    // waited for like a lockstep one), increasing by one period.
    assert_eq!(o.broadcasts[0].cutoff_ns, 0);
    let dt_ns = (cfg.dt * 1e9) as u64;
    for k in 1..10 {
        assert_ne!(o.broadcasts[k].cutoff_ns, 0, "step {k}");
    }
    let gap = o.broadcasts[3].cutoff_ns - o.broadcasts[2].cutoff_ns;
    assert!(gap.abs_diff(dt_ns) < dt_ns / 100, "{gap} ns apart");
    // Late at 5: the plan of step 4 (`2, 3, 4`) shifted, not the late `7, ...`.
    assert_eq!(o.reports[5].missed, vec![1]);
    assert_eq!(o.reports[5].applied[1], mode(3));
    // Just in time at 6: applied.
    assert!(o.reports[6].missed.is_empty(), "{:?}", o.reports[6]);
    assert_eq!(o.reports[6].applied[1], mode(7));
    assert_eq!(o.reports[7].missed, vec![2]);
    // Released by its marker in time: late, but it counts (the members
    // waiting for it kept waiting); a marker at C + 2g is too late.
    assert!(o.reports[8].missed.is_empty(), "{:?}", o.reports[8]);
    assert_eq!(o.reports[8].applied[0], mode(7));
    assert_eq!(o.reports[9].missed, vec![0]);
    assert_eq!(o.summary.deadline_misses, 3);
    let by_agent: Vec<(usize, u64)> = o.summary.deadline_misses_by_agent.into_iter().collect();
    assert_eq!(by_agent, vec![(0, 1), (1, 1), (2, 1)]);
    assert!(o.summary.faults.is_empty(), "{:?}", o.summary.faults);
}

/// A plan that came in time is never a miss because the coordinator was
/// late to look: here it is descheduled past the step's deadline, and then
/// woken by another agent's wake-up, which names only that agent. Before,
/// it closed the step without draining the quiet agent's plan (drained in
/// the next step, it was a miss, and the coordinator applied the shifted
/// previous plan where the agents waiting for it had planned with its
/// plan); now it drains every plan once more before it closes the step.
#[test]
fn an_on_time_plan_counts_though_the_coordinator_looks_after_the_deadline() {
    let cfg = config(3, Clock::Realtime, 8);
    let period = Duration::from_secs_f64(cfg.dt);
    let bus_hook = move |k: u64, bus: &MemoryBus, _: &mut Vec<u32>| {
        if k == 5 {
            bus.stall_coordinator(5, period * 2);
        }
    };
    let o = fly(
        &cfg,
        realtime_rules(),
        |k, i| match (k, i) {
            (5, 0) => Act::PlanQuietly(7),
            _ => Act::Plan(2),
        },
        bus_hook,
    );
    assert!(o.reports[5].missed.is_empty(), "{:?}", o.reports[5]);
    assert_eq!(o.reports[5].applied[0], mode(7));
    assert_eq!(o.summary.deadline_misses, 0, "{:?}", o.summary);
}

#[test]
fn lockstep_broadcasts_carry_no_cut_off_and_stamps_do_not_matter() {
    let cfg = config(3, Clock::Lockstep, 6);
    let o = fly(
        &cfg,
        Rules::default(),
        |_, _| Act::PlanStamped(2, 5),
        |_, _, _| {},
    );
    assert!(o.broadcasts.iter().all(|b| b.cutoff_ns == 0));
    assert!(o.reports.iter().all(|r| r.missed.is_empty()));
    assert!(o.summary.deadline_misses_by_agent.is_empty());
}

#[test]
fn three_consecutive_misses_declare_an_agent_failed_and_it_holds_still() {
    let o = realtime_with_silent_agent_1(&[5, 6, 7, 8, 9], 10);
    assert_eq!(o.reports[5].applied[1], mode(3));
    assert_eq!(o.reports[6].applied[1], mode(4));
    assert!(!o.reports[6].failed[1], "failed after two misses");
    assert!(o.reports[7].failed[1], "not failed after three misses");
    assert_eq!(o.reports[7].applied[1], Mode::HOLD);
    for k in 8..10 {
        assert_eq!(
            o.reports[k].applied[1],
            Mode::HOLD,
            "failed agent moved at {k}"
        );
        assert_eq!(o.broadcasts[k].agents[1].status, AGENT_FAILED);
        // A failed agent is not missing: no more misses counted.
        assert!(o.reports[k].missed.is_empty());
    }
    assert_eq!(o.summary.deadline_misses, 3);
    let f: Vec<_> = o.summary.faults.iter().filter(|f| f.agent == 1).collect();
    assert_eq!(f.len(), 1, "{:?}", o.summary.faults);
    assert_eq!(
        (f[0].step, f[0].cause.as_str()),
        (7, "3 consecutive deadline misses")
    );
    assert!(o.summary.faults.iter().all(|f| f.agent == 1));
}

#[test]
fn a_failed_agent_that_plans_again_rejoins() {
    let o = realtime_with_silent_agent_1(&[5, 6, 7, 8, 9], 14);
    assert!(o.reports[9].failed[1]);
    assert!(!o.reports[10].failed[1], "did not rejoin at step 10");
    assert_eq!(
        o.reports[10].applied[1],
        mode(2),
        "its plan is applied again"
    );
    assert_ne!(o.broadcasts[11].agents[1].status, AGENT_FAILED);
    let causes: Vec<(u64, &str)> = o
        .summary
        .faults
        .iter()
        .filter(|f| f.agent == 1)
        .map(|f| (f.step, f.cause.as_str()))
        .collect();
    assert_eq!(
        causes,
        vec![
            (7, "3 consecutive deadline misses"),
            (10, "rejoined: planning again")
        ]
    );
    assert_eq!(o.summary.deadline_misses, 3);
}

#[test]
fn a_forged_plan_is_rejected_and_changes_nothing() {
    let cfg = config(4, Clock::Lockstep, 8);
    let honest = fly(
        &cfg,
        Rules::default(),
        |_, i| Act::Plan(2 + i as u8),
        |_, _, _| {},
    );
    let forged = fly(
        &cfg,
        Rules::default(),
        |k, i| {
            if i == 2 && (k == 3 || k == 5) {
                Act::ForgedThenPlan(4)
            } else {
                Act::Plan(2 + i as u8)
            }
        },
        |_, _, _| {},
    );
    assert_eq!(
        forged.summary.rejected_messages.get("agent2"),
        Some(&2),
        "{:?}",
        forged.summary.rejected_messages
    );
    assert_eq!(forged.summary.rejected_messages.len(), 1);
    assert!(honest.summary.rejected_messages.is_empty());
    // The honest plan that came after the forged one is what was applied,
    // and nothing else changed: same modes, same faults (none).
    let applied = |o: &Outcome| {
        o.reports
            .iter()
            .map(|r| r.applied.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(applied(&honest), applied(&forged));
    assert!(forged.summary.faults.is_empty());
    assert_eq!(forged.summary.mu_p.to_bits(), honest.summary.mu_p.to_bits());
}

#[test]
fn lockstep_fails_a_silent_agent_after_the_timeout_and_lets_it_rejoin() {
    let cfg = config(3, Clock::Lockstep, 8);
    let rules = Rules {
        agent_timeout: Duration::from_millis(100),
        ..Rules::default()
    };
    let t = Instant::now();
    let o = fly(
        &cfg,
        rules,
        |k, i| {
            if i == 1 && k == 4 {
                Act::Silent
            } else {
                Act::Plan(2)
            }
        },
        |_, _, _| {},
    );
    assert!(o.reports[4].failed[1]);
    assert_eq!(o.reports[4].applied[1], Mode::HOLD);
    assert!(!o.reports[5].failed[1]);
    let causes: Vec<(u64, &str)> = o
        .summary
        .faults
        .iter()
        .map(|f| (f.step, f.cause.as_str()))
        .collect();
    assert_eq!(
        causes,
        vec![(4, "no plan within 0.1 s"), (5, "rejoined: planning again")]
    );
    assert_eq!(o.summary.deadline_misses, 0, "lockstep counts no misses");
    // The only wait was the one timeout (generous bound: a loaded machine).
    assert!(t.elapsed() < Duration::from_secs(4), "{:?}", t.elapsed());
}

#[test]
fn a_dead_agent_is_failed_at_once_without_the_timeout() {
    let cfg = config(3, Clock::Lockstep, 6);
    // A 30 s timeout: the run must not wait for it.
    let rules = Rules {
        agent_timeout: Duration::from_secs(30),
        ..Rules::default()
    };
    let t = Instant::now();
    let o = fly(
        &cfg,
        rules,
        |k, i| {
            if i == 2 && k >= 3 {
                Act::Silent
            } else {
                Act::Plan(2)
            }
        },
        |k, bus, _| {
            if k == 3 {
                bus.kill(2);
            }
        },
    );
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert!(o.reports[3].failed[2]);
    let f: Vec<(u64, &str)> = o
        .summary
        .faults
        .iter()
        .map(|f| (f.step, f.cause.as_str()))
        .collect();
    assert_eq!(f, vec![(3, "process died")]);
    for r in &o.reports[3..] {
        assert_eq!(r.applied[2], Mode::HOLD);
    }
}

#[test]
fn a_new_hello_is_a_restarted_agent() {
    let cfg = config(3, Clock::Lockstep, 6);
    let o = fly(
        &cfg,
        Rules::default(),
        |_, _| Act::Plan(2),
        |k, bus, pids| {
            if k == 2 {
                // A new process for agent 0: its hello, then its plans.
                pids[0] = 4242;
                bus.say_hello(0, 4242);
            }
        },
    );
    let f: Vec<(usize, u64, &str)> = o
        .summary
        .faults
        .iter()
        .map(|f| (f.agent, f.step, f.cause.as_str()))
        .collect();
    assert_eq!(f, vec![(0, 2, "restarted: a new process said hello")]);
}

#[test]
fn a_transport_for_another_swarm_size_is_refused() {
    let cfg = config(3, Clock::Lockstep, 2);
    let bus = MemoryBus::new(4);
    let e = Coordinator::new(&cfg, Rules::default(), bus.coordinator())
        .err()
        .expect("refused");
    assert!(e.to_string().contains("4 agents"), "{e}");
    assert_eq!(bus.coordinator().n(), 4);
}

/// Issue 16, item 3: a lockstep run in which every agent failed (their plan
/// boards were scribbled over for longer than the timeout) once never
/// waited for anyone again: with no active agent a step ended at once, so
/// no plan could make a failed agent rejoin. Failed agents are probed.
#[test]
fn lockstep_probes_failed_agents_so_they_rejoin_even_when_all_failed() {
    let cfg = config(3, Clock::Lockstep, 10);
    let rules = Rules {
        agent_timeout: Duration::from_millis(100),
        ..Rules::default()
    };
    let o = fly(
        &cfg,
        rules,
        |k, _| {
            if (2..4).contains(&k) {
                Act::Silent
            } else {
                Act::Plan(2)
            }
        },
        |_, _, _| {},
    );
    assert!(
        o.reports[3].failed.iter().all(|&f| f),
        "not every agent failed: {:?}",
        o.reports[3].failed
    );
    for r in &o.reports[4..] {
        assert!(
            r.failed.iter().all(|&f| !f),
            "step {}: {:?}",
            r.step,
            r.failed
        );
        assert!(r.applied.iter().all(|&m| m == mode(2)), "step {}", r.step);
    }
    let rejoined: Vec<(usize, u64)> = o
        .summary
        .faults
        .iter()
        .filter(|f| f.cause == "rejoined: planning again")
        .map(|f| (f.agent, f.step))
        .collect();
    assert_eq!(rejoined, vec![(0, 4), (1, 4), (2, 4)]);
}

/// Issue 16, item 3: bytes scribbled into a plan board carry any agent id
/// and pid. They once minted a `rejected_messages` key per id
/// (`agent1024823997`) and their pid counted as a restarted process. Now
/// they are counted under `unknown` and change no agent's identity.
#[test]
fn garbage_in_a_plan_board_mints_no_key_and_is_no_restart() {
    let cfg = config(3, Clock::Lockstep, 6);
    let o = fly(
        &cfg,
        Rules::default(),
        |k, i| {
            if i == 2 && (2..5).contains(&k) {
                Act::GarbageThenPlan(2)
            } else {
                Act::Plan(2)
            }
        },
        |_, _, _| {},
    );
    let keys: Vec<(&str, u64)> = o
        .summary
        .rejected_messages
        .iter()
        .map(|(k, v)| (k.as_str(), *v))
        .collect();
    assert_eq!(keys, vec![("unknown", 3)]);
    assert!(o.summary.faults.is_empty(), "{:?}", o.summary.faults);
    assert!(o.reports.iter().all(|r| r.applied[2] == mode(2)));
}

/// Issue 16, item 2: a plan made without the plans of members the agent
/// could not read (an observer took every reader slot) counts in
/// `degraded_plans`; it is applied like any other and is no fault.
#[test]
fn degraded_plans_are_counted_and_applied() {
    let cfg = config(3, Clock::Lockstep, 6);
    let o = fly(
        &cfg,
        Rules::default(),
        |k, i| {
            if i == 1 && k >= 2 {
                Act::PlanUnread(3, 2)
            } else {
                Act::Plan(2)
            }
        },
        |_, _, _| {},
    );
    assert_eq!(o.summary.degraded_plans, 4);
    assert!(o.summary.faults.is_empty(), "{:?}", o.summary.faults);
    assert_eq!(o.reports[3].applied[1], mode(3));
}

/// A restarted agent whose hello is drained at one step and whose first
/// plan (with its new pid) comes at the next is one restart, not two.
#[test]
fn a_hello_then_a_plan_from_the_new_process_is_one_restart() {
    let cfg = config(3, Clock::Lockstep, 6);
    let rules = Rules {
        agent_timeout: Duration::from_millis(100),
        ..Rules::default()
    };
    let o = fly(
        &cfg,
        rules,
        |k, i| {
            if i == 0 && k == 2 {
                Act::Silent
            } else {
                Act::Plan(2)
            }
        },
        |k, bus, pids| {
            if k == 2 {
                pids[0] = 4242;
                bus.say_hello(0, 4242);
            }
        },
    );
    let restarts: Vec<u64> = o
        .summary
        .faults
        .iter()
        .filter(|f| f.agent == 0 && f.cause.starts_with("restarted"))
        .map(|f| f.step)
        .collect();
    assert_eq!(restarts, vec![2], "{:?}", o.summary.faults);
}
