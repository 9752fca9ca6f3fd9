//! The payloads on the wire: the very bytes of the `#[repr(C)]` messages
//! of [`swarm_ipc::msg`] (host byte order, which is little-endian on every
//! platform the project runs on; no serialisation).
//!
//! * a plan is the 504 bytes of a [`PlanMsg`];
//! * a state broadcast is the first `32 + 96 n` bytes of a
//!   [`SwarmStateMsg`] (the header and the n meaningful entries; the
//!   entries past `n_agents` are zero by contract and are not sent), then
//!   its m meaningful obstacle entries (64 bytes each; none without
//!   obstacles), so at n = 50 a broadcast is 4832 bytes instead of 25 120.
//!   The receiver zero-fills the rest, giving back exactly the message that
//!   was sent.
//!
//! Decoding only checks the length (any byte pattern is a valid value of
//! these plain-data types); what the values mean is checked by
//! [`swarm_ipc::validate`], as for every transport.

use core::mem::size_of;
use swarm_ipc::{AgentStateMsg, ObstacleMsg, PlanMsg, SwarmStateMsg, MAX_AGENTS, MAX_OBSTACLES};

/// Bytes of the broadcast's header (before `agents`).
pub const STATE_HEADER: usize = core::mem::offset_of!(SwarmStateMsg, agents);

const _: () = assert!(STATE_HEADER == 32);
// The wire is the hosts' memory: every host of a run must be little-endian.
#[cfg(not(target_endian = "little"))]
compile_error!("the swarm's Zenoh wire format is the little-endian layout of the messages");
const _: () = assert!(size_of::<AgentStateMsg>() == 96);
const _: () = assert!(size_of::<ObstacleMsg>() == 64);
/// Where the obstacle entries start in the message.
const OBSTACLES_AT: usize = core::mem::offset_of!(SwarmStateMsg, obstacles);

/// The bytes of a plain-data value.
fn bytes_of<T>(v: &T) -> &[u8] {
    // SAFETY: only used with the message types, which are `#[repr(C)]`
    // with explicit padding fields (no uninitialised byte, checked by the
    // layout test of swarm-ipc); the slice borrows `v`.
    unsafe { core::slice::from_raw_parts(v as *const T as *const u8, size_of::<T>()) }
}

/// A plan's payload.
pub fn plan_bytes(p: &PlanMsg) -> &[u8] {
    bytes_of(p)
}

/// The plan in `bytes`, if it has a plan's length.
pub fn plan_from_bytes(bytes: &[u8]) -> Option<PlanMsg> {
    if bytes.len() != size_of::<PlanMsg>() {
        return None;
    }
    let mut p = PlanMsg::ZERO;
    // SAFETY: `p` is a plain-data `#[repr(C)]` value of exactly
    // `bytes.len()` bytes for which every bit pattern is valid (integers,
    // byte arrays, floats); the regions do not overlap.
    unsafe {
        core::ptr::copy_nonoverlapping(
            bytes.as_ptr(),
            &mut p as *mut PlanMsg as *mut u8,
            bytes.len(),
        )
    };
    Some(p)
}

/// A broadcast's payload: its header, its first `n_agents` entries and
/// its first `n_obstacles` obstacle entries.
pub fn state_bytes(m: &SwarmStateMsg) -> Vec<u8> {
    let n = (m.n_agents as usize).min(MAX_AGENTS);
    let k = (m.n_obstacles as usize).min(MAX_OBSTACLES);
    let mut v = bytes_of(m)[..STATE_HEADER + n * size_of::<AgentStateMsg>()].to_vec();
    for o in &m.obstacles[..k] {
        v.extend_from_slice(bytes_of(o));
    }
    v
}

/// The payload of the broadcast of `step` with these entries: the same
/// bytes as [`state_bytes`] of that message, built without it.
pub fn state_payload(
    step: u64,
    horizon: u32,
    command: swarm_ipc::Command,
    cutoff_ns: u64,
    agents: &[AgentStateMsg],
    obstacles: &[ObstacleMsg],
) -> Vec<u8> {
    let n = agents.len().min(MAX_AGENTS);
    let k = obstacles.len().min(MAX_OBSTACLES);
    let mut v = Vec::with_capacity(
        STATE_HEADER + n * size_of::<AgentStateMsg>() + k * size_of::<ObstacleMsg>(),
    );
    v.extend_from_slice(&step.to_le_bytes());
    v.extend_from_slice(&(n as u32).to_le_bytes());
    v.extend_from_slice(&horizon.to_le_bytes());
    v.extend_from_slice(&command.as_u32().to_le_bytes());
    v.extend_from_slice(&(k as u32).to_le_bytes());
    v.extend_from_slice(&cutoff_ns.to_le_bytes());
    for a in &agents[..n] {
        v.extend_from_slice(bytes_of(a));
    }
    for o in &obstacles[..k] {
        v.extend_from_slice(bytes_of(o));
    }
    v
}

