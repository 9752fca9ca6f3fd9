//! A whole swarm in one process: the coordinator's and n agents' state
//! machines, each on its own thread, over the in-memory transport. The
//! lockstep trajectory must be bit-identical to the single-process
//! simulation (`swarm_sim::Simulation`), as it is over iceoryx2 and Zenoh:
//! the state machines, not the transport, make the run what it is.

use std::time::{Duration, Instant};

use swarm_agent::{Agent, AgentParams};
use swarm_config::{Config, Strategy};
use swarm_coordinator::{Coordinator, Rules};
use swarm_ipc::memory::MemoryBus;
use swarm_sim::Simulation;

fn simulate(cfg: &Config) -> Vec<[f64; 6]> {
    let mut sim = Simulation::new(cfg);
    for _ in 0..cfg.steps() {
        let outcome = sim.plan(&mut |_, _| {}).expect("plan");
        sim.apply(&outcome);
    }
    sim.states().to_vec()
}

fn fly_in_memory(cfg: &Config) -> (Vec<[f64; 6]>, swarm_output::Summary) {
    fly_on(cfg, MemoryBus::new(cfg.agents))
}

fn fly_on(cfg: &Config, bus: MemoryBus) -> (Vec<[f64; 6]>, swarm_output::Summary) {
    let n = cfg.agents;
    let agents: Vec<_> = (0..n)
        .map(|i| {
            let t = bus.agent(i).expect("agent side");
            let cfg = cfg.clone();
            std::thread::spawn(move || {
                let params = AgentParams {
                    agent: i,
                    run_id: "in-memory".into(),
                    ..AgentParams::default()
                };
                let mut a = Agent::new(&cfg, params, t).expect("agent");
                a.start();
                let r = a.run_to_stop();
                a.stop();
                r
            })
        })
        .collect();
    let mut c = Coordinator::new(cfg, Rules::default(), bus.coordinator()).expect("coordinator");
    c.start(Duration::from_secs(10), None).expect("start");
    let outcome = c.run_to_end();
    let states = c.states().to_vec();
    let summary = c.stop(outcome, Instant::now()).expect("run");
    for a in agents {
        a.join()
            .expect("agent thread")
            .expect("agent stopped cleanly");
    }
    (states, summary)
}

#[test]
fn an_in_memory_swarm_is_bit_identical_to_the_simulation() {
    for (n, seed, strategy) in [
        (2, 1, Strategy::Dsmpc),
        (5, 3, Strategy::Dsmpc),
        (6, 2, Strategy::Dclf),
    ] {
        let mut cfg = Config {
            agents: n,
            seed,
            strategy,
            // A tight start: the agents wait for each other's plans.
            init_pitch: 0.5,
            init_half_width: 1.0,
            ..Config::default()
        };
        cfg.duration_s = 1.5;
        cfg.validate().expect("configuration");
        let expected = simulate(&cfg);
        let (got, summary) = fly_in_memory(&cfg);
        let bits =
            |s: &[[f64; 6]]| -> Vec<[u64; 6]> { s.iter().map(|x| x.map(f64::to_bits)).collect() };
        assert_eq!(
            bits(&got),
            bits(&expected),
            "n = {n}, seed {seed}, {strategy:?}"
        );
        let start = swarm_sim::initial_states(&cfg);
        assert_ne!(bits(&got), bits(&start), "nobody moved");
        assert!(summary.faults.is_empty(), "{:?}", summary.faults);
        assert!(summary.rejected_messages.is_empty());
        assert_eq!(summary.steps, cfg.steps());
    }
}

