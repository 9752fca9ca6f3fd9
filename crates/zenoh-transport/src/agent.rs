//! An agent's side over Zenoh.
//!
//! Zenoh's receiving thread takes every authenticated broadcast and every
//! plan of the members the agent subscribed to, keeps the newest of each,
//! and wakes the agent's thread: the arrival is the wake-up (there is no
//! wake board across hosts, so the `wake_*` calls of the state machine do
//! nothing here). A new subscription to agent j's plans is followed by a
//! query of j's newest plan (j answers from its queryable), so a plan
//! published while the subscription was still on its way through the
//! network is not missed; a wait that times out queries again.
//!
//! The coordinator's liveliness token tells whether it is alive: when its
//! session goes (its process was killed, its host or the link went down)
//! the token goes, and the agent stops within one wait slice.

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use swarm_ipc::{
    AgentTransport, NotifyError, OpenReaderError, PlanMsg, PublishError, ReceiveError,
    SwarmStateMsg, WaitError, Wake, COMMAND_STOP, MAX_AGENTS,
};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::query::Queryable;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::error::declare_err;
use crate::latest::Latest;
use crate::shared::{time_left, Pending, Shared};
use crate::{wire, Keys, RunKey, Settings, ZenohError, WAIT_SLICE};

/// How often an agent repeats its hello until the first broadcast comes
/// (a hello is a plain publication: one sent before the coordinator's
/// subscription reached this session would be lost).
const HELLO_REPEAT: Duration = Duration::from_millis(500);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Presence {
    Unknown,
    Alive,
    Gone,
}

#[derive(Debug)]
struct Board {
    /// The newest broadcast not yet taken, and the newest step seen.
    state: Option<Box<SwarmStateMsg>>,
    newest_step: Option<u64>,
    plans: Vec<Option<PlanMsg>>,
    pending: bool,
    coordinator: Presence,
    dropped: u64,
}

impl Pending for Board {
    fn pending(&mut self) -> &mut bool {
        &mut self.pending
    }
}

impl Shared<Board> {
    fn on_state(&self, m: Box<SwarmStateMsg>) {
        let mut b = self.lock();
        // Only a newer step (or the stop) replaces what is held: an older
        // one is a late or replayed broadcast.
        if m.command != COMMAND_STOP && b.newest_step.is_some_and(|s| m.step <= s) {
            return;
        }
        b.newest_step = Some(m.step);
        b.state = Some(m);
        self.wake(b);
    }

    fn on_plan(&self, j: usize, p: PlanMsg, from_query: bool) {
        let mut b = self.lock();
        let Some(slot) = b.plans.get_mut(j) else {
            return;
        };
        // A query's answer may be older than what the subscription brought:
        // it replaces only an older plan (or none, or a hello). The
        // subscription's samples come in the publisher's order and always
        // replace (a restarted member's hello included).
        if from_query && !answer_is_newer(slot.as_ref(), &p) {
            return;
        }
        *slot = Some(p);
        self.wake(b);
    }
}

/// Whether a query's answer `p` is newer than the plan held (if any).
/// (Before this rule, any held plan dropped every answer: a plan the
/// subscription missed was never recovered by the re-query of a timed-out
/// wait, and the waiting agent stalled until the coordinator failed it.)
fn answer_is_newer(held: Option<&PlanMsg>, p: &PlanMsg) -> bool {
    match held {
        None => true,
        Some(_) if p.is_hello() => false,
        Some(h) => h.is_hello() || p.step > h.step,
    }
}

/// One agent's side of a run over Zenoh.
pub struct ZenohAgent {
    agent: usize,
    n: usize,
    keys: Keys,
    key: RunKey,
    pid: u32,
    shared: Arc<Shared<Board>>,
    got_state: bool,
    last_hello: Instant,
    // Declarations live as long as the transport (dropped before the session).
    subs: Vec<Option<Subscriber<()>>>,
    /// The own plan's publisher; its queryable answers with the newest.
    plan: Latest,
    _token: LivelinessToken,
    _plan_query: Queryable<()>,
    _state: Subscriber<()>,
    _coordinator: Subscriber<()>,
    session: Session,
}

