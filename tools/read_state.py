#!/usr/bin/env python3
"""Read the state broadcast of a live `swarm run` with the iceoryx2 Python
bindings (pip install iceoryx2==0.10.0; the version must match exactly).

    python3 tools/read_state.py /tmp/swarm-RUN_ID/iceoryx2.toml [count]

The path is printed by `swarm run` when it starts. Prints step, n and the
first agents' positions for `count` broadcasts.
"""
import ctypes
import sys

import iceoryx2 as iox2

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
        ("agents", AgentStateMsg * MAX_AGENTS),
        ("obstacles", ObstacleMsg * MAX_OBSTACLES),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm::SwarmStateMsg"


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    assert ctypes.sizeof(SwarmStateMsg) == 25112, ctypes.sizeof(SwarmStateMsg)
    config = iox2.config.from_file(iox2.FilePath.new(sys.argv[1]))
    node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)
    service = (
        node.service_builder(iox2.ServiceName.new("swarm/state"))
        .publish_subscribe(SwarmStateMsg)
        .open()
    )
    sub = service.subscriber_builder().create()
    seen = 0
    while seen < count:
        node.wait(iox2.Duration.from_millis(20))
        while True:
            sample = sub.receive()
            if sample is None:
                break
            msg = sample.payload().contents
            p = [tuple(round(v, 3) for v in msg.agents[i].state[:3]) for i in range(min(3, msg.n_agents))]
            print(f"step {msg.step} n {msg.n_agents} command {msg.command} first positions {p}")
            seen += 1


if __name__ == "__main__":
    main()