/// Issue 16, item 2: an agent refused a connection to a member's plans
/// (iceoryx2 refused it a reader: another process took every slot) once
/// exited. Now it plans with that member held still, says so in its plan,
/// and the coordinator counts those plans in `degraded_plans`: every agent
/// plans every step, none fails, none collides.
#[test]
fn agents_refused_every_reader_plan_degraded_and_none_fails() {
    let mut cfg = Config {
        agents: 4,
        seed: 3,
        init_pitch: 0.5,
        // Every pair within r_cl from the start (4 of the 8 corners of a
        // cube of side 0.5 m), so that every agent but the first waits for
        // members it cannot read.
        init_half_width: 0.25,
        ..Config::default()
    };
    cfg.duration_s = 1.0;
    cfg.validate().expect("configuration");
    let bus = MemoryBus::new(cfg.agents);
    for j in 0..cfg.agents {
        bus.refuse_readers(j);
    }
    let (got, summary) = fly_on(&cfg, bus);
    assert!(summary.faults.is_empty(), "{:?}", summary.faults);
    assert!(summary.degraded_plans > 0, "no plan was degraded");
    assert_eq!(summary.solves as u64, cfg.steps() * cfg.agents as u64);
    assert_eq!(summary.collisions, 0);
    let start = swarm_sim::initial_states(&cfg);
    assert_ne!(got, start, "nobody moved");
}

/// The agent of `cfg`'s start that the most members wait for, and how many do.
fn root_of(cfg: &Config) -> (usize, usize) {
    let n = cfg.agents;
    let states = swarm_sim::initial_states(cfg);
    let ctl = swarm_control::Controller::new(cfg);
    let ranks = ctl.ranks(&states);
    let (failed, previous) = (vec![false; n], vec![Vec::new(); n]);
    let view = swarm_control::StepView {
        step: 0,
        states: &states,
        ranks: &ranks,
        failed: &failed,
        previous: &previous,
    };
    let mut waiting_for = vec![0usize; n];
    let mut deps = Vec::new();
    for i in 0..n {
        ctl.dependencies_into(&view, i, &mut deps);
        for &j in &deps {
            waiting_for[j] += 1;
        }
    }
    let root = (0..n).max_by_key(|&j| waiting_for[j]).expect("agents");
    (root, waiting_for[root])
}

/// Six agents on the corners of a cube of side 0.5 m (one cluster) on the
/// realtime clock, T = 200 ms (cut-off C = 180 ms, grace g = 4 ms). At
/// step 2 the agent every other one waits for is descheduled for 300 ms,
/// and in every step each other agent runs only 12 ms after it is woken
/// at or past C (woken there with every other waiting agent, as on a busy
/// two-core machine). Returns the deadline misses per agent.
fn stalled_root_misses(bus: MemoryBus) -> (usize, std::collections::BTreeMap<usize, u64>) {
    let mut cfg = Config {
        agents: 6,
        seed: 5,
        clock: swarm_config::Clock::Realtime,
        dt: 0.2,
        init_pitch: 0.5,
        init_half_width: 0.25,
        ..Config::default()
    };
    cfg.duration_s = 1.6;
    cfg.validate().expect("configuration");
    let (root, waiters) = root_of(&cfg);
    assert_eq!(waiters, cfg.agents - 1, "not one cluster");
    bus.stall_at_broadcast(root, 2, Duration::from_millis(300));
    for i in (0..cfg.agents).filter(|&i| i != root) {
        bus.slow_after_cut_off(i, Duration::from_millis(12));
    }
    let (_, summary) = fly_on(&cfg, bus);
    assert_eq!(summary.collisions, 0);
    (root, summary.deadline_misses_by_agent)
}

/// Issue 17: one late agent makes only itself miss, even when the agents
/// waiting for it get a core only well after the cut-off. The verdict words
/// (`swarm_ipc::verdict`, as on the iceoryx2 wake board) hold each waiting
/// agent's plan from the moment it started to wait; with only the stamped
/// waiting markers (as over Zenoh) every waiting agent had to publish its
/// marker within 2 g = 8 ms of C, could not, and missed as well.
#[test]
fn a_stalled_agent_misses_alone_though_its_waiters_run_late_after_the_cut_off() {
    let (root, misses) = stalled_root_misses(MemoryBus::with_verdicts(6));
    assert!(misses.get(&root).is_some_and(|&m| m >= 1), "{misses:?}");
    assert_eq!(
        misses.len(),
        1,
        "agents other than {root} missed: {misses:?}"
    );

    // The scenario is the cascade itself: decided by the markers alone,
    // every agent behind the stalled one misses with it.
    let (root, misses) = stalled_root_misses(MemoryBus::new(6));
    assert_eq!(misses.len(), 6, "root {root}: {misses:?}");
}