impl core::fmt::Debug for ZenohAgent {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ZenohAgent")
            .field("agent", &self.agent)
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

/// Decodes an authenticated plan sample of agent `j`.
fn plan_of(sample: &Sample, key: &RunKey) -> Option<PlanMsg> {
    let k = sample.key_expr().as_str();
    let payload = sample.payload().to_bytes();
    let tag = sample.attachment().map(|a| a.to_bytes());
    if !key.verify(k, &payload, tag.as_deref()) {
        tracing::debug!(key = k, "unauthenticated plan dropped");
        return None;
    }
    wire::plan_from_bytes(&payload)
}

impl ZenohAgent {
    /// Opens agent `agent`'s session of a run of `n` agents, waiting at
    /// most `timeout` for the coordinator (a client retries its connection,
    /// so agents may be started before the coordinator), then subscribes to
    /// the broadcast, declares its plan publisher, queryable and liveliness
    /// token, and says hello.
    pub fn open(
        run_id: &str,
        agent: usize,
        n: usize,
        s: &Settings,
        timeout: Duration,
    ) -> Result<Self, ZenohError> {
        if n == 0 || n > MAX_AGENTS || agent >= n {
            return Err(ZenohError::InvalidAgent { agent, n });
        }
        let keys = Keys::new(run_id)?;
        s.check()?;
        let deadline = Instant::now() + timeout;
        let config = s.zenoh_config()?;
        let session = loop {
            match zenoh::open(config.clone()).wait() {
                Ok(session) => break session,
                Err(e) if Instant::now() >= deadline => {
                    return Err(ZenohError::Open(e.to_string()))
                }
                Err(e) => {
                    tracing::debug!("no session yet ({e}); retrying");
                    if WaitError::termination().is_some() {
                        return Err(ZenohError::Open("terminated by signal".into()));
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        };
        swarm_ipc::signal::install_handler();
        let shared = Arc::new(Shared::new(Board {
            state: None,
            newest_step: None,
            plans: vec![None; n],
            pending: false,
            coordinator: Presence::Unknown,
            dropped: 0,
        }));
        let coord_key = keys.coordinator_alive();
        let coordinator = {
            let shared = shared.clone();
            session
                .liveliness()
                .declare_subscriber(&coord_key)
                .history(true)
                .callback(move |sample: Sample| {
                    let mut b = shared.lock();
                    b.coordinator = match sample.kind() {
                        SampleKind::Put => Presence::Alive,
                        SampleKind::Delete => Presence::Gone,
                    };
                    shared.wake(b);
                })
                .wait()
                .map_err(declare_err("a liveliness subscriber", &coord_key))?
        };
        // Wait for the coordinator.
        {
            let mut b = shared.lock();
            while b.coordinator != Presence::Alive {
                if WaitError::termination().is_some() {
                    return Err(ZenohError::Open("terminated by signal".into()));
                }
                let now = Instant::now();
                if now >= deadline {
                    return Err(ZenohError::NoCoordinator {
                        run_id: run_id.to_string(),
                        key: coord_key,
                        seconds: timeout.as_secs_f64(),
                        endpoints: s.connect.join(" "),
                    });
                }
                b = shared.wait_slice(b, (deadline - now).min(WAIT_SLICE));
            }
        }
        let state_key = keys.state();
        let state = {
            let (shared, key) = (shared.clone(), s.key.clone());
            session
                .declare_subscriber(&state_key)
                .callback(move |sample: Sample| {
                    let k = sample.key_expr().as_str();
                    let payload = sample.payload().to_bytes();
                    let tag = sample.attachment().map(|a| a.to_bytes());
                    if !key.verify(k, &payload, tag.as_deref()) {
                        shared.lock().dropped += 1;
                        tracing::debug!("unauthenticated state broadcast dropped");
                        return;
                    }
                    match wire::state_from_bytes(&payload) {
                        Some(m) => shared.on_state(m),
                        None => {
                            shared.lock().dropped += 1;
                        }
                    }
                })
                .wait()
                .map_err(declare_err("a subscriber", &state_key))?
        };
        let (plan, plan_query) = Latest::declare(&session, keys.plan(agent))?;
        let token_key = keys.agent_alive(agent);
        let token = session
            .liveliness()
            .declare_token(&token_key)
            .wait()
            .map_err(declare_err("a liveliness token", &token_key))?;
        let mut t = ZenohAgent {
            agent,
            n,
            keys,
            key: s.key.clone(),
            pid: std::process::id(),
            shared,
            got_state: false,
            last_hello: Instant::now(),
            subs: (0..n).map(|_| None).collect(),
            plan,
            _token: token,
            _plan_query: plan_query,
            _state: state,
            _coordinator: coordinator,
            session,
        };
        t.say_hello()
            .map_err(|e| ZenohError::Open(format!("cannot send the hello: {e}")))?;
        Ok(t)
    }

    fn say_hello(&mut self) -> Result<(), PublishError> {
        self.last_hello = Instant::now();
        self.publish_plan(&PlanMsg::hello(self.agent as u32))
    }

    /// The run's key expressions.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// Broadcasts and plans dropped so far for failing authentication or
    /// a wrong length.
    pub fn dropped_messages(&self) -> u64 {
        self.shared.lock().dropped
    }

    /// Asks agent `j` (its queryable) for its newest plan; the answer comes
    /// through the same path as a subscribed plan.
    fn query_plan(&self, j: usize) {
        let key = self.keys.plan(j);
        let (shared, rk) = (self.shared.clone(), self.key.clone());
        let r = self
            .session
            .get(&key)
            .callback(move |reply| {
                if let Ok(sample) = reply.result() {
                    if let Some(p) = plan_of(sample, &rk) {
                        shared.on_plan(j, p, true);
                    }
                }
            })
            .wait();
        if let Err(e) = r {
            tracing::debug!(from = j, "cannot query the newest plan: {e}");
        }
    }
}

impl AgentTransport for ZenohAgent {
    type State = Box<SwarmStateMsg>;

    /// Across hosts the coordinator's clock is not this one: the agent
    /// maps its clock by the broadcast's arrival (`swarm_ipc::cutoff`).
    fn shares_clock(&self) -> bool {
        false
    }

    fn agent(&self) -> usize {
        self.agent
    }

    fn n(&self) -> usize {
        self.n
    }

    fn wait_state(&mut self, timeout: Duration) -> Result<Option<Self::State>, WaitError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if let Some(e) = WaitError::termination() {
                return Err(e);
            }
            if !self.got_state && self.last_hello.elapsed() >= HELLO_REPEAT {
                let _ = self.say_hello();
            }
            let mut b = self.shared.lock();
            if let Some(s) = b.state.take() {
                self.got_state = true;
                return Ok(Some(s));
            }
            if b.coordinator == Presence::Gone {
                return Ok(None);
            }
            let left = time_left(deadline);
            if left.is_zero() {
                return Ok(None);
            }
            let slice = left.min(WAIT_SLICE).min(HELLO_REPEAT);
            b.pending = false;
            drop(self.shared.wait_slice(b, slice));
        }
    }

    fn try_state(&mut self) -> Result<Option<Self::State>, ReceiveError> {
        let s = self.shared.lock().state.take();
        if s.is_some() {
            self.got_state = true;
        }
        Ok(s)
    }

    fn open_plan_reader(&mut self, j: usize) -> Result<(), OpenReaderError> {
        if j >= self.n || j == self.agent {
            return Err(OpenReaderError::InvalidAgent { agent: j });
        }
        if self.subs[j].is_some() {
            return Ok(());
        }
        let key = self.keys.plan(j);
        let (shared, rk) = (self.shared.clone(), self.key.clone());
        let sub = self
            .session
            .declare_subscriber(&key)
            .callback(move |sample: Sample| {
                if let Some(p) = plan_of(&sample, &rk) {
                    shared.on_plan(j, p, false);
                }
            })
            .wait()
            .map_err(|e| OpenReaderError::Port {
                service: key.clone(),
                cause: e.to_string(),
            })?;
        self.subs[j] = Some(sub);
        self.query_plan(j);
        Ok(())
    }

    fn close_plan_reader(&mut self, j: usize) -> bool {
        let had = self.subs.get_mut(j).and_then(Option::take).is_some();
        if had {
            self.shared.lock().plans[j] = None;
        }
        had
    }

    fn has_plan_reader(&self, j: usize) -> bool {
        self.subs.get(j).is_some_and(Option::is_some)
    }

    fn latest_plan(&mut self, j: usize) -> Result<Option<PlanMsg>, ReceiveError> {
        if !self.has_plan_reader(j) {
            return Err(ReceiveError::NoReader { agent: j });
        }
        let p = self.shared.lock().plans[j];
        Ok(p.filter(|p| p.pid != 0 && !p.is_hello()))
    }

    fn publish_plan(&mut self, plan: &PlanMsg) -> Result<(), PublishError> {
        let mut p = *plan;
        p.pid = self.pid;
        self.plan.put(&self.key, wire::plan_bytes(&p).to_vec())
    }

    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        // The plan's arrival is the wake-up.
        match agents.iter().find(|&&j| j >= self.n || j == self.agent) {
            Some(&agent) => Err(NotifyError::InvalidAgent { agent }),
            None => Ok(()),
        }
    }

