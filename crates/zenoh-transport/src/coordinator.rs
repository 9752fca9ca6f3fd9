//! The coordinator's side over Zenoh.
//!
//! A subscriber on `swarm/<run>/plan/*` takes every authenticated plan on
//! Zenoh's receiving thread, keeps each agent's newest one until the
//! coordinator drains it, and wakes the coordinator — once the step's
//! expected number of plans is in ([`CoordinatorTransport::expect_plans`]),
//! or for anything unexpected (a hello, a plan of another step): a plan's
//! arrival is the wake-up. A liveliness subscriber on
//! `swarm/<run>/alive/agent/*` knows which agents' sessions are alive: an
//! agent whose token went away (its process died, its host or link went
//! down) is dead, and the coordinator is woken to find out at once.

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use swarm_ipc::{
    AgentStateMsg, Command, CoordinatorTransport, DeathProbe, HelloError, NotifyError, PlanMsg,
    PublishError, ReceiveError, WaitError, Wake, WokenSet, MAX_AGENTS,
};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::query::Queryable;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::error::declare_err;
use crate::latest::Latest;
use crate::shared::{Pending, Shared};
use crate::{wire, Keys, RunKey, Settings, ZenohError};

#[derive(Debug)]
struct Board {
    n: usize,
    /// Per agent: its newest plan not yet drained.
    plans: Vec<Option<PlanMsg>>,
    woken: WokenSet,
    pending: bool,
    seen_pid: Vec<u32>,
    hellos: Vec<u32>,
    /// Liveliness: token present now, and ever.
    alive: Vec<bool>,
    ever: Vec<bool>,
    deaths_noticed: bool,
    expect_step: u64,
    expect: usize,
    arrived: usize,
    /// Labels of dropped messages, for `rejected_messages`.
    rejected: Vec<String>,
}

impl Pending for Board {
    fn pending(&mut self) -> &mut bool {
        &mut self.pending
    }
}

impl Shared<Board> {
    fn on_plan(&self, i: usize, p: PlanMsg) {
        let mut b = self.lock();
        if p.pid != b.seen_pid[i] {
            b.seen_pid[i] = p.pid;
            b.hellos[i] = b.hellos[i].saturating_add(1);
        }
        b.woken.insert(i);
        if p.is_hello() {
            return self.wake(b);
        }
        if p.is_waiting_marker() {
            // No plan (realtime: the agent's plan of that step follows).
            return;
        }
        b.plans[i] = Some(p);
        let due = if p.step == b.expect_step {
            b.arrived += 1;
            b.arrived >= b.expect
        } else {
            true
        };
        if due {
            self.wake(b);
        }
    }

    fn on_token(&self, i: usize, kind: SampleKind) {
        let mut b = self.lock();
        match kind {
            SampleKind::Put => {
                b.alive[i] = true;
                b.ever[i] = true;
            }
            SampleKind::Delete => {
                b.alive[i] = false;
                if b.ever[i] {
                    b.deaths_noticed = true;
                    tracing::debug!(agent = i, "liveliness token of the agent went away");
                    self.wake(b);
                }
            }
        }
    }

    fn reject(&self, label: String) {
        let mut b = self.lock();
        // Bounded: a flood of forgeries must not grow the memory.
        if b.rejected.len() < 100_000 {
            b.rejected.push(label);
        }
    }

    fn dead(&self) -> Vec<usize> {
        let b = self.lock();
        (0..b.n).filter(|&i| b.ever[i] && !b.alive[i]).collect()
    }
}

/// The coordinator's side of a run over Zenoh.
pub struct ZenohCoordinator {
    n: usize,
    keys: Keys,
    key: RunKey,
    shared: Arc<Shared<Board>>,
    /// The broadcast's publisher; its queryable answers with the newest.
    state: Latest,
    /// The obstacles every broadcast carries.
    obstacles: Vec<swarm_ipc::ObstacleMsg>,
    /// The plan cut-off every broadcast carries (0: none).
    cutoff_ns: u64,
    // Declarations live as long as the transport (dropped before the session).
    _token: LivelinessToken,
    _claim: LivelinessToken,
    _plans: Subscriber<()>,
    _alive: Subscriber<()>,
    _state_query: Queryable<()>,
    session: Session,
}

impl core::fmt::Debug for ZenohCoordinator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ZenohCoordinator")
            .field("n", &self.n)
            .field("keys", &self.keys)
            .finish_non_exhaustive()
    }
}

