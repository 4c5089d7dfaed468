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

Then, on the first path (unless --no-extra): the same 8 workers with the
fastest slowed to a quarter of its rate halfway through (SIGUSR1), and with
it killed halfway (efficiency against the rates as they were before and
after, tiles re-issued and hedged, the longest step against the median);
the same 8 workers with every reply held back --delay-ms 0, 2, 10 and 50
(efficiency, request latency, bytes a tile: what the credit window hides,
beside the bound of one round trip a step that no window can hide, since
a step's first results come a round trip after its requests); request latency (submit ->
result, median and p90) with one local thread at 4 x base against it and 4
workers at the same rate, and the same two as a scripted walkthrough
(mirage walk under xvfb-run, 480x270, past the funhouse's curved mirrors):
the window's regeneration latency in frames and ms, the frame rate and the
frames that waited, and once more with one worker slowed to a quarter and
another killed halfway through the walk (frames stalled: frames_waited),
with the walk's own traffic (the level's transfer left out) and its share
of a 1 Gbit/s link scaled to 60 frames/s; and the bytes on the wire a tile and a step, with
the share of a 1 Gbit/s link a walkthrough asking a step's requests every
frame at 60 frames/s would need.

    python3 tools/bench_cluster.py [--json bench/cluster.json] [--build build]
        [--paths funhouse:tour,atrium:tour] [--counts 1,2,4,8] [--base 12000] [--steps 12]
        [--schedulers mirage,paper] [--no-extra]

