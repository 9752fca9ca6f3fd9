//! The key expressions of a run (all under `swarm/<run-id>/`).
//!
//! | key expression | what | publisher | subscribers |
//! |---|---|---|---|
//! | `swarm/<run>/state` | state broadcast (`SwarmStateMsg`, first `32 + 96 n` bytes, then `64 m` for m obstacles); also a queryable answering the newest one | coordinator | every agent, observers |
//! | `swarm/<run>/plan/<i>` | agent i's plans and hello (`PlanMsg`, 504 bytes); also a queryable answering its newest plan | agent i | coordinator, agents near i |
//! | `swarm/<run>/alive/coordinator` | liveliness token of the coordinator | coordinator | every agent |
//! | `swarm/<run>/alive/agent/<i>` | liveliness token of agent i | agent i | coordinator |
//! | `swarm/<run>/claim/coordinator/<zid>` | liveliness token of a coordinator's session `<zid>`, declared before it checks for another coordinator | coordinator | coordinators starting |
//!
//! Every `put` and every reply carries its tag ([`crate::key`]) as the
//! attachment.

/// The key expressions of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    root: String,
}

impl Keys {
    /// The keys of run `run_id` (validated as the iceoryx2 namespace is:
    /// `[A-Za-z0-9_-]`, at most 64 bytes, so never a wildcard or a `/`).
    pub fn new(run_id: &str) -> Result<Keys, swarm_ipc::NamespaceError> {
        swarm_ipc::RunNamespace::new(run_id)?;
        Ok(Keys {
            root: format!("swarm/{run_id}"),
        })
    }

    /// `swarm/<run>`.
    pub fn root(&self) -> &str {
        &self.root
    }

    /// The state broadcast.
    pub fn state(&self) -> String {
        format!("{}/state", self.root)
    }

    /// Agent `i`'s plans.
    pub fn plan(&self, i: usize) -> String {
        format!("{}/plan/{i}", self.root)
    }

    /// Every agent's plans.
    pub fn plans(&self) -> String {
        format!("{}/plan/*", self.root)
    }

    /// The coordinator's liveliness token.
    pub fn coordinator_alive(&self) -> String {
        format!("{}/alive/coordinator", self.root)
    }

    /// The claim of the coordinator whose session id is `zid` (a
    /// liveliness token declared before the coordinator looks for another
    /// one, so that of two started together at least one sees the other).
    pub fn coordinator_claim(&self, zid: &str) -> String {
        format!("{}/claim/coordinator/{zid}", self.root)
    }

    /// Every coordinator's claim.
    pub fn coordinator_claims(&self) -> String {
        format!("{}/claim/coordinator/*", self.root)
    }

    /// Agent `i`'s liveliness token.
    pub fn agent_alive(&self, i: usize) -> String {
        format!("{}/alive/agent/{i}", self.root)
    }

    /// Every agent's liveliness token.
    pub fn agents_alive(&self) -> String {
        format!("{}/alive/agent/*", self.root)
    }

    /// The agent index at the end of a plan or agent-token key expression
    /// of this run (`None` for anything else).
    pub fn agent_of(&self, key: &str, n: usize) -> Option<usize> {
        let rest = key.strip_prefix(&self.root)?;
        let idx = rest
            .strip_prefix("/plan/")
            .or_else(|| rest.strip_prefix("/alive/agent/"))?;
        if idx.is_empty() || !idx.bytes().all(|b| b.is_ascii_digit()) || idx.len() > 3 {
            return None;
        }
        let i: usize = idx.parse().ok()?;
        (i < n).then_some(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_under_the_run_and_indices_parse_strictly() {
        let k = Keys::new("demo-1").unwrap();
        assert_eq!(k.state(), "swarm/demo-1/state");
        assert_eq!(k.plan(7), "swarm/demo-1/plan/7");
        assert_eq!(k.agent_alive(3), "swarm/demo-1/alive/agent/3");
        assert_eq!(
            k.coordinator_claim("a1b2"),
            "swarm/demo-1/claim/coordinator/a1b2"
        );
        assert_eq!(k.coordinator_claims(), "swarm/demo-1/claim/coordinator/*");
        assert_eq!(k.agent_of(&k.coordinator_claim("12"), 100), None);
        assert_eq!(k.agent_of("swarm/demo-1/plan/7", 10), Some(7));
        assert_eq!(k.agent_of("swarm/demo-1/alive/agent/3", 10), Some(3));
        assert_eq!(k.agent_of("swarm/demo-1/plan/10", 10), None);
        assert_eq!(k.agent_of("swarm/demo-1/plan/+1", 10), None);
        assert_eq!(k.agent_of("swarm/demo-1/plan/", 10), None);
        assert_eq!(k.agent_of("swarm/demo-2/plan/1", 10), None);
        assert_eq!(k.agent_of("swarm/demo-1/plan/1/x", 10), None);
        assert!(Keys::new("a/b").is_err() && Keys::new("*").is_err() && Keys::new("").is_err());
    }
}
