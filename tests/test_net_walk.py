#!/usr/bin/env python3
"""The walkthrough with workers (DESIGN.md section 5), under Xvfb on lavapipe.

A scripted funhouse walk (tests/data/walk/funhouse.script, its motion
repeated so that the eye never stops) with --workers: three mirage-worker
daemons on loopback (--threads 1, --pace so that they always hold tiles),
unlit (lit tiles with shadows stay local). The walk runs until the test has
done with it, then gets SIGTERM (SDL makes it a quit, as closing the window
does) and writes its --stats.

1. No faults: no frame waits (frames_waited 0), every worker did tiles;
   vobj_gap_max_ms, the longest time between two frames that landed
   virtual-object results, is the baseline.
2. Workers join (one listed and started a second after the others are
   ready), die (kill -9), hang (SIGSTOP, SIGCONT two seconds later) and come
   back (the killed one restarted on its port; the stopped one reconnects):
   still no frame waits, the workers did tiles, the killed and the stopped
   one were noticed and each came back ready, the walk exits 0 and the
   workers alive at the end exit 0 on SIGTERM. The detection times, the
   tiles re-issued (whatever was in flight at the fault: maybe none, in a
   walk) and the longest gap against the baseline are printed as TAP
   diagnostics.
3. The F1 overlay with ten workers listed (three running): its screenshot
   has 17 lines of text (7, the workers' line, 8 workers, "and 2 more").

In a sanitizer build (MIRAGE_QUICK=1) the walks are shorter and the
bounds wider. Without a display (tests/meson.build runs it under xvfb-run)
the test skips locally and fails in CI.

Environment (tests/meson.build): MIRAGE_BIN, MIRAGE_WORKER_BIN, MIRAGE_SOURCE.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_png  # noqa: E402
from mirage_tap import Fail, check, not_ok, slowdown  # noqa: E402
from test_net import Worker, env  # noqa: E402

QUICK = os.environ.get("MIRAGE_QUICK") == "1"
SIZE = "480x270"
PACE = "20000"           # rays per second a worker traces (the walk has them all: --threads 0)
PERIOD = 120             # the funhouse script's length in steps
TEXT = bytes((255, 255, 207))  # the overlay's text colour (255, 255, 160) through the sRGB swapchain
WALKS = []               # every walk started, killed after its case if still running
WORKERS = []             # every worker started, likewise


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def long_script(tmp, repeats):
    """funhouse.script with its motion repeated: F1 once, then the same keys and mouse every PERIOD steps."""
    src = os.path.join(os.environ["MIRAGE_SOURCE"], "tests", "data", "walk", "funhouse.script")
    events = []
    for line in open(src):
        line = line.split("#")[0].strip()
        if line:
            frame, rest = line.split(None, 1)
            events.append((int(frame), rest))
    out = ["0 tap F1"]
    for k in range(repeats):
        out += ["%d %s" % (f + k * PERIOD, rest) for f, rest in events if rest != "tap F1"]
    path = os.path.join(tmp, "funhouse-long.script")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")
    return path, repeats * PERIOD


class Walk:
    """mirage walk in the background on the test's display, its stderr lines timestamped as they come."""

    def __init__(self, tmp, name, workers, key, script, frames, size=SIZE, extra=()):
        self.stats = os.path.join(tmp, name + ".json")
        args = [os.environ["MIRAGE_BIN"], "walk", "funhouse", "--camera", "concave", "--frames", str(frames),
                "--script", script, "--size", size, "--shading", "unlit", "--threads", "0", "--stats", self.stats,
                "--screenshot-dir", tmp, "--workers", workers, "--key-file", key] + list(extra)
        e = env()
        e["MIRAGE_VALIDATION"] = "1"
        self.t0 = time.time()
        self.proc = subprocess.Popen(args, cwd=tmp, env=e, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True)
        WALKS.append(self.proc)
        self.lines = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append((time.time(), line.rstrip("\n")))

    def wait_line(self, words, timeout=20, after=0.0, nth=1):
        """The time the nth line after `after` holding every word came (None if none within timeout)."""
        end = time.time() + timeout
        while time.time() < end:
            hits = [t for t, l in list(self.lines) if t >= after and all(w in l for w in words)]
            if len(hits) >= nth:
                return hits[nth - 1]
            if self.proc.poll() is not None:
                time.sleep(0.2)
                hits = [t for t, l in list(self.lines) if t >= after and all(w in l for w in words)]
                return hits[nth - 1] if len(hits) >= nth else None
            time.sleep(0.01)
        return None

    def finish(self, timeout=120, quit=True):
        """SIGTERM (a quit) unless it ends by itself, then its exit status checked and its --stats read."""
        if quit and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        rc = self.proc.wait(timeout=timeout)
        self.reader.join(timeout=10)
        check(rc == 0, "the walk exited %d:\n%s" % (rc, "\n".join(l for _, l in self.lines[-40:])))
        check(os.path.exists(self.stats), "the walk wrote no --stats")
        with open(self.stats) as f:
            st = json.load(f)
        check(st["validation_layer"] and st["validation_messages"] == 0,
              "validation: layer %s, %d messages" % (st["validation_layer"], st["validation_messages"]))
        return st

    def text(self):
        return "\n".join(l for _, l in self.lines)