/// The key expressions of the liveliness tokens matching `key` alive on
/// the network (a liveliness query, answered by every session that holds
/// one).
pub(crate) fn tokens_alive(session: &Session, key: &str) -> Result<Vec<String>, ZenohError> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(Duration::from_millis(800))
        .wait()
        .map_err(declare_err("a liveliness query", key))?;
    let mut found = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(sample) = r.result() {
            found.push(sample.key_expr().as_str().to_string());
        }
    }
    Ok(found)
}

/// Refuses to go on if another coordinator of the run is alive or starting.
///
/// The coordinator first declares its claim (a liveliness token named by
/// its session id), then asks for every claim and for the running
/// coordinator's token. Any claim but its own, or a running coordinator,
/// and it refuses. Two coordinators started together therefore cannot
/// both go on: each declared its claim before asking, so the later of the
/// two questions sees the other's claim (both may refuse; neither runs
/// beside the other). Before this, the check was one question without a
/// claim, and a second coordinator asking while the first was still
/// asking (the first's token comes only after its question) went on too.
fn claim_the_run(
    session: &Session,
    keys: &Keys,
    run_id: &str,
) -> Result<LivelinessToken, ZenohError> {
    let mine = keys.coordinator_claim(&session.zid().to_string());
    let claim = session
        .liveliness()
        .declare_token(&mine)
        .wait()
        .map_err(declare_err("a liveliness token", &mine))?;
    let me = keys.coordinator_alive();
    let running = tokens_alive(session, &me)?;
    let others: Vec<String> = tokens_alive(session, &keys.coordinator_claims())?
        .into_iter()
        .filter(|k| *k != mine)
        .collect();
    match (running.first(), others.first()) {
        (None, None) => Ok(claim),
        (Some(key), _) | (None, Some(key)) => Err(ZenohError::CoordinatorAlive {
            run_id: run_id.to_string(),
            key: key.clone(),
        }),
    }
}

impl ZenohCoordinator {
    /// Opens the coordinator's session for a run of `n` agents: refuses if
    /// a coordinator of `run_id` is alive on the network, then subscribes
    /// to every plan and agent token, answers queries for the newest
    /// broadcast, and declares its own liveliness token.
    pub fn open(run_id: &str, n: usize, s: &Settings) -> Result<Self, ZenohError> {
        if n == 0 || n > MAX_AGENTS {
            return Err(ZenohError::InvalidAgent { agent: n, n });
        }
        let keys = Keys::new(run_id)?;
        s.check()?;
        let session = zenoh::open(s.zenoh_config()?)
            .wait()
            .map_err(|e| ZenohError::Open(e.to_string()))?;
        let claim = claim_the_run(&session, &keys, run_id)?;
        let me = keys.coordinator_alive();
        let shared = Arc::new(Shared::new(Board {
            n,
            plans: vec![None; n],
            woken: WokenSet::new(n),
            pending: false,
            seen_pid: vec![0; n],
            hellos: vec![0; n],
            alive: vec![false; n],
            ever: vec![false; n],
            deaths_noticed: false,
            expect_step: u64::MAX,
            expect: usize::MAX,
            arrived: 0,
            rejected: Vec::new(),
        }));
        let plans_key = keys.plans();
        let plans = {
            let (shared, keys, key) = (shared.clone(), keys.clone(), s.key.clone());
            session
                .declare_subscriber(&plans_key)
                .callback(move |sample: Sample| {
                    let k = sample.key_expr().as_str();
                    let Some(i) = keys.agent_of(k, n) else {
                        return;
                    };
                    let payload = sample.payload().to_bytes();
                    let tag = sample.attachment().map(|a| a.to_bytes());
                    if !key.verify(k, &payload, tag.as_deref()) {
                        shared.reject(format!("agent{i} (unauthenticated)"));
                        return;
                    }
                    match wire::plan_from_bytes(&payload) {
                        Some(p) => shared.on_plan(i, p),
                        None => shared.reject(format!("agent{i} (not a plan)")),
                    }
                })
                .wait()
                .map_err(declare_err("a subscriber", &plans_key))?
        };
        let alive_key = keys.agents_alive();
        let alive = {
            let (shared, keys) = (shared.clone(), keys.clone());
            session
                .liveliness()
                .declare_subscriber(&alive_key)
                .history(true)
                .callback(move |sample: Sample| {
                    if let Some(i) = keys.agent_of(sample.key_expr().as_str(), n) {
                        shared.on_token(i, sample.kind());
                    }
                })
                .wait()
                .map_err(declare_err("a liveliness subscriber", &alive_key))?
        };
        let (state, state_query) = Latest::declare(&session, keys.state())?;
        let token = session
            .liveliness()
            .declare_token(&me)
            .wait()
            .map_err(declare_err("a liveliness token", &me))?;
        swarm_ipc::signal::install_handler();
        Ok(ZenohCoordinator {
            n,
            keys,
            key: s.key.clone(),
            shared,
            state,
            obstacles: Vec::new(),
            cutoff_ns: 0,
            _token: token,
            _claim: claim,
            _plans: plans,
            _alive: alive,
            _state_query: state_query,
            session,
        })
    }