/// The broadcast in `bytes` (the rest zero-filled), if the length is that
/// of its header's `n_agents` and `n_obstacles`.
pub fn state_from_bytes(bytes: &[u8]) -> Option<Box<SwarmStateMsg>> {
    if bytes.len() < STATE_HEADER {
        return None;
    }
    let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
    let k = u32::from_le_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]) as usize;
    let split = STATE_HEADER + n * size_of::<AgentStateMsg>();
    if n > MAX_AGENTS || k > MAX_OBSTACLES || bytes.len() != split + k * size_of::<ObstacleMsg>() {
        return None;
    }
    let mut m = Box::new(SwarmStateMsg::ZERO);
    let base = &mut *m as *mut SwarmStateMsg as *mut u8;
    // SAFETY: as in `plan_from_bytes`; the header and agent entries (at
    // most up to `OBSTACLES_AT`, n <= MAX_AGENTS) and the obstacle entries
    // (k <= MAX_OBSTACLES, up to the end) land inside the message, the rest
    // of which stays zero.
    unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), base, split);
        core::ptr::copy_nonoverlapping(
            bytes.as_ptr().add(split),
            base.add(OBSTACLES_AT),
            bytes.len() - split,
        );
    };
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_ipc::testing::{echo_plan, test_agents};
    use swarm_ipc::{Command, AGENT_ACTIVE};

    fn broadcast(step: u64, n: usize) -> Box<SwarmStateMsg> {
        let mut m = Box::new(SwarmStateMsg::ZERO);
        m.step = step;
        m.n_agents = n as u32;
        m.horizon = 3;
        m.command = Command::Plan.as_u32();
        m.cutoff_ns = 1_234_567_890_123;
        m.agents[..n].copy_from_slice(&test_agents(step, n));
        m
    }

    #[test]
    fn a_broadcast_round_trips_exactly_and_sends_only_its_agents() {
        for n in [1, 2, 50, MAX_AGENTS] {
            let m = broadcast(17, n);
            let b = state_bytes(&m);
            assert_eq!(b.len(), 32 + 96 * n);
            let back = state_from_bytes(&b).expect("decodes");
            assert_eq!(bytes_of(&*back), bytes_of(&*m), "n = {n}");
            assert_eq!(back.agents[0].status, AGENT_ACTIVE);
        }
    }

    #[test]
    fn the_payload_built_from_entries_is_the_messages_bytes() {
        let m = broadcast(9, 7);
        let built = state_payload(9, 3, Command::Plan, m.cutoff_ns, &m.agents[..7], &[]);
        assert_eq!(built, state_bytes(&m));
    }

    #[test]
    fn obstacles_travel_after_the_agents_and_round_trip() {
        let mut m = broadcast(4, 6);
        let o = ObstacleMsg {
            centre: [1.0, -2.0, 0.5],
            velocity: [0.01, 0.0, -0.02],
            radius: 0.4,
            _pad: 0,
        };
        m.n_obstacles = 2;
        m.obstacles[0] = o;
        m.obstacles[1] = ObstacleMsg { radius: 1.5, ..o };
        let b = state_bytes(&m);
        assert_eq!(b.len(), 32 + 96 * 6 + 64 * 2);
        let built = state_payload(
            4,
            3,
            Command::Plan,
            m.cutoff_ns,
            &m.agents[..6],
            &m.obstacles[..2],
        );
        assert_eq!(built, b);
        let back = state_from_bytes(&b).expect("decodes");
        assert_eq!(bytes_of(&*back), bytes_of(&*m));
        assert!(
            state_from_bytes(&b[..b.len() - 64]).is_none(),
            "one obstacle short"
        );
    }

    #[test]
    fn a_plan_round_trips_exactly() {
        let m = broadcast(3, 4);
        let mut p = echo_plan(&m, 2);
        p.published_ns = 77;
        p.woken_ns = 66;
        assert_eq!(plan_from_bytes(plan_bytes(&p)), Some(p));
    }

    #[test]
    fn wrong_lengths_are_refused() {
        assert_eq!(plan_from_bytes(&[0; 503]), None);
        assert_eq!(plan_from_bytes(&[0; 505]), None);
        let m = broadcast(1, 5);
        let b = state_bytes(&m);
        assert!(state_from_bytes(&b[..b.len() - 1]).is_none());
        assert!(state_from_bytes(&[0; 10]).is_none());
        let mut too_many = b.to_vec();
        too_many[8..12].copy_from_slice(&300u32.to_le_bytes());
        assert!(state_from_bytes(&too_many).is_none());
        let mut more = b.to_vec();
        more.extend_from_slice(&[0; 96]);
        assert!(
            state_from_bytes(&more).is_none(),
            "n says 5, 6 entries sent"
        );
    }
}
