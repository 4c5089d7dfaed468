#!/usr/bin/env python3
"""The cluster client under faults (DESIGN.md section 5), over loopback.

Workers are slowed to a fixed ray rate (--pace) so that a render lasts a few
seconds and a fault lands in the middle of it; the engine runs with
--threads 0, so its local threads trace only while no worker is connected.
Each case ends with every frame byte-identical to local rendering, the
engine's exit 0 and the surviving workers alive: kill -9 of one of two
workers; SIGSTOP of one (found by silence within about a second); a worker
whose results are garbage (dropped after three); one whose results are
well-formed and wrong (found by a spot check); one whose answers stop
after the handshake; a listed worker started a second after the engine;
every worker killed (local threads finish); a --frames run with a worker
killed between frames. Detection times are printed as TAP diagnostics.

Environment (tests/meson.build): MIRAGE_BIN, MIRAGE_WORKER_BIN, MIRAGE_SOURCE.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mirage_tap import Fail, check, not_ok  # noqa: E402
from test_net import Worker, env  # noqa: E402

LEVEL, CAMERA, SIZE = "funhouse", "concave", "320x180"
PACE = "3000"            # rays per second a worker traces: 40 tiles take a few seconds
TIMEOUT_S = 300
ENGINES = []             # every engine started, killed after its case if still running


class Engine:
    """mirage render in the background, its stderr lines timestamped as they come."""

    def __init__(self, tmp, out, workers, key, extra=()):
        args = [os.environ["MIRAGE_BIN"], "render", LEVEL, "--camera", CAMERA, "--size", SIZE, "--shading", "unlit",
                "-o", out, "--workers", workers, "--key-file", key, "--threads", "0"] + list(extra)
        self.t0 = time.time()
        self.proc = subprocess.Popen(args, cwd=tmp, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True)
        ENGINES.append(self.proc)
        self.lines = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append((time.time(), line.rstrip("\n")))

    def wait_line(self, words, timeout=20):
        """The time the first line holding every word came (None if none within timeout)."""
        end = time.time() + timeout
        while time.time() < end:
            for t, l in list(self.lines):
                if all(w in l for w in words):
                    return t
            time.sleep(0.01)
        return None

    def finish(self):
        rc = self.proc.wait(timeout=TIMEOUT_S)
        self.reader.join(timeout=10)
        check(rc == 0, "the engine exited %d:\n%s" % (rc, "\n".join(l for _, l in self.lines)))
        return time.time() - self.t0


def same(path, want, what):
    check(open(path, "rb").read() == want, "%s differs from local rendering" % what)


def main():
    tmp = tempfile.mkdtemp(prefix="mirage-faults-")
    key = os.path.join(tmp, "key")
    subprocess.run([os.environ["MIRAGE_WORKER_BIN"], "--new-key", key], check=True, capture_output=True)
    local = os.path.join(tmp, "local.png")
    subprocess.run([os.environ["MIRAGE_BIN"], "render", LEVEL, "--camera", CAMERA, "--size", SIZE, "--shading", "unlit",
                    "-o", local, "--threads", "1"], cwd=tmp, env=env(), check=True, capture_output=True)
    want = open(local, "rb").read()
    frames_want = []
    subprocess.run([os.environ["MIRAGE_BIN"], "render", LEVEL, "--camera", CAMERA, "--size", SIZE, "--shading", "unlit",
                    "-o", os.path.join(tmp, "lf_%02d.png"), "--threads", "1", "--frames", "3", "--fps", "4"],
                   cwd=tmp, env=env(), check=True, capture_output=True)
    for i in range(3):
        frames_want.append(open(os.path.join(tmp, "lf_%02d.png" % i), "rb").read())
    cases = [kill_one, stop_one, garbage, wrong, mute, late_start, kill_all, frames_kill]
    print("1..%d" % len(cases))
    serial = [0]
    started = []

    def workers(n, extra=(), envs=None):
        out = []
        for i in range(n):
            serial[0] += 1
            old = dict(os.environ)
            if envs and envs[i]:
                os.environ.update(envs[i])
            try:
                out.append(Worker(tmp, key, 1000 + serial[0], ["--pace", PACE] + list(extra)))
                started.append(out[-1])
            finally:
                os.environ.clear()
                os.environ.update(old)
        return out

    for number, case in enumerate(cases, 1):
        name = case.__doc__.strip()
        try:
            diag = case(tmp, key, want, frames_want, workers)
            print("ok %d - %s%s" % (number, name, "  # " + diag if diag else ""), flush=True)
        except Fail as e:
            not_ok(number, name, str(e))
        except Exception as e:  # a case that went wrong in itself: fail it, go on
            not_ok(number, name, "%s: %s" % (type(e).__name__, e))
        finally:
            # Whatever the case left running (a failed case leaves workers).
            while ENGINES:
                p = ENGINES.pop()
                if p.poll() is None:
                    p.kill()
                    p.wait()
            while started:
                w = started.pop()
                if w.proc.poll() is None:
                    try:
                        w.proc.send_signal(signal.SIGCONT)
                    except OSError:
                        pass
                    w.proc.kill()
                    w.proc.wait()


def stats(out):
    with open(out + ".json") as f:
        return json.load(f)


def kill_one(tmp, key, want, frames_want, workers):
    """kill -9 of one of two workers mid-render: its tiles re-issued, the frame identical, the other alive"""
    ws = workers(2)
    out = os.path.join(tmp, "kill.png")
    e = Engine(tmp, out, ",".join(w.address() for w in ws), key, ["--stats", out + ".json"])
    check(e.wait_line(["ready"]) is not None, "no worker became ready")
    time.sleep(0.8)
    t_fault = time.time()
    ws[0].proc.kill()
    t_seen = e.wait_line([ws[0].address(), "disconnected"])
    took = e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "the engine did not notice the killed worker")
    st = stats(out)
    mine = {w["address"]: w for w in st["workers"]}
    check(mine[ws[1].address()]["tiles"] > 0, "the surviving worker did no tile: %r" % st["workers"])
    check(ws[1].stop() == 0, "the surviving worker did not exit 0 on SIGTERM")
    return "detected %.0f ms after kill -9, %d re-issued, frame in %.1f s" % (
        (t_seen - t_fault) * 1e3, mine[ws[0].address()]["reissued"], took)


def stop_one(tmp, key, want, frames_want, workers):
    """SIGSTOP of one of two workers mid-render: found silent within about a second, the frame identical"""
    ws = workers(2)
    out = os.path.join(tmp, "stop.png")
    e = Engine(tmp, out, ",".join(w.address() for w in ws), key, ["--stats", out + ".json"])
    check(e.wait_line(["ready"]) is not None, "no worker became ready")
    time.sleep(0.8)
    t_fault = time.time()
    ws[0].proc.send_signal(signal.SIGSTOP)
    t_seen = e.wait_line([ws[0].address(), "nothing heard"])
    took = e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "the engine did not notice the stopped worker")
    # 1 s of silence (and up to 250 ms since the last pong) on a quiet
    # machine; the bound leaves room for a loaded one (the figure is printed).
    check(t_seen - t_fault < 2.5, "found %.0f ms after SIGSTOP" % ((t_seen - t_fault) * 1e3))
    ws[0].proc.send_signal(signal.SIGCONT)
    for w in ws:
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    st = stats(out)
    mine = {w["address"]: w for w in st["workers"]}
    return "detected %.0f ms after SIGSTOP, %d re-issued, frame in %.1f s" % (
        (t_seen - t_fault) * 1e3, mine[ws[0].address()]["reissued"], took)


def garbage(tmp, key, want, frames_want, workers):
    """a worker whose results are garbage: each refused, dropped after three, the frame identical"""
    ws = workers(2, envs=[{"MIRAGE_WORKER_FAULT": "garbage"}, None])
    out = os.path.join(tmp, "garbage.png")
    e = Engine(tmp, out, ",".join(w.address() for w in ws), key, ["--stats", out + ".json"])
    t_seen = e.wait_line([ws[0].address(), "3 bad results"])
    e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "the garbage worker was not dropped")
    st = stats(out)
    mine = {w["address"]: w for w in st["workers"]}
    check(mine[ws[0].address()]["bad_results"] >= 3 and mine[ws[0].address()]["tiles"] == 0,
          "the garbage worker's stats: %r" % mine[ws[0].address()])
    for w in ws:
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    return "%d bad results counted" % mine[ws[0].address()]["bad_results"]


def wrong(tmp, key, want, frames_want, workers):
    """a worker whose results are well-formed and wrong from its first tile: a spot check finds it, the frame identical"""
    ws = workers(2, envs=[{"MIRAGE_WORKER_FAULT": "wrong"}, None])
    out = os.path.join(tmp, "wrong.png")
    e = Engine(tmp, out, ",".join(w.address() for w in ws), key, ["--stats", out + ".json"])
    t_seen = e.wait_line([ws[0].address(), "spot check failed"])
    e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "no spot check failed")
    st = stats(out)
    check(st["spot_check_failures"] >= 1 and st["spot_checks"] >= st["spot_check_failures"], "stats: %r" % st)
    for w in ws:
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    return "%d spot checks, %d failed" % (st["spot_checks"], st["spot_check_failures"])


def mute(tmp, key, want, frames_want, workers):
    """a worker whose answers stop after the handshake: let go within about a second, the frame identical"""
    ws = workers(1, envs=[{"MIRAGE_WORKER_FAULT": "mute"}])
    out = os.path.join(tmp, "mute.png")
    e = Engine(tmp, out, ws[0].address(), key)
    t_ready = e.wait_line(["ready"])
    t_seen = e.wait_line([ws[0].address(), "nothing heard"])
    took = e.finish()
    same(out, want, "the frame")
    check(t_ready is not None and t_seen is not None, "the mute worker was not let go")
    check(ws[0].stop() == 0, "the worker did not exit 0 on SIGTERM")
    return "let go %.0f ms after it was ready, frame in %.1f s" % ((t_seen - t_ready) * 1e3, took)


def late_start(tmp, key, want, frames_want, workers):
    """a listed worker started a second after the engine: picked up (retries every second at most), it does tiles"""
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    out = os.path.join(tmp, "late.png")
    e = Engine(tmp, out, "127.0.0.1:%d" % port, key, ["--stats", out + ".json"])
    time.sleep(1.0)
    ws = workers(1, ["--listen", "127.0.0.1:%d" % port])
    t_start = time.time()
    t_ready = e.wait_line(["127.0.0.1:%d" % port, "ready"])
    e.finish()
    same(out, want, "the frame")
    check(t_ready is not None and t_ready - t_start < 3.0, "picked up %s after it started" % (
        "never" if t_ready is None else "%.0f ms" % ((t_ready - t_start) * 1e3)))
    st = stats(out)
    check(st["workers"][0]["tiles"] > 0, "the late worker did no tile: %r" % st["workers"])
    check(ws[0].stop() == 0, "the worker did not exit 0 on SIGTERM")
    return "ready %.0f ms after it started" % ((t_ready - t_start) * 1e3)


def kill_all(tmp, key, want, frames_want, workers):
    """every worker killed mid-render: the local threads finish the frame, identical"""
    ws = workers(2)
    out = os.path.join(tmp, "all.png")
    e = Engine(tmp, out, ",".join(w.address() for w in ws), key, ["--stats", out + ".json"])
    check(e.wait_line(["ready"]) is not None, "no worker became ready")
    time.sleep(0.8)
    for w in ws:
        w.proc.kill()
    took = e.finish()
    same(out, want, "the frame")
    st = stats(out)
    check(st["local_tiles"] > 0, "no tile was traced locally: %r" % st)
    return "%d tiles local, frame in %.1f s" % (st["local_tiles"], took)


def frames_kill(tmp, key, want, frames_want, workers):
    """a --frames run with a worker killed between frames: every frame identical"""
    ws = workers(2)
    pattern = os.path.join(tmp, "nf_%02d.png")
    e = Engine(tmp, pattern, ",".join(w.address() for w in ws), key, ["--frames", "3", "--fps", "4"])
    first = os.path.join(tmp, "nf_00.png")
    end = time.time() + 60
    while not os.path.exists(first) and time.time() < end:
        time.sleep(0.02)
    ws[0].proc.kill()
    e.finish()
    for i in range(3):
        same(pattern % i, frames_want[i], "frame %d" % i)
    check(ws[1].stop() == 0, "the surviving worker did not exit 0 on SIGTERM")
    return ""


if __name__ == "__main__":
    main()