def start_worker(tmp, key, serial, port=None):
    extra = ["--pace", PACE] + (["--listen", "127.0.0.1:%d" % port] if port else [])
    w = Worker(tmp, key, serial, extra)
    WORKERS.append(w)
    return w


def no_faults(tmp, key, script, frames, base):
    """a walk with three workers and no faults: no frame waits, every worker did tiles"""
    ws = [start_worker(tmp, key, 100 + i) for i in range(3)]
    walk = Walk(tmp, "calm", ",".join(w.address() for w in ws), key, script, frames)
    for w in ws:
        check(walk.wait_line([w.address(), "ready"]) is not None, "%s never became ready" % w.address())
    time.sleep(4.0 if QUICK else 8.0)
    st = walk.finish()
    check(st["frames_waited"] == 0, "%d frames waited (%.1f ms)" % (st["frames_waited"], st["wait_ms"]))
    tiles = {x["address"]: x["tiles"] for x in st["workers"]}
    check(all(t > 0 for t in tiles.values()), "a worker did no tile: %r" % tiles)
    # Live regeneration: measured 22-34 results plain, 11 under the sanitizers.
    check(st["regen_results"] >= (4 if QUICK else 8), "only %d frames landed results" % st["regen_results"])
    for w in ws:
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    base["gap"] = st["vobj_gap_max_ms"]
    return "%d frames, %d landed results, longest gap between them %.0f ms, tiles %s, local %d" % (
        st["frames"], st["regen_results"], st["vobj_gap_max_ms"], sorted(tiles.values()), st["local_tiles"])


def faults(tmp, key, script, frames, base):
    """a walk while workers join, die (kill -9), hang (SIGSTOP, SIGCONT) and come back: no frame waits, each noticed and back"""
    a, b = start_worker(tmp, key, 200), start_worker(tmp, key, 201)
    a_port, c_port = a.port, free_port()
    addr_a, addr_b, addr_c = a.address(), b.address(), "127.0.0.1:%d" % c_port
    walk = Walk(tmp, "faults", ",".join((addr_a, addr_b, addr_c)), key, script, frames)
    for x in (addr_a, addr_b):
        check(walk.wait_line([x, "ready"]) is not None, "%s never became ready" % x)
    # Joins: listed from the start, started a second later.
    time.sleep(1.0)
    c = start_worker(tmp, key, 202, c_port)
    t_c = time.time()
    t_c_ready = walk.wait_line([addr_c, "ready"], after=t_c)
    check(t_c_ready is not None, "the worker started late was never ready")
    # Dies.
    time.sleep(1.5)
    t_kill = time.time()
    a.proc.kill()
    a.proc.wait()
    t_kill_seen = walk.wait_line([addr_a, "disconnected"], after=t_kill)
    check(t_kill_seen is not None, "the engine did not notice the killed worker")
    # Hangs, and goes on two seconds later.
    time.sleep(1.0)
    t_stop = time.time()
    b.proc.send_signal(signal.SIGSTOP)
    t_stop_seen = walk.wait_line([addr_b, "nothing heard"], after=t_stop)
    check(t_stop_seen is not None, "the engine did not notice the stopped worker")
    time.sleep(max(0.0, t_stop + 2.0 - time.time()))
    t_cont = time.time()
    b.proc.send_signal(signal.SIGCONT)
    # Comes back: the killed one restarted on its port.
    a2 = start_worker(tmp, key, 203, a_port)
    t_a2 = time.time()
    t_a_back = walk.wait_line([addr_a, "ready"], after=t_a2)
    t_b_back = walk.wait_line([addr_b, "ready"], after=t_cont)
    check(t_a_back is not None, "the killed worker, restarted on its port, was never ready again")
    check(t_b_back is not None, "the stopped worker was never ready again after SIGCONT")
    time.sleep(1.5 if QUICK else 3.0)  # tiles for the ones back
    st = walk.finish()
    check(st["frames_waited"] == 0, "%d frames waited (%.1f ms)" % (st["frames_waited"], st["wait_ms"]))
    mine = {x["address"]: x for x in st["workers"]}
    check(all(mine[x]["tiles"] > 0 for x in (addr_a, addr_b, addr_c)), "a worker did no tile: %r" % st["workers"])
    # Printed, not asserted: a fault re-issues the tiles in flight, and in a
    # walk a worker may be between tiles at that instant (the engine's frames
    # set the pace of requests; under the sanitizers they come slowly).
    # net_faults asserts re-issue where the workers are busy by construction.
    re_a, re_b = mine[addr_a]["reissued"], mine[addr_b]["reissued"]
    # 1 s of silence and up to 250 ms since the last pong (the timers), and
    # the work of noticing, stretched as this run is (mirage_tap.slowdown).
    stop_ms = (t_stop_seen - t_stop) * 1e3
    check(stop_ms < 1250 + 1250 * slowdown(), "the stopped worker was found %.0f ms after SIGSTOP (slowdown %.1f)" %
          (stop_ms, slowdown()))
    for w in (a2, b, c):
        check(w.proc.poll() is None, "a worker alive at the end has exited: %s" % open(w.log).read())
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    return ("%d frames; joined: ready %.0f ms after it started; kill -9 seen in %.0f ms, %d re-issued; SIGSTOP seen in "
            "%.0f ms, %d re-issued; back ready %.0f ms (restarted) and %.0f ms (SIGCONT) later; longest gap between "
            "landed results %.0f ms, ending at %.1f s (kill -9 at %.1f s, SIGSTOP at %.1f s of the walk's process), "
            "without faults %.0f ms" % (
                st["frames"], (t_c_ready - t_c) * 1e3, (t_kill_seen - t_kill) * 1e3, re_a, stop_ms, re_b,
                (t_a_back - t_a2) * 1e3, (t_b_back - t_cont) * 1e3, st["vobj_gap_max_ms"], st["vobj_gap_max_at_s"],
                t_kill - walk.t0, t_stop - walk.t0, base.get("gap", float("nan"))))


