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

from swarm_msg import SwarmStateMsg


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    assert ctypes.sizeof(SwarmStateMsg) == 25120, ctypes.sizeof(SwarmStateMsg)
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