Loopback on one machine: no LAN latency (the workers' --delay-ms adds one).
It never fails on time.
"""
import argparse
import json
import os
import shutil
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
    def __init__(self, build, tmp, key, n, pace, delay_ms=0):
        self.dir = tempfile.mkdtemp(dir=tmp, prefix="worker%d-" % n)
        ready = os.path.join(self.dir, "port")
        self.log = open(os.path.join(self.dir, "log"), "w")
        self.proc = subprocess.Popen([os.path.join(build, "net", "mirage-worker"), "--listen", "127.0.0.1:0",
                                      "--key-file", key, "--threads", "1", "--pace", str(pace),
                                      "--delay-ms", str(delay_ms), "--ready-file", ready],
                                     cwd=self.dir, stderr=self.log)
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


def run_beside(name, args, tmp, workers, out, during=None):
    """Runs args (the program `name`) in tmp, during() while it runs, then stops the workers
    still running: the JSON it wrote to out."""
    try:
        p = subprocess.Popen(args, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if during:
            during()
        err = p.communicate()[1]
        if p.returncode != 0:
            raise RuntimeError("%s exited %d: %s" % (name, p.returncode, err.strip()[-2000:]))
        with open(out) as f:
            return json.load(f)
    finally:
        for w in workers:
            if w.proc.poll() is None:
                w.stop()


def run(build, tmp, key, path, steps, rates, rounds, scheduler, delay_ms=0, disturb=None):
    """One row: a worker per rate (the first one the engine's local thread), the figures.
    disturb: "slow" or "kill" for the last worker, halfway through the first round."""
    count = len(rates)
    workers = [Worker(build, tmp, key, i, rates[i], delay_ms) for i in range(1, count)]
    out = os.path.join(tmp, "row.json")
    args = [os.path.join(build, "tools", "mirage-bench-cluster"), "--path", path, "--steps", str(steps),
            "--rounds", str(rounds), "--threads", "1", "--pace", str(rates[0]), "--scheduler", scheduler,
            "--json", out]
    if disturb:
        args += ["--disturb", "%d:%s" % (workers[-1].proc.pid, disturb)]
    if workers:
        args += ["--workers", ",".join(w.address for w in workers), "--key-file", key]
    else:
        args += ["--warmup", "0"]
    st = run_beside("mirage-bench-cluster", args, tmp, workers, out)
    st["count"] = count
    st["rates"] = rates
    st["delay_ms"] = delay_ms
    # Capacity: the rates' sum over the time, the last worker's share cut
    # after a disturbance (to a quarter, or to nothing).
    cut = {"slow": 0.75, "kill": 1.0}.get(disturb, 0) * rates[-1]
    at = st.get("disturb_at_s", st["seconds"]) if disturb else st["seconds"]
    capacity = sum(rates) * at + (sum(rates) - cut) * (st["seconds"] - at)
    st["efficiency"] = st["rays"] / capacity if capacity > 0 else 0
    tiles = sum(w["tiles"] for w in st["workers"])
    wire = sum(w["bytes_in"] + w["bytes_out"] for w in st["workers"])
    st["bytes_per_tile"] = wire / tiles if tiles else 0
    st["bytes_per_step"] = wire / steps
    # A walkthrough asks for one step's requests a frame: at 60 frames/s on 1 Gbit/s.
    st["link_share_60fps_1gbit"] = st["bytes_per_step"] * 60 * 8 / 1e9
    return st


def table(a, tmp, key, path, scheduler, counts):
    """One path's rows for one scheduler, printed as they come."""
    rows = []
    print("\n%s, --scheduler %s, %d steps, %d rounds (median)" % (path, scheduler, a.steps, a.rounds))
    print("%7s %10s %10s %9s %10s %10s %8s %9s %7s" % ("workers", "rates", "rays", "time_s", "speed-up",
                                                        "efficiency", "serial", "local", "hedged"))
    for count in counts:
        st = run(a.build, tmp, key, path, a.steps, [r * a.base for r in RATIOS[:count]], a.rounds, scheduler)
        st["speedup"] = rows[0]["seconds"] / st["seconds"] if rows and st["seconds"] > 0 else 1.0
        rows.append(st)
        total = st["local"]["tiles"] + sum(w["tiles"] for w in st["workers"])
        print("%7d %10.0f %10d %9.2f %9.2fx %9.1f%% %6.0fms %8.0f%% %7d" % (
            count, sum(st["rates"]), st["rays"], st["seconds"], st["speedup"], 100 * st["efficiency"],
            st["assemble_ms"], 100.0 * st["local"]["tiles"] / total if total else 0,
            sum(w["hedged"] for w in st["workers"])), flush=True)
    return {"path": path, "scheduler": scheduler, "rows": rows}


def delays(a, tmp, key, path, scheduler):
    """8 workers with --delay-ms on every one: what the credit window hides."""
    rows = []
    print("\n%s, --scheduler %s, 8 workers, each reply held back --delay-ms" % (path, scheduler))
    print("%9s %9s %10s %10s %10s %10s %12s" % ("delay_ms", "time_s", "efficiency", "bound", "median_ms", "p90_ms",
                                              "bytes/tile"))
    for d in (0, 2, 10, 50):
        st = run(a.build, tmp, key, path, a.steps, [r * a.base for r in RATIOS], a.rounds, scheduler, d)
        # No window hides a step's first round trip: the 0 ms time plus one
        # round trip a step is the best there is.
        base = rows[0] if rows else st
        st["bound"] = base["efficiency"] * base["seconds"] / (base["seconds"] + a.steps * d * 1e-3)
        rows.append(st)
        print("%9d %9.2f %9.1f%% %9.1f%% %10.1f %10.1f %12.0f" % (d, st["seconds"], 100 * st["efficiency"],
                                                               100 * st["bound"], st["latency_ms_median"],
                                                               st["latency_ms_p90"], st["bytes_per_tile"]), flush=True)
    return {"path": path, "scheduler": scheduler, "rows": rows}


def disturbances(a, tmp, key, path, scheduler):
    """8 workers, the fastest slowed to a quarter or killed halfway through one round."""
    rows = []
    rates = [r * a.base for r in RATIOS]
    print("\n%s, --scheduler %s, 8 workers, the fastest (%.0f rays/s) disturbed halfway through" % (
        path, scheduler, rates[-1]))
    print("%10s %9s %10s %9s %9s %9s %9s" % ("disturb", "time_s", "efficiency", "reissued", "hedged", "step_med",
                                           "step_max"))
    for d in (None, "slow", "kill"):
        st = run(a.build, tmp, key, path, a.steps, rates, 1, scheduler, disturb=d)
        st["disturb"] = d or "none"
        rows.append(st)
        print("%10s %9.2f %9.1f%% %9d %9d %8.0fms %8.0fms" % (
            st["disturb"], st["seconds"], 100 * st["efficiency"], sum(w["reissued"] for w in st["workers"]),
            sum(w["hedged"] for w in st["workers"]), 1e3 * st["step_median_s"], 1e3 * st["step_max_s"]), flush=True)
    return {"path": path, "scheduler": scheduler, "rows": rows}


def latency(a, tmp, key, path, scheduler):
    """Request latency: one local thread at rate r, then it and 4 workers at r."""
    r = 4 * a.base
    rows = []
    print("\n%s, --scheduler %s: request latency (submit -> result), every worker at %.0f rays/s" % (
        path, scheduler, r))
    print("%9s %10s %10s %10s" % ("workers", "median_ms", "p90_ms", "ratio"))
    for count in (1, 5):
        st = run(a.build, tmp, key, path, a.steps, [r] * count, a.rounds, scheduler)
        rows.append(st)
        ratio = st["latency_ms_median"] / rows[0]["latency_ms_median"] if rows[0]["latency_ms_median"] else 0
        print("%9d %10.1f %10.1f %9.2fx" % (count, st["latency_ms_median"], st["latency_ms_p90"], ratio), flush=True)
    return {"path": path, "scheduler": scheduler, "rate": r, "rows": rows}


def walk_latency(a, tmp, key, scheduler):
    """A scripted funhouse walk with one local thread at r, then with it and 4 workers at r, then the
    same with one worker slowed to a quarter and another killed halfway through the walk."""
    xvfb = shutil.which("xvfb-run")
    if not xvfb and not os.environ.get("DISPLAY"):
        print("\nwalk: no display and no xvfb-run, skipped")
        return None
    sys.path.insert(0, os.path.join(SRC, "tests"))
    import test_net_walk  # noqa: E402  (its repeated funhouse script)
    script, frames = test_net_walk.long_script(tmp, 2)
    r = 4 * a.base
    rows = []
    print("\nmirage walk funhouse --camera concave, %d frames, 480x270, --scheduler %s, every worker at %.0f rays/s"
          % (frames, scheduler, r))
    print("%9s %9s %13s %11s %7s %13s" % ("workers", "fps", "regen_frames", "regen_ms", "ratio", "frames_waited"))
    for count, disturbed in ((1, False), (5, False), (5, True)):
        workers = [Worker(a.build, tmp, key, 900 + i, r) for i in range(1, count)]
        stats = os.path.join(tmp, "walk.json")
        args = [os.path.join(a.build, "engine", "app", "mirage"), "walk", "funhouse", "--camera", "concave",
                "--frames", str(frames), "--script", script, "--size", "480x270", "--shading", "unlit",
                "--threads", "1", "--pace", str(r), "--stats", stats]
        if workers:
            args += ["--workers", ",".join(w.address for w in workers), "--key-file", key, "--scheduler", scheduler]
        if xvfb:
            args = [xvfb, "-a", "-s", "-screen 0 1400x900x24"] + args
        def disturb():
            # Halfway through, by the undisturbed walk's length.
            time.sleep(rows[-1]["seconds"] / 2)
            workers[0].proc.send_signal(signal.SIGUSR1)
            workers[1].proc.kill()
        st = run_beside("mirage walk", args, tmp, workers, stats, disturb if disturbed else None)
        st["count"] = count
        st["disturbed"] = disturbed
        # The walk's own traffic, the levels' transfer left out, and scaled to
        # 60 frames/s as if requests followed the frames.
        ws = st.get("workers", [])
        wire = sum(w["bytes_in"] + w["bytes_out"] - w.get("setup_bytes", 0) for w in ws)
        st["wire_mbit_s"] = 8e-6 * wire / st["seconds"] if st["seconds"] > 0 else 0
        st["link_share_60fps_1gbit"] = st["wire_mbit_s"] * 60 / st["fps"] / 1000 if st["fps"] > 0 else 0
        rows.append(st)
        ratio = st["regen_latency_ms_median"] / rows[0]["regen_latency_ms_median"] \
            if rows[0]["regen_latency_ms_median"] else 0
        print("%9s %9.1f %13.1f %11.1f %6.2fx %13d" % ("%d%s" % (count, "*" if disturbed else ""), st["fps"],
                                                    st["regen_latency_frames_median"], st["regen_latency_ms_median"],
                                                    ratio, st["frames_waited"]), flush=True)
    print("(*: one worker slowed to a quarter and another killed halfway through the walk)")
    w = rows[1]
    print("The walk's traffic with 4 workers: %.1f Mbit/s at %.1f frames/s; at 60 frames/s, %.1f %% of a 1 Gbit/s link"
          % (w["wire_mbit_s"], w["fps"], 100 * w["link_share_60fps_1gbit"]))
    return {"scheduler": scheduler, "rate": r, "frames": frames, "rows": rows}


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
    ap.add_argument("--no-extra", dest="extra", action="store_false",
                    help="Table 1 alone (not the delay and latency tables)")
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
    first = a.paths.split(",")[0]
    if a.extra:
        doc["disturbances"] = [disturbances(a, tmp, key, first, s) for s in a.schedulers.split(",")]
        doc["delays"] = [delays(a, tmp, key, first, s) for s in a.schedulers.split(",")]
        doc["latency"] = [latency(a, tmp, key, first, s) for s in a.schedulers.split(",")]
        doc["walk"] = walk_latency(a, tmp, key, "mirage")
        t1 = doc["paths"][0]["rows"][-1]
        print("\nOn the wire (%s, %d workers): %.0f bytes a tile, %.0f a step; a walkthrough at 60 frames/s "
              "would need %.1f %% of a 1 Gbit/s link" % (first, t1["count"], t1["bytes_per_tile"],
                                                       t1["bytes_per_step"], 100 * t1["link_share_60fps_1gbit"]))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
