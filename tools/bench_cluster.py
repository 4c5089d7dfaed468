#!/usr/bin/env python3
"""The paper's Table 1 on Mirage: the time to create every virtual object
along a camera path with 1, 2, 4 and 8 workers of different speeds.

Each worker is paced (--pace) to its share of heterogeneous rates, 1:1:2:2:
3:3:4:4 of a base rate (--base, rays per second) chosen so that the sum
stays well below what this machine's cores deliver: the figures measure
the scheduling, not the machine. Worker 1 is the engine's own local thread,
paced too (mirage-bench-cluster --pace); workers 2 and up are mirage-worker
daemons on loopback, one thread each. For each path and worker count,
mirage-bench-cluster times every step's requests (the next step once all
have landed) and prints:

  time        seconds per round (median)
  speed-up    the 1-worker time over this time
  efficiency  (rays cast / the paced rates' sum) / time: 1 when every worker
              traced at its rate from the first request to the last
  serial      the engine's assembly per round (its own serial part)

    python3 tools/bench_cluster.py [--json bench/cluster.json] [--build build]
        [--paths funhouse:tour,atrium:tour] [--counts 1,2,4,8] [--base 12000] [--steps 12]

Loopback on one machine: no LAN latency (the workers' --delay-ms adds one).
It never fails on time.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(SRC, "tools"))
import bench_machine  # noqa: E402

RATIOS = [1, 1, 2, 2, 3, 3, 4, 4]


class Worker:
    def __init__(self, build, tmp, key, n, pace):
        self.dir = tempfile.mkdtemp(dir=tmp, prefix="worker%d-" % n)
        ready = os.path.join(self.dir, "port")
        self.log = open(os.path.join(self.dir, "log"), "w")
        self.proc = subprocess.Popen([os.path.join(build, "net", "mirage-worker"), "--listen", "127.0.0.1:0",
                                      "--key-file", key, "--threads", "1", "--pace", str(pace),
                                      "--ready-file", ready], cwd=self.dir, stderr=self.log)
        for _ in range(200):
            if os.path.exists(ready) and open(ready).read().strip():
                self.address = "127.0.0.1:%d" % int(open(ready).read())
                return
            time.sleep(0.05)
        raise RuntimeError("mirage-worker did not start")

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=30)
        self.log.close()


def run(build, tmp, key, path, steps, count, base, rounds, scheduler):
    """One row: `count` workers (the first one local), their rates, the figures."""
    rates = [r * base for r in RATIOS[:count]]
    workers = [Worker(build, tmp, key, i, rates[i]) for i in range(1, count)]
    out = os.path.join(tmp, "row.json")
    args = [os.path.join(build, "tools", "mirage-bench-cluster"), "--path", path, "--steps", str(steps),
            "--rounds", str(rounds), "--threads", "1", "--pace", str(rates[0]), "--scheduler", scheduler,
            "--json", out]
    if workers:
        args += ["--workers", ",".join(w.address for w in workers), "--key-file", key]
    else:
        args += ["--warmup", "0"]
    try:
        p = subprocess.run(args, cwd=tmp, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError("mirage-bench-cluster exited %d: %s" % (p.returncode, p.stderr.strip()[-2000:]))
        st = json.load(open(out))
    finally:
        for w in workers:
            w.stop()
    st["count"] = count
    st["rates"] = rates
    st["efficiency"] = st["rays"] / sum(rates) / st["seconds"] if st["seconds"] > 0 else 0
    return st


def table(a, tmp, key, path, scheduler, counts):
    """One path's rows for one scheduler, printed as they come."""
    rows = []
    print("\n%s, --scheduler %s, %d steps, %d rounds (median)" % (path, scheduler, a.steps, a.rounds))
    print("%7s %10s %10s %9s %10s %10s %8s %9s %7s" % ("workers", "rates", "rays", "time_s", "speed-up",
                                                        "efficiency", "serial", "local", "hedged"))
    for count in counts:
        st = run(a.build, tmp, key, path, a.steps, count, a.base, a.rounds, scheduler)
        st["speedup"] = rows[0]["seconds"] / st["seconds"] if rows and st["seconds"] > 0 else 1.0
        rows.append(st)
        total = st["local"]["tiles"] + sum(w["tiles"] for w in st["workers"])
        print("%7d %10.0f %10d %9.2f %9.2fx %9.1f%% %6.0fms %8.0f%% %7d" % (
            count, sum(st["rates"]), st["rays"], st["seconds"], st["speedup"], 100 * st["efficiency"],
            st["assemble_ms"], 100.0 * st["local"]["tiles"] / total if total else 0,
            sum(w["hedged"] for w in st["workers"])), flush=True)
    return {"path": path, "scheduler": scheduler, "rows": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json")
    ap.add_argument("--build", default=os.path.join(SRC, "build"))
    ap.add_argument("--paths", default="funhouse:tour,atrium:tour")
    ap.add_argument("--counts", default="1,2,4,8")
    ap.add_argument("--base", type=float, default=12000, help="rays per second of the slowest worker")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--schedulers", default="mirage,paper")
    a = ap.parse_args()
    counts = [int(c) for c in a.counts.split(",")]
    if any(c < 1 or c > len(RATIOS) for c in counts):
        sys.exit("bench_cluster.py: --counts 1..%d" % len(RATIOS))
    tmp = tempfile.mkdtemp(prefix="mirage-cluster-")
    key = os.path.join(tmp, "key")
    subprocess.run([os.path.join(a.build, "net", "mirage-worker"), "--new-key", key], check=True, capture_output=True)
    doc = dict(bench_machine.stamp(), benchmark="cluster", build="debugoptimized", base_rate=a.base, ratios=RATIOS,
               steps=a.steps, rounds=a.rounds, paths=[])
    print("Table 1 on Mirage: every virtual object along a path, workers paced %s x %.0f rays/s "
          "(worker 1 is the engine's local thread)" % (":".join(str(r) for r in RATIOS), a.base))
    for path in a.paths.split(","):
        for scheduler in a.schedulers.split(","):
            doc["paths"].append(table(a, tmp, key, path, scheduler, counts))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