    fn wake_coordinator(&mut self) -> Result<(), NotifyError> {
        Ok(())
    }

    fn wake_coordinator_after(&mut self, _step: u64) -> Result<(), NotifyError> {
        Ok(())
    }

    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        let w = self.shared.wait_woken(timeout)?;
        if matches!(w, Wake::TimedOut) {
            // Nothing came for a whole wait: ask the members for their
            // newest plans (a subscription still on its way may have
            // missed one).
            for j in 0..self.n {
                if self.subs[j].is_some() {
                    self.query_plan(j);
                }
            }
        }
        Ok(w)
    }

    fn coordinator_alive(&mut self) -> bool {
        self.shared.lock().coordinator != Presence::Gone
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared(n: usize) -> Shared<Board> {
        Shared::new(Board {
            state: None,
            newest_step: None,
            plans: vec![None; n],
            pending: false,
            coordinator: Presence::Alive,
            dropped: 0,
        })
    }

    fn plan(step: u64) -> PlanMsg {
        let mut p = PlanMsg::ZERO;
        p.step = step;
        p.agent = 1;
        p.pid = 7;
        p
    }

    fn held(s: &Shared<Board>) -> Option<u64> {
        s.lock().plans[1].map(|p| p.step)
    }

    #[test]
    fn a_query_answer_newer_than_the_held_plan_replaces_it_and_wakes() {
        // The subscription brought step 3; step 4's sample was missed (the
        // subscription was still on its way); the re-query's answer is
        // step 4 and must be taken, or the agent waits for it for ever.
        let s = shared(2);
        s.on_plan(1, plan(3), false);
        s.lock().pending = false;
        s.on_plan(1, plan(4), true);
        assert_eq!(held(&s), Some(4));
        assert!(s.lock().pending, "the answer did not wake the agent");
    }

    #[test]
    fn an_older_or_equal_query_answer_or_a_hello_is_dropped() {
        let s = shared(2);
        s.on_plan(1, plan(5), false);
        s.on_plan(1, plan(4), true);
        assert_eq!(held(&s), Some(5));
        s.on_plan(1, plan(5), true);
        assert_eq!(held(&s), Some(5));
        s.on_plan(1, PlanMsg::hello(1), true);
        assert_eq!(held(&s), Some(5));
        // The subscription always replaces (a restarted member's hello).
        s.on_plan(1, PlanMsg::hello(1), false);
        assert!(s.lock().plans[1].is_some_and(|p| p.is_hello()));
        // After a hello, a query's plan is taken.
        s.on_plan(1, plan(2), true);
        assert_eq!(held(&s), Some(2));
    }

    #[test]
    fn a_query_answer_fills_an_empty_slot() {
        let s = shared(2);
        s.on_plan(1, plan(9), true);
        assert_eq!(held(&s), Some(9));
    }
}
