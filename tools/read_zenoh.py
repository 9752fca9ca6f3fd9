#!/usr/bin/env python3
"""Read a live `swarm run --transport zenoh` (or hand-started processes on
several hosts) with the Zenoh Python bindings
(pip install eclipse-zenoh==1.10.2, the version of the Rust crate).

    python3 tools/read_zenoh.py --connect tcp/127.0.0.1:PORT --run-id RUN \
        [--key-file FILE] [--count N]

`swarm run --transport zenoh` prints the endpoint, the run id and the key
file when it starts. The reader joins as a Zenoh client of that endpoint
(multicast scouting off: it talks to nothing else), lists the run's
liveliness tokens (the coordinator and every agent alive), asks the
coordinator's queryable for the newest broadcast, then prints `count`
broadcasts as they come: step, n, command and the first agents'
positions. With --key-file it checks each message's tag (SipHash-2-4-128
of key expression, a zero byte and the payload, under the run key; see
crates/zenoh-transport/src/key.rs) and says whether it is authentic.

The payload of `swarm/RUN/state` is the first 32 + 96 n bytes of the
`#[repr(C)]` SwarmStateMsg (little-endian), the same layout tools/read_state.py
reads over iceoryx2, then its m obstacle entries (64 bytes each, none without
obstacles); the rest of the 256 agent and 8 obstacle entries is zero and not
sent.
"""
import argparse
import ctypes
import json
import struct
import sys

import zenoh

from swarm_msg import MAX_AGENTS, MAX_OBSTACLES, SwarmStateMsg

HEADER = 32
ENTRY = 96
OBSTACLE = 64


def decode_state(payload: bytes):
    """The broadcast in `payload`, or None if its length is not 32 + 96 n + 64 m."""
    if len(payload) < HEADER:
        return None
    (n,) = struct.unpack_from("<I", payload, 8)
    (m,) = struct.unpack_from("<I", payload, 20)
    split = HEADER + ENTRY * n
    if n > MAX_AGENTS or m > MAX_OBSTACLES or len(payload) != split + OBSTACLE * m:
        return None
    at = HEADER + ENTRY * MAX_AGENTS
    full = payload[:split] + bytes(at - split) + payload[split:]
    full += bytes(ctypes.sizeof(SwarmStateMsg) - len(full))
    return SwarmStateMsg.from_buffer_copy(full)


def _rotl(x: int, b: int) -> int:
    return ((x << b) | (x >> (64 - b))) & 0xFFFFFFFFFFFFFFFF


def siphash24_128(key: bytes, data: bytes) -> bytes:
    """SipHash-2-4 with 128-bit output (the reference algorithm)."""
    m64 = 0xFFFFFFFFFFFFFFFF
    k0, k1 = struct.unpack("<QQ", key)
    v0 = 0x736F6D6570736575 ^ k0
    v1 = 0x646F72616E646F6D ^ k1 ^ 0xEE
    v2 = 0x6C7967656E657261 ^ k0
    v3 = 0x7465646279746573 ^ k1

    def rounds(n):
        nonlocal v0, v1, v2, v3
        for _ in range(n):
            v0 = (v0 + v1) & m64
            v1 = _rotl(v1, 13) ^ v0
            v0 = _rotl(v0, 32)
            v2 = (v2 + v3) & m64
            v3 = _rotl(v3, 16) ^ v2
            v0 = (v0 + v3) & m64
            v3 = _rotl(v3, 21) ^ v0
            v2 = (v2 + v1) & m64
            v1 = _rotl(v1, 17) ^ v2
            v2 = _rotl(v2, 32)

    tail = len(data) % 8
    for i in range(0, len(data) - tail, 8):
        (m,) = struct.unpack_from("<Q", data, i)
        v3 ^= m
        rounds(2)
        v0 ^= m
    last = (len(data) & 0xFF) << 56
    for i, byte in enumerate(data[len(data) - tail :]):
        last |= byte << (8 * i)
    v3 ^= last
    rounds(2)
    v0 ^= last
    v2 ^= 0xEE
    rounds(4)
    h1 = v0 ^ v1 ^ v2 ^ v3
    v1 ^= 0xDD
    rounds(4)
    h2 = v0 ^ v1 ^ v2 ^ v3
    return struct.pack("<QQ", h1, h2)


def authentic(key, key_expr: str, payload: bytes, attachment) -> str:
    if key is None:
        return "unchecked"
    if attachment is None:
        return "NO TAG"
    want = siphash24_128(key, key_expr.encode() + b"\0" + payload)
    return "authentic" if want == attachment else "FORGED"


def show(msg, verdict: str) -> None:
    n = min(3, msg.n_agents)
    p = [tuple(round(v, 3) for v in msg.agents[i].state[:3]) for i in range(n)]
    print(f"step {msg.step} n {msg.n_agents} command {msg.command} [{verdict}] first positions {p}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="the coordinator's endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--key-file", help="the run key (32 hex digits): check every message's tag")
    ap.add_argument("--count", type=int, default=5, help="broadcasts to print")
    a = ap.parse_args()
    key = None
    if a.key_file:
        key = bytes.fromhex(open(a.key_file).read().strip())
        if len(key) != 16:
            sys.exit(f"{a.key_file}: expected 32 hex digits")
    assert ctypes.sizeof(SwarmStateMsg) == 25120, ctypes.sizeof(SwarmStateMsg)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    root = f"swarm/{a.run_id}"
    with zenoh.open(conf) as session:
        alive = sorted(str(r.ok.key_expr) for r in session.liveliness().get(f"{root}/alive/**") if r.ok)
        print(f"alive: {len(alive)} tokens: {', '.join(alive[:6])}{' ...' if len(alive) > 6 else ''}")
        for r in session.get(f"{root}/state"):
            if r.ok:
                payload = r.ok.payload.to_bytes()
                att = r.ok.attachment.to_bytes() if r.ok.attachment is not None else None
                msg = decode_state(payload)
                if msg is not None:
                    print("newest broadcast (queried):", end=" ")
                    show(msg, authentic(key, str(r.ok.key_expr), payload, att))
        sub = session.declare_subscriber(f"{root}/state")
        seen = 0
        while seen < a.count:
            sample = sub.recv()
            payload = sample.payload.to_bytes()
            att = sample.attachment.to_bytes() if sample.attachment is not None else None
            msg = decode_state(payload)
            if msg is None:
                print(f"not a broadcast: {len(payload)} bytes")
                continue
            show(msg, authentic(key, str(sample.key_expr), payload, att))
            seen += 1
            if msg.command == 1:
                break


if __name__ == "__main__":
    main()
