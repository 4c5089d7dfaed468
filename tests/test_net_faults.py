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
killed between frames; behind a TCP proxy of the test's, a worker cut off
(nothing forwarded either way, the sockets left open: a pulled cable, found
by silence within about a second) and one cut off partway through a tile
result by a connection reset (found at once, its tiles re-issued, the
daemon alive); fake workers of the test's that answer a plain BUSY, a plain
ERROR AUTH, a malformed HELLO, a HELLO and a proof without the key, and a
frame length too long for a handshake, each tried again with a growing
back-off (not given up, not in a hot loop, one log line each), beside a
real worker of another kernel given up once authenticated. Detection times
are printed as TAP diagnostics.

Environment (tests/meson.build): MIRAGE_BIN, MIRAGE_WORKER_BIN, MIRAGE_SOURCE.
"""
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mirage_tap import Fail, check, not_ok, slowdown  # noqa: E402
from test_net import Worker, env  # noqa: E402

LEVEL, CAMERA, SIZE = "funhouse", "concave", "320x180"
PACE = "3000"            # rays per second a worker traces: 40 tiles take a few seconds
TIMEOUT_S = 300
ENGINES = []             # every engine started, killed after its case if still running
PROXIES = []             # every proxy started, stopped after its case
MAGIC = 0x4752494D       # "MIRG", net_proto.h
NET_HELLO, NET_AUTH, NET_ERROR = 1, 2, 3
NET_ERR_AUTH, NET_ERR_BUSY = 3, 5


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


class Loopback:
    """A listening socket on 127.0.0.1, port 0, served by the subclass's _run
    on a thread of its own; stopped after its case (PROXIES)."""

    def __init__(self, timeout=None):
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(16)
        self.listener.settimeout(timeout)
        self.port = self.listener.getsockname()[1]
        self.done = False

    def start(self):
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        PROXIES.append(self)

    def address(self):
        return "127.0.0.1:%d" % self.port

    def stop(self):
        self.done = True
        self.thread.join(timeout=5)
        self.listener.close()


class Proxy(Loopback):
    """A TCP proxy on 127.0.0.1 between the engine and a worker, on a thread
    of its own. cut(): from then on nothing is forwarded either way, on any
    connection old or new, and every socket stays open (a pulled cable).
    reset_after(n): once more than n bytes have come from the worker, the
    next large chunk from it (a piece of a tile result: the frames are
    encrypted, so it is cut by size) is forwarded in part, then the engine's
    socket is closed with SO_LINGER {1, 0} (the engine sees an RST: its log
    says "connection reset by peer", or "closed by the peer N bytes into a
    frame" when a write of its own met the reset first) and the worker's
    normally; later connections are forwarded whole."""

    def __init__(self, worker_port):
        super().__init__()
        self.worker_port = worker_port
        self.pairs = {}          # socket -> (its peer, True for the worker's side)
        self.held = []           # sockets accepted after the cut, never read
        self.cut_at = self.reset_at = self.reset_limit = None
        self.from_worker = 0
        self.start()

    def cut(self):
        self.cut_at = time.time()

    def reset_after(self, n):
        self.reset_limit = n

    def stop(self):
        super().stop()
        for s in list(self.pairs) + self.held:
            s.close()
        self.pairs.clear()

    def _drop(self, s):
        peer, _ = self.pairs.pop(s, (None, None))
        self.pairs.pop(peer, None)
        for x in (s, peer):
            if x:
                x.close()

    def _run(self):
        while not self.done:
            watch = [self.listener] + ([] if self.cut_at else list(self.pairs))
            ready, _, _ = select.select(watch, [], [], 0.02)
            for s in ready:
                if s is self.listener:
                    engine, _ = self.listener.accept()
                    if self.cut_at:
                        self.held.append(engine)
                        continue
                    worker = socket.create_connection(("127.0.0.1", self.worker_port))
                    self.pairs[engine] = (worker, False)
                    self.pairs[worker] = (engine, True)
                    continue
                if s not in self.pairs or self.cut_at:
                    continue
                peer, from_worker = self.pairs[s]
                try:
                    data = s.recv(1 << 16)
                except OSError:
                    data = b""
                if not data:
                    self._drop(s)
                    continue
                if (from_worker and self.reset_limit is not None and self.reset_at is None and
                        self.from_worker > self.reset_limit and len(data) >= 1024):
                    peer.sendall(data[:len(data) // 2])
                    peer.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                    self.reset_at = time.time()
                    self._drop(s)
                    continue
                if from_worker:
                    self.from_worker += len(data)
                try:
                    peer.sendall(data)
                except OSError:
                    self._drop(s)


def frame(ftype, payload):
    """A plain frame: length, header (magic, version 1.0, type, id 0), payload."""
    body = struct.pack("<IBBHQ", MAGIC, 1, 0, ftype, 0) + payload
    return struct.pack("<I", len(body)) + body


def text(s):
    b = s.encode()
    return struct.pack("<H", len(b)) + b


def error_frame(code, msg):
    return frame(NET_ERROR, struct.pack("<I", code) + text(msg))


def hello_without_key():
    """A well-formed worker HELLO of another kernel, and an AUTH no key made."""
    kernel = struct.pack("<II", 99, 1) + text("0.0.0") + text("none") + text("sse2") + struct.pack("<Q", 0)
    hello = bytes([1]) + os.urandom(64) + kernel + struct.pack("<I", 1) + text("fake")
    return frame(NET_HELLO, hello) + frame(NET_AUTH, os.urandom(56))


class FakeWorker(Loopback):
    """A TCP server on 127.0.0.1 that answers every connection with the same
    bytes (after the engine's hello has come), then closes its side and
    waits for the engine to close; accepted: each connection's time."""

    def __init__(self, answer, close=True):
        super().__init__(timeout=0.05)
        self.answer, self.close = answer, close
        self.accepted = []
        self.start()

    def _run(self):
        while not self.done:
            try:
                s, _ = self.listener.accept()
            except socket.timeout:
                continue
            self.accepted.append(time.time())
            threading.Thread(target=self._serve, args=(s,), daemon=True).start()

    def _serve(self, s):
        try:
            s.settimeout(5)
            s.recv(4096)  # the engine's hello
            s.sendall(self.answer)
            if self.close:
                s.shutdown(socket.SHUT_WR)
            while s.recv(4096):
                pass
        except OSError:
            pass
        finally:
            s.close()


def same(path, want, what):
    check(open(path, "rb").read() == want, "%s differs from local rendering" % what)


def main():
    # Time bounds stretch by this, measured before any case runs beside it.
    print("# slowdown %.2f (mirage_tap.slowdown)" % slowdown(), flush=True)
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
    cases = [kill_one, stop_one, garbage, wrong, mute, late_start, kill_all, frames_kill, cut_off, reset_mid_result,
             fake_workers]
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
            while PROXIES:
                PROXIES.pop().stop()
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
    # 1 s of silence and up to 250 ms since the last pong (the timers), and
    # the work of noticing, stretched as this run is (mirage_tap.slowdown).
    check(t_seen - t_fault < 1.25 + 1.25 * slowdown(), "found %.0f ms after SIGSTOP (slowdown %.1f)" % (
        (t_seen - t_fault) * 1e3, slowdown()))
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


def log_line(worker, word, timeout=20):
    """The time a line holding word first showed in a worker's log (None if none within timeout)."""
    end = time.time() + timeout
    while time.time() < end:
        with open(worker.log) as f:
            if any(word in l for l in f):
                return time.time()
        time.sleep(0.01)
    return None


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
    t_conn = log_line(ws[0], "connected")
    t_ready = e.wait_line(["127.0.0.1:%d" % port, "ready"])
    e.finish()
    same(out, want, "the frame")
    # The engine's next try comes within its back-off's cap (1 s for a worker
    # that could not be reached) and the work of a connect, stretched as this
    # run is; becoming ready (the level sent and loaded there) takes what it
    # takes, and is not bounded (ThreadSanitizer's load once took 4.4 s).
    check(t_conn is not None and t_conn - t_start < 1.0 + 0.5 * slowdown(), "connected to %s after it started "
          "(slowdown %.1f)" % ("never" if t_conn is None else "%.0f ms" % ((t_conn - t_start) * 1e3), slowdown()))
    check(t_ready is not None, "the late worker never became ready")
    st = stats(out)
    check(st["workers"][0]["tiles"] > 0, "the late worker did no tile: %r" % st["workers"])
    check(ws[0].stop() == 0, "the worker did not exit 0 on SIGTERM")
    return "connected %.0f ms and ready %.0f ms after it started" % ((t_conn - t_start) * 1e3, (t_ready - t_start) * 1e3)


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


def cut_off(tmp, key, want, frames_want, workers):
    """a worker cut off behind a proxy (nothing forwarded either way, sockets open): found within about a second, the frame identical"""
    ws = workers(2)
    proxy = Proxy(ws[0].port)
    out = os.path.join(tmp, "cut.png")
    e = Engine(tmp, out, ",".join((proxy.address(), ws[1].address())), key, ["--stats", out + ".json"])
    check(e.wait_line([proxy.address(), "ready"]) is not None, "the worker behind the proxy never became ready")
    time.sleep(0.8)
    proxy.cut()
    t_seen = e.wait_line([proxy.address(), "nothing heard"])
    took = e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "the engine did not notice the cut")
    # The client's 1 s of silence (pings every 250 ms); room for a loaded machine.
    check(t_seen - proxy.cut_at < 1.25 + 1.25 * slowdown(), "found %.0f ms after the cut (slowdown %.1f)" % (
        (t_seen - proxy.cut_at) * 1e3, slowdown()))
    st = stats(out)
    mine = {w["address"]: w for w in st["workers"]}
    check(mine[ws[1].address()]["tiles"] > 0, "the other worker did no tile: %r" % st["workers"])
    for w in ws:
        check(w.proc.poll() is None, "a worker exited: %s" % open(w.log).read())
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    return "detected %.0f ms after the cut, %d re-issued, frame in %.1f s" % (
        (t_seen - proxy.cut_at) * 1e3, mine[proxy.address()]["reissued"], took)


def reset_mid_result(tmp, key, want, frames_want, workers):
    """a worker cut off partway through a tile result by a connection reset: found at once, its tiles re-issued, the frame identical, the daemon alive"""
    ws = workers(2)
    proxy = Proxy(ws[0].port)
    proxy.reset_after(64 * 1024)
    out = os.path.join(tmp, "reset.png")
    e = Engine(tmp, out, ",".join((proxy.address(), ws[1].address())), key, ["--stats", out + ".json"])
    check(e.wait_line([proxy.address(), "ready"]) is not None, "the worker behind the proxy never became ready")
    end = time.time() + 60
    while proxy.reset_at is None and time.time() < end and e.proc.poll() is None:
        time.sleep(0.01)
    check(proxy.reset_at is not None, "64 KiB never came from the worker (%d bytes)" % proxy.from_worker)
    t_seen = e.wait_line([proxy.address(), "disconnected"])
    took = e.finish()
    same(out, want, "the frame")
    check(t_seen is not None, "the engine did not notice the reset")
    check(t_seen - proxy.reset_at < 0.5 * slowdown(), "found %.0f ms after the reset (slowdown %.1f)" % (
        (t_seen - proxy.reset_at) * 1e3, slowdown()))
    line = [l for t, l in e.lines if proxy.address() in l and "disconnected" in l][0]
    st = stats(out)
    mine = {w["address"]: w for w in st["workers"]}
    check(mine[proxy.address()]["reissued"] > 0, "no tile was re-issued: %r" % mine[proxy.address()])
    for w in ws:
        check(w.proc.poll() is None, "a worker exited: %s" % open(w.log).read())
        check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
    back = [t for t, l in e.lines if t > t_seen and proxy.address() in l and "ready" in l]
    return "detected %.1f ms after the reset (%s), %d re-issued, %s, frame in %.1f s" % (
        (t_seen - proxy.reset_at) * 1e3, line.split("disconnected: ")[-1], mine[proxy.address()]["reissued"],
        "ready again %.0f ms later" % ((back[0] - t_seen) * 1e3) if back else "not back before the frame was done",
        took)



def fake_workers(tmp, key, want, frames_want, workers):
    """peers without the key (a plain BUSY, a plain ERROR AUTH, a malformed HELLO, a HELLO and proof without the key, a length too long for a handshake) are retried with a back-off, one line each; a worker of another kernel is given up once authenticated"""
    fakes = {
        "busy": (FakeWorker(error_frame(NET_ERR_BUSY, "too many engines (--max-conns 16)")), "busy: too many engines", 0.2),
        "auth": (FakeWorker(error_frame(NET_ERR_AUTH, "wrong key (the engine's proof of the key fails)")),
                 "refused: wrong key", 0.8),
        "hello": (FakeWorker(frame(NET_HELLO, bytes([1]) + b"short")), "hello: payload short", 0.8),
        "keyless": (FakeWorker(hello_without_key(), close=False), "wrong key", 0.8),
        "long": (FakeWorker(struct.pack("<I", 5000), close=False), "frame length 5000 before the handshake ended", 0.8),
    }
    other = workers(1, envs=[{"MIRAGE_WORKER_FAULT": "kernel"}])[0]
    out = os.path.join(tmp, "fakes.png")
    addresses = [f.address() for f, _, _ in fakes.values()] + [other.address()]
    e = Engine(tmp, out, ",".join(addresses), key, ["--stats", out + ".json"])
    took = e.finish()  # waits for its workers (5 s), which never come, then renders here
    same(out, want, "the frame")
    diag = []
    for name, (fake, says, first) in fakes.items():
        t = fake.accepted
        gaps = [b - a for a, b in zip(t, t[1:])]
        lines = [l for _, l in e.lines if fake.address() in l]
        diag.append("%s %d connections, gaps %s" % (name, len(t), "/".join("%.2f" % g for g in gaps)))
        # Tried again, spaced by the back-off (at least its first wait), not in a hot loop, and said once.
        check(len(t) >= 2, "%s: %d connection(s): the engine gave it up (%s)" % (name, len(t), lines))
        check(min(gaps) >= first, "%s: connections %.3f s apart, the back-off starts at %.2f s" % (name, min(gaps), first))
        check(len(t) <= 2 + took / first, "%s: %d connections in %.1f s" % (name, len(t), took))
        check(len(lines) == 1 and says in lines[0], "%s: the engine's lines about it: %r" % (name, lines))
    st = {w["address"]: w["state"] for w in stats(out)["workers"]}
    check(st[other.address()] == "refused", "the other kernel's worker is %r, not refused" % st[other.address()])
    check(all(st[f.address()] != "refused" for f, _, _ in fakes.values()), "a fake worker shows as refused: %r" % st)
    refused = [l for _, l in e.lines if other.address() in l]
    check(len(refused) == 1 and "refused: kernels differ" in refused[0], "about the other kernel: %r" % refused)
    connected = open(other.log).read().count(" connected")
    check(connected == 1, "the other kernel's worker was connected to %d times" % connected)
    check(other.stop() == 0, "the worker did not exit 0 on SIGTERM")
    return "; ".join(diag) + ", frame in %.1f s" % took


if __name__ == "__main__":
    main()
