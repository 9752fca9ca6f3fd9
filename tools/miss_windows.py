#!/usr/bin/env python3
"""Where did a realtime run's deadline misses fall, and was the machine busy?

Two sub-commands, standard library only:

    python3 tools/miss_windows.py sample OUT SECONDS [INTERVAL]
        Sample /proc/stat every INTERVAL seconds (default 0.1) for SECONDS
        and write one line per sample to OUT:
        `epoch  idle steal total` per CPU (ticks since the previous sample;
        a tick is 1/USER_HZ, normally 10 ms).

    python3 tools/miss_windows.py stalls SECONDS [THRESHOLD_MS]
        The machine's floor, without any swarm: on every CPU at once, a
        thread pinned to it sleeps 1 ms in a loop for SECONDS and counts the
        wake-ups that came more than THRESHOLD_MS (default 4) after the
        previous one, with their times. A realtime step whose agents are
        woken inside such a stall is late by its length whatever the
        program does.

    python3 tools/miss_windows.py report COORDINATOR_LOG SAMPLES
        Read the coordinator's debug log of the same run (its
        `no plan by the deadline` lines) and the samples, and print the
        misses per 100 steps, the steal ticks of the whole run, and how
        many misses fell in a sample window with each number of idle ticks
        per CPU, beside the run's median.

Typical use (the README's "Where the realtime misses come from"):

    python3 tools/miss_windows.py sample /tmp/stat.txt 70 &
    RUST_LOG="swarm_coordinator=debug,warn" swarm run -n 150 --duration 60 \\
        --clock realtime --agent-scheduling fifo --log-dir /tmp/L
    wait
    python3 tools/miss_windows.py report /tmp/L/coordinator.log /tmp/stat.txt
"""
import collections
import datetime
import sys
import time


def die(message):
    """Bad input: the message on stderr, exit 2."""
    print(message, file=sys.stderr)
    sys.exit(2)


def read_cpus():
    with open("/proc/stat") as f:
        rows = [line.split() for line in f if line.startswith("cpu")]
    # Per-CPU rows only ("cpu0", "cpu1", ...), not the total ("cpu").
    return {r[0]: list(map(int, r[1:])) for r in rows if r[0] != "cpu"}


def sample(out_path, seconds, interval):
    end = time.time() + seconds
    prev = read_cpus()
    cpus = sorted(prev, key=lambda c: int(c[3:]))
    with open(out_path, "w") as out:
        while time.time() < end:
            time.sleep(interval)
            now_vals = read_cpus()
            row = [f"{time.time():.6f}"]
            for c in cpus:
                d = [a - b for a, b in zip(now_vals[c], prev[c])]
                # Fields: user nice system idle iowait irq softirq steal ...
                row += [str(d[3]), str(d[7]), str(sum(d[:8]))]
            out.write(" ".join(row) + "\n")
            out.flush()
            prev = now_vals


def stall_probe(cpu, seconds, threshold_s, out):
    """One CPU's probe: run in a child process pinned to `cpu`."""
    import os
    os.sched_setaffinity(0, {cpu})
    t0 = last = time.monotonic()
    gaps = []
    while last - t0 < seconds:
        time.sleep(0.001)
        now = time.monotonic()
        if now - last > threshold_s:
            gaps.append((now - t0, (now - last) * 1e3))
        last = now
    out.put((cpu, gaps))


def stalls(seconds, threshold_ms):
    import multiprocessing as mp
    import os
    cpus = sorted(os.sched_getaffinity(0))
    q = mp.Queue()
    procs = [mp.Process(target=stall_probe, args=(c, seconds, threshold_ms / 1e3, q)) for c in cpus]
    for p in procs:
        p.start()
    results = dict(q.get() for _ in procs)
    for p in procs:
        p.join()
    total = 0
    for c in cpus:
        gaps = results[c]
        total += len(gaps)
        worst = max((g for _, g in gaps), default=0.0)
        at = ", ".join(f"{t:.2f} s ({g:.1f} ms)" for t, g in gaps[:12])
        print(f"cpu{c}: {len(gaps)} wake-ups later than {threshold_ms} ms, the worst {worst:.2f} ms: {at}")
    print(f"all CPUs: {total} in {seconds:g} s ({total * 60 / seconds:.1f} per minute)")


def log_time(stamp):
    t = datetime.datetime.strptime(stamp[:26], "%Y-%m-%dT%H:%M:%S.%f")
    return t.replace(tzinfo=datetime.timezone.utc).timestamp()


def report(log_path, samples_path):
    misses = []  # (time, step)
    with open(log_path) as f:
        for line in f:
            if "no plan by the deadline" in line:
                step = int(line.rsplit("step=", 1)[1].split()[0])
                misses.append((log_time(line.split()[0]), step))
    with open(samples_path) as f:
        rows = [list(map(float, line.split())) for line in f if line.strip()]
    if not rows:
        sys.exit(f"error: no samples in {samples_path}")
    ncpu = (len(rows[0]) - 1) // 3
    by_step = collections.Counter(step // 100 * 100 for _, step in misses)
    print(f"{len(misses)} misses; per 100 steps:")
    for k in sorted(by_step):
        print(f"  steps {k}-{k + 99}: {by_step[k]}")
    steal = sum(r[2 + 3 * c] for r in rows for c in range(ncpu))
    total = sum(r[3 + 3 * c] for r in rows for c in range(ncpu))
    print(f"steal: {steal:.0f} of {total:.0f} ticks over the samples")
    windows = collections.Counter()
    for t, _ in misses:
        after = [r for r in rows if r[0] >= t]
        if not after:
            windows["after the last sample"] += 1
            continue
        r = after[0]
        windows[tuple(int(r[1 + 3 * c]) for c in range(ncpu))] += 1
    print("misses by idle ticks per CPU in their sample window:")
    for key, count in sorted(windows.items(), key=lambda kv: -kv[1]):
        print(f"  {key}: {count}")
    idle = sorted(r[1 + 3 * c] for r in rows for c in range(ncpu))
    print(f"median idle ticks per CPU and window over the run: {idle[len(idle) // 2]:.0f}")


def floats(args):
    """The numbers of the command line, or exit 2 naming the bad one."""
    try:
        return [float(a) for a in args]
    except ValueError as e:
        die(f"error: {e}")


def main(argv):
    if len(argv) >= 4 and argv[1] == "sample":
        seconds, interval = (floats(argv[3:5]) + [0.1])[:2]
        if seconds <= 0 or interval <= 0:
            die(f"error: SECONDS ({seconds}) and INTERVAL ({interval}) must be > 0")
        sample(argv[2], seconds, interval)
    elif len(argv) >= 3 and argv[1] == "stalls":
        seconds, threshold = (floats(argv[2:4]) + [4.0])[:2]
        if seconds <= 0 or threshold <= 1:
            die(f"error: SECONDS ({seconds}) must be > 0 and THRESHOLD_MS ({threshold}) > 1")
        stalls(seconds, threshold)
    elif len(argv) == 4 and argv[1] == "report":
        report(argv[2], argv[3])
    else:
        die(__doc__)


if __name__ == "__main__":
    main(sys.argv)