    /// The run's key expressions.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// The session (diagnostics).
    pub fn session(&self) -> &Session {
        &self.session
    }

    fn take(&self, agents: Option<&[usize]>, out: &mut Vec<PlanMsg>) -> usize {
        let before = out.len();
        let mut b = self.shared.lock();
        match agents {
            Some(list) => {
                for &i in list {
                    if let Some(p) = b.plans.get_mut(i).and_then(Option::take) {
                        out.push(p);
                    }
                }
            }
            None => out.extend(b.plans.iter_mut().filter_map(Option::take)),
        }
        out.len() - before
    }
}

impl CoordinatorTransport for ZenohCoordinator {
    fn n(&self) -> usize {
        self.n
    }

    fn publish_state(
        &mut self,
        step: u64,
        horizon: u32,
        command: Command,
        agents: &[AgentStateMsg],
    ) -> Result<(), PublishError> {
        swarm_ipc::check_broadcast_agents(agents)?;
        self.state.put(
            &self.key,
            wire::state_payload(
                step,
                horizon,
                command,
                self.cutoff_ns,
                agents,
                &self.obstacles,
            ),
        )
    }

    fn set_obstacles(&mut self, obstacles: &[swarm_ipc::ObstacleMsg]) {
        self.obstacles.clear();
        self.obstacles
            .extend_from_slice(swarm_ipc::carried_obstacles(obstacles));
    }

    fn set_cutoff(&mut self, cutoff_ns: u64) {
        self.cutoff_ns = cutoff_ns;
    }

    fn wake_all(&mut self) -> Result<usize, NotifyError> {
        // Nothing to wake: the broadcast is every agent's wake-up.
        Ok(self.shared.lock().alive.iter().filter(|a| **a).count())
    }

    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        swarm_ipc::check_wake_targets(agents, self.n)
    }

    fn expect_sinks(&mut self, _step: u64, _sinks: usize) {}

    fn expect_plans(&mut self, step: u64, plans: usize) {
        let mut b = self.shared.lock();
        b.expect_step = step;
        b.expect = plans;
        b.arrived = b.plans.iter().flatten().filter(|p| p.step == step).count();
    }

    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        self.shared.wait_woken(timeout)
    }

    fn drain_plans(&mut self, out: &mut Vec<PlanMsg>) -> Result<usize, ReceiveError> {
        {
            let mut b = self.shared.lock();
            b.woken.clear();
        }
        Ok(self.take(None, out))
    }

    fn take_woken(&mut self, out: &mut Vec<usize>) {
        self.shared.lock().woken.take_into(out);
    }

    fn drain_plans_of(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError> {
        Ok(self.take(Some(agents), out))
    }

    fn attached_agents(&self) -> usize {
        self.shared.lock().hellos.iter().filter(|&&h| h > 0).count()
    }

    fn hello_count(&self, agent: usize) -> u32 {
        self.shared.lock().hellos.get(agent).copied().unwrap_or(0)
    }

    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.attached_agents() == self.n {
                // Plans that came with the hellos stay for the first drain.
                self.shared.lock().woken.clear();
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                let b = self.shared.lock();
                return Err(HelloError::Timeout {
                    attached: b.hellos.iter().filter(|&&h| h > 0).count(),
                    expected: self.n,
                    missing: (0..self.n).filter(|&i| b.hellos[i] == 0).take(8).collect(),
                });
            }
            self.wait_woken(deadline - now).map_err(HelloError::Wait)?;
        }
    }

    fn dead_agents(&mut self) -> Vec<usize> {
        self.shared.dead()
    }

    fn death_probe(&self) -> DeathProbe {
        let shared = self.shared.clone();
        Box::new(move || shared.dead())
    }

    fn deaths_noticed(&mut self) -> bool {
        std::mem::take(&mut self.shared.lock().deaths_noticed)
    }

    fn take_rejected(&mut self, out: &mut Vec<String>) {
        out.append(&mut self.shared.lock().rejected);
    }

    fn spin_cores(&self) -> usize {
        // A member's plan takes a network hop: never worth a spin.
        0
    }
}
