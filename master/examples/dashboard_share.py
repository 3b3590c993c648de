#!/usr/bin/env python3
"""The dashboard's CPU share of a real run (BENCHMARKS.md, issue 24).

A real cluster run: the release `eant-master run --http` with the README's main job,
two `eant-worker` processes of one thread each, alternately with no browser and with 50
clients that poll `/api/state` every second and `/metrics` every fifth time, as the page
does. The master's CPU time (from wait4) with the clients, less its CPU time without them,
is what serving the dashboard cost; it is given as a share of the run's CPU (master and
workers) and of the two cores over the run's wall time.

    cargo build --release -p eant-master -p eant-worker
    python3 master/examples/dashboard_share.py [--repeats 3] [--generations 5]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, "target", "release")


def cpu_seconds(rusage):
    return rusage.ru_utime + rusage.ru_stime


def poll(url, stop, counts):
    n = 0
    while not stop.is_set():
        path = "metrics" if n % 5 == 4 else "api/state"
        try:
            with urllib.request.urlopen(url + path, timeout=5) as reply:
                reply.read()
            counts[0] += 1
        except OSError:
            counts[1] += 1
        n += 1
        stop.wait(1.0)


def one_run(clients, generations):
    out = tempfile.mkdtemp(prefix="eant-dash-share-")
    master = subprocess.Popen(
        [os.path.join(BIN, "eant-master"), "run",
         "--config", os.path.join(ROOT, "experiments", "quick.toml"),
         "--generations", str(generations),
         "--out", out, "--overwrite", "--workers", "0",
         "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0", "--log-format", "json"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    address = url = None
    for line in master.stderr:
        try:
            fields = json.loads(line)["fields"]
        except (ValueError, KeyError):
            continue
        if fields.get("message") == "master listening":
            address = fields["address"]
        if fields.get("message") == "dashboard serving":
            url = fields["url"]
        if address and url:
            break
    # Drain the rest of the log so the master never blocks on a full pipe.
    threading.Thread(target=lambda: [None for _ in master.stderr], daemon=True).start()
    started = time.monotonic()
    workers = [
        subprocess.Popen([os.path.join(BIN, "eant-worker"), "--master", "http://" + address,
                          "--threads", "1", "--name", f"w{i}"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for i in range(2)
    ]
    stop = threading.Event()
    counts = [0, 0]
    pollers = [threading.Thread(target=poll, args=(url, stop, counts)) for _ in range(clients)]
    for p in pollers:
        p.start()
    _, status, master_usage = os.wait4(master.pid, 0)
    wall = time.monotonic() - started
    stop.set()
    for p in pollers:
        p.join()
    worker_cpu = 0.0
    for w in workers:
        _, _, usage = os.wait4(w.pid, 0)
        worker_cpu += cpu_seconds(usage)
    if status != 0:
        sys.exit(f"the master exited with status {status}")
    with open(os.path.join(out, "generations.jsonl")) as log:
        best = json.loads(log.readlines()[-1])["best_error"]
    return {
        "clients": clients, "wall": wall, "master_cpu": cpu_seconds(master_usage),
        "worker_cpu": worker_cpu, "requests": counts[0], "failed": counts[1], "best": best,
    }


def median(values):
    values = sorted(values)
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else (values[mid - 1] + values[mid]) / 2


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--generations", type=int, default=5)
    args = parser.parse_args()
    runs = {0: [], 50: []}
    for repeat in range(args.repeats):
        for clients in (0, 50):
            run = one_run(clients, args.generations)
            runs[clients].append(run)
            print(f"repeat {repeat + 1}, {clients:2} clients: wall {run['wall']:6.2f} s, "
                  f"master CPU {run['master_cpu']:6.2f} s, workers' CPU {run['worker_cpu']:6.2f} s, "
                  f"{run['requests']} requests ({run['failed']} failed), best {run['best']}",
                  flush=True)
    assert len({r["best"] for r in runs[0] + runs[50]}) == 1, "every run ends with the same champion"
    quiet, polled = runs[0], runs[50]
    extra = median([r["master_cpu"] for r in polled]) - median([r["master_cpu"] for r in quiet])
    run_cpu = median([r["master_cpu"] + r["worker_cpu"] for r in polled])
    wall = median([r["wall"] for r in polled])
    requests = median([r["requests"] for r in polled])
    print(f"median master CPU: {median([r['master_cpu'] for r in quiet]):.2f} s without clients, "
          f"{median([r['master_cpu'] for r in polled]):.2f} s with 50")
    print(f"the dashboard's cost: {extra:.3f} s of CPU for {requests:.0f} requests "
          f"({1000 * extra / max(requests, 1):.2f} ms a request)")
    print(f"share of the run's CPU (master and workers, {run_cpu:.1f} s): {100 * extra / run_cpu:.2f} %")
    print(f"share of the two cores over the run's {wall:.1f} s: {100 * extra / (2 * wall):.2f} %")
    print(f"median wall: {median([r['wall'] for r in quiet]):.2f} s without clients, {wall:.2f} s with 50")


if __name__ == "__main__":
    main()