def text_lines(path):
    """The bands of rows holding the overlay's text colour: its lines."""
    w, h, bpp, data = mirage_png.decode(path)
    rows = [y for y in range(h) if any(data[(y * w + x) * bpp:(y * w + x) * bpp + 3] == TEXT for x in range(w // 2))]
    bands, prev = 0, None
    for y in rows:
        if prev is None or y > prev + 2:
            bands += 1
        prev = y
    return bands


def overlay(tmp, key, script, frames, base):
    """the F1 overlay lists the workers: the share line, 8 of the 10 listed, then "and 2 more" (17 lines)"""
    ws = [start_worker(tmp, key, 300 + i) for i in range(3)]
    dead = ["127.0.0.1:%d" % free_port() for _ in range(7)]
    shot = os.path.join(tmp, "overlay.script")
    with open(shot, "w") as f:
        f.write("0 tap F1\n1 key A down\n14 key A up\n20 tap F12\n")
    before = set(os.listdir(tmp))
    walk = Walk(tmp, "overlay", ",".join([w.address() for w in ws] + dead), key, shot, 22, size="1280x720",
                extra=["--anisotropy", "1"])
    st = walk.finish(timeout=300, quit=False)
    shots = sorted(f for f in set(os.listdir(tmp)) - before if f.startswith("mirage-") and f.endswith(".png"))
    check(len(shots) == 1, "screenshots: %r" % shots)
    n = text_lines(os.path.join(tmp, shots[0]))
    check(n == 7 + 1 + 8 + 1, "the overlay has %d lines of text, not 17 (%s)" % (n, shots[0]))
    for w in ws:
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    return "%d lines of text, %d frames" % (n, st["frames"])


def main():
    if not os.environ.get("DISPLAY"):
        if os.environ.get("CI", "") not in ("", "0"):
            print("1..1\nnot ok 1 - no display (xvfb-run missing?): a failure in CI")
            return 1
        print("1..0 # SKIP no display (tests/meson.build runs this under xvfb-run)")
        return 0
    # Time bounds stretch by this, measured before any case runs beside it.
    print("# slowdown %.2f (mirage_tap.slowdown)" % slowdown(), flush=True)
    tmp = tempfile.mkdtemp(prefix="mirage-net-walk-")
    key = os.path.join(tmp, "key")
    subprocess.run([os.environ["MIRAGE_WORKER_BIN"], "--new-key", key], check=True, capture_output=True)
    script, frames = long_script(tmp, 100)  # ended by SIGTERM long before its 12000 steps
    cases = [no_faults, faults, overlay]
    print("1..%d" % len(cases), flush=True)
    base = {}
    failed = 0
    for number, case in enumerate(cases, 1):
        name = case.__doc__.strip()
        try:
            diag = case(tmp, key, script, frames, base)
            print("ok %d - %s%s" % (number, name, "  # " + diag if diag else ""), flush=True)
        except Fail as e:
            failed += 1
            not_ok(number, name, str(e))
        except Exception as e:  # a case that went wrong in itself: fail it, go on
            failed += 1
            not_ok(number, name, "%s: %s" % (type(e).__name__, e))
        finally:
            while WALKS:
                p = WALKS.pop()
                if p.poll() is None:
                    p.kill()
                    p.wait()
            while WORKERS:
                w = WORKERS.pop()
                if w.proc.poll() is None:
                    try:
                        w.proc.send_signal(signal.SIGCONT)
                    except OSError:
                        pass
                    w.proc.kill()
                    w.proc.wait()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
