"""The `#[repr(C)]` messages of a run as ctypes structures, for the
observers tools/read_state.py (iceoryx2) and tools/read_zenoh.py (Zenoh).
The layout is the one of crates/ipc/src/msg.rs (docs/message-contract.md);
both readers check `ctypes.sizeof(SwarmStateMsg) == 25120`.
"""
import ctypes

MAX_AGENTS = 256
MAX_HORIZON = 8
MAX_OBSTACLES = 8


class AgentStateMsg(ctypes.Structure):
    _fields_ = [
        ("state", ctypes.c_double * 6),
        ("last_modes", ctypes.c_uint8 * MAX_HORIZON),
        ("status", ctypes.c_uint8),
        ("flags", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 6),
        ("wake", ctypes.c_uint64 * 4),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name the Rust side registers."""
        return "swarm::AgentStateMsg"


class ObstacleMsg(ctypes.Structure):
    _fields_ = [
        ("centre", ctypes.c_double * 3),
        ("velocity", ctypes.c_double * 3),
        ("radius", ctypes.c_double),
        ("_pad", ctypes.c_uint64),
    ]


class SwarmStateMsg(ctypes.Structure):
    _fields_ = [
        ("step", ctypes.c_uint64),
        ("n_agents", ctypes.c_uint32),
        ("horizon", ctypes.c_uint32),
        ("command", ctypes.c_uint32),
        ("n_obstacles", ctypes.c_uint32),
        ("cutoff_ns", ctypes.c_uint64),
        ("agents", AgentStateMsg * MAX_AGENTS),
        ("obstacles", ObstacleMsg * MAX_OBSTACLES),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name the Rust side registers."""
        return "swarm::SwarmStateMsg"
