//! Finding dead agent processes beside the realtime clock.
//!
//! Whether an agent's process died is asked of the transport
//! ([`swarm_ipc::CoordinatorTransport::death_probe`]). Over iceoryx2 that
//! is its node ([`swarm_ipc::RunNamespace::agents_without_live_node`]: a dead
//! node, or none at all when it exited cleanly), and that walks every node of the run:
//! ~14 ms for 100 agents on an idle 2-core machine (`cargo run --release
//! -p swarm-ipc --example port-costs -- 100`), more under load. Done at
//! every realtime deadline with a late plan, as it was, one late plan
//! stalled the clock for more than a period and the whole swarm missed the
//! next deadline (the clock re-anchored ~17 ms behind, again and again).
//! In realtime a late agent is failed by the missed-deadline rule
//! (`--max-misses`), whatever the reason; only then is a scan asked for,
//! on a helper thread, and when its answer comes the dead ones get a
//! `process died` fault too. Lockstep waits anyway and scans in line.

use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use swarm_ipc::DeathProbe;

/// Least time between two scans: a scan costs a core for milliseconds (an
/// overloaded swarm fails agents every step), and a dead agent is failed
/// by the missed-deadline rule anyway; the scan only says why.
pub const MIN_SCAN_INTERVAL: Duration = Duration::from_millis(1000);

/// A helper thread that lists the run's dead agents on request.
#[derive(Debug)]
pub struct DeathWatch {
    request: Option<Sender<()>>,
    answer: Receiver<Vec<usize>>,
    busy: bool,
    last: Option<Instant>,
}

impl DeathWatch {
    /// Starts the helper thread, which answers each request with `probe`.
    pub fn start(mut probe: DeathProbe) -> std::io::Result<DeathWatch> {
        let (request, requests) = mpsc::channel::<()>();
        let (answers, answer) = mpsc::channel();
        std::thread::Builder::new()
            .name("death-watch".into())
            .spawn(move || {
                // Under `--agent-scheduling fifo` the thread was born real-time
                // (from the coordinator): the slow node scan is never urgent,
                // so it goes back to the default policy (always permitted).
                if let Err(e) = swarm_sched::leave_realtime() {
                    tracing::debug!("death watch keeps its policy: {e}");
                }
                // Ends when the watch (its request sender) is dropped.
                while requests.recv().is_ok() {
                    if answers.send(probe()).is_err() {
                        break;
                    }
                }
            })?;
        Ok(DeathWatch {
            request: Some(request),
            answer,
            busy: false,
            last: None,
        })
    }

    /// Asks for a scan, unless one is under way or the last one started
    /// less than [`MIN_SCAN_INTERVAL`] ago. Never blocks.
    pub fn request(&mut self) {
        if self.busy || self.last.is_some_and(|t| t.elapsed() < MIN_SCAN_INTERVAL) {
            return;
        }
        if let Some(tx) = &self.request {
            if tx.send(()).is_ok() {
                self.busy = true;
                self.last = Some(Instant::now());
            }
        }
    }

    /// The dead agents found by the last scan requested, once it is done
    /// (`None` meanwhile, or when nothing was requested). Never blocks.
    pub fn poll(&mut self) -> Option<Vec<usize>> {
        match self.answer.try_recv() {
            Ok(dead) => {
                self.busy = false;
                Some(dead)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.busy = false;
                None
            }
        }
    }
}

impl Drop for DeathWatch {
    fn drop(&mut self) {
        // Closing the request channel ends the thread after its current scan.
        self.request = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_ipc::{AgentPorts, CoordinatorPorts, CoordinatorTransport, RunNamespace};

    fn wait_answer(w: &mut DeathWatch) -> Vec<usize> {
        let until = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(d) = w.poll() {
                return d;
            }
            assert!(Instant::now() < until, "no answer from the death watch");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn answers_requests_and_limits_their_rate() {
        let ns = RunNamespace::unique("death-watch");
        let coord = CoordinatorPorts::create(&ns, 2).expect("create");
        let agent0 = AgentPorts::open(&ns, 0, 2).expect("open");
        let agent = AgentPorts::open(&ns, 1, 2).expect("open");
        let mut w = DeathWatch::start(coord.death_probe()).expect("thread");
        assert_eq!(w.poll(), None, "an answer without a request");
        w.request();
        assert_eq!(
            wait_answer(&mut w),
            Vec::<usize>::new(),
            "a live agent is not dead"
        );
        // A second request right away is dropped (rate limit), so no answer comes.
        w.request();
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(w.poll(), None);
        // An agent that left cleanly (its node dropped, as on SIGTERM) is
        // dead too, not only one whose node was left behind.
        drop(agent);
        std::thread::sleep(MIN_SCAN_INTERVAL);
        w.request();
        assert_eq!(wait_answer(&mut w), vec![1]);
        drop(agent0);
        drop(coord);
        drop(w);
        let _ = ns.remove_files();
    }
}
