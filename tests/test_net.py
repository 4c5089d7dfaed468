#!/usr/bin/env python3
"""The cluster on the healthy path (DESIGN.md section 5), over loopback.

Starts 1, 2 and 4 mirage-worker daemons, each in an empty directory of its
own (so each is sent the level), renders shipped curved cameras with
`mirage render --workers ... --threads 0` (local threads only while no
worker is connected) and with a local thread beside the workers, and checks
that the PNGs are byte-identical to local rendering and that --stats shows
every worker did tiles. Unlit, and lit with --shadows off: lit frames with
shadows take their lights from the shadow classification, which stays on
the engine's machine (its tiles are traced locally). Every shipped curved
camera goes through 4 workers with a local thread beside them (remote and
local tiles in one frame: the configuration that meets most); the other
configurations render FEW_CAMERAS, a funhouse and an atrium camera.

Also: the scheduler benchmark's quick configuration (mirage-bench-cluster:
2 paced workers and a paced local thread, both schedulers, then one worker
killed halfway), whose results must be those of one local thread alone;
mirage-worker's command line; two engines at once on one worker;
--cache-dir keeping a level across runs; --cache-mb dropping the least
recently used level; a worker that answers after the tile deadline;
workers of different speeds and latencies; a worker that is not running.

In a sanitizer build (MIRAGE_QUICK=1) one camera per case; under
ThreadSanitizer (MIRAGE_TSAN=1) of the worker counts only 4 workers with a
local thread beside them.

Environment (tests/meson.build): MIRAGE_BIN, MIRAGE_WORKER_BIN, MIRAGE_BENCH_CLUSTER_BIN,
MIRAGE_SOURCE.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mirage_tap import Fail, check, not_ok, slowdown  # noqa: E402

TIMEOUT_S = 300
CAMERAS = [("funhouse", c) for c in ("convex", "concave", "focus", "wavy", "grazing", "entrance")] + \
          [("atrium", c) for c in ("glass_wall", "glass_grazing", "sphere", "water", "water_grazing", "mirror_glass")] + \
          [("cornell-sphere", "front")]
FEW_CAMERAS = [("funhouse", "concave"), ("atrium", "sphere")]
SIZE = "320x180"


def env():
    e = dict(os.environ)
    e.setdefault("VK_ICD_FILENAMES", "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
    return e


class Worker:
    """A mirage-worker on 127.0.0.1, port 0, in an empty directory of its own."""

    def __init__(self, root, key, n, extra=()):
        self.dir = os.path.join(root, "worker%d" % n)
        os.mkdir(self.dir)
        self.log = os.path.join(self.dir, "log")
        ready = os.path.join(self.dir, "port")
        with open(self.log, "w") as log:
            self.proc = subprocess.Popen([os.environ["MIRAGE_WORKER_BIN"], "--listen", "127.0.0.1:0", "--key-file", key,
                                          "--threads", "1", "--ready-file", ready] + list(extra),
                                         cwd=self.dir, stdout=subprocess.DEVNULL, stderr=log, env=env())
        for _ in range(200):
            if os.path.exists(ready) and open(ready).read().strip():
                self.port = int(open(ready).read())
                return
            if self.proc.poll() is not None:
                raise Fail("mirage-worker exited %s at start: %s" % (self.proc.returncode, open(self.log).read()))
            time.sleep(0.05)
        raise Fail("mirage-worker did not start listening in 10 s")

    def address(self):
        return "127.0.0.1:%d" % self.port

    def stop(self):
        """SIGTERM: bye to every engine, exit 0."""
        self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise Fail("mirage-worker did not exit within 20 s of SIGTERM")
        return rc


def kill_left(workers):
    """kill -9 the workers a failed case left running."""
    for w in workers:
        if w.proc.poll() is None:
            w.proc.kill()


def render(tmp, level, camera, shading, out, extra):
    args = [os.environ["MIRAGE_BIN"], "render", level, "--camera", camera, "--size", SIZE, "--shading", shading,
            "-o", out, "--stats", out + ".json"]
    if shading == "lit":
        args += ["--shadows", "off"]
    p = subprocess.run(args + extra, cwd=tmp, env=env(), capture_output=True, text=True, timeout=TIMEOUT_S)
    if p.returncode != 0:
        raise Fail("%s -> exit %d: %s" % (" ".join(args + extra), p.returncode, p.stderr.strip()))
    with open(out + ".json") as f:
        return json.load(f)


def main():
    quick = os.environ.get("MIRAGE_QUICK") == "1"
    cameras = CAMERAS[1:2] if quick else CAMERAS
    shadings = ["unlit"] if quick else ["unlit", "lit"]
    counts = [1, 4] if quick else [1, 2, 4]
    tsan = os.environ.get("MIRAGE_TSAN") == "1"
    # Time bounds stretch by this, measured before any case runs beside it.
    print("# slowdown %.2f (mirage_tap.slowdown)" % slowdown(), flush=True)
    tmp = tempfile.mkdtemp(prefix="mirage-net-")
    key = os.path.join(tmp, "key")
    subprocess.run([os.environ["MIRAGE_WORKER_BIN"], "--new-key", key], check=True, capture_output=True)
    cases = [(n, threads) for n in counts for threads in ("0", "1")]
    if tsan:  # ThreadSanitizer: the configuration of the most threads (tests/meson.build)
        cases = [(counts[-1], "1")]
    print("1..%d" % (len(cases) + 9))
    command_line(tmp, key)
    local = {}
    for level, cam in cameras:
        for sh in shadings:
            out = os.path.join(tmp, "local-%s-%s-%s.png" % (level, cam, sh))
            render(tmp, level, cam, sh, out, ["--threads", "1"])
            local[(level, cam, sh)] = open(out, "rb").read()
    number = 1
    for n, threads in cases:
        number += 1
        # The full matrix once (the largest count, a local thread beside), FEW_CAMERAS otherwise.
        every = (n, threads) == (counts[-1], "1")
        todo = [k for k in local if every or quick or k[:2] in FEW_CAMERAS]
        name = "%d worker%s, --threads %s: %d frames (%d cameras) byte-identical to local rendering, every worker did " \
               "tiles" % (n, "s" if n > 1 else "", threads, len(todo), len(set(k[:2] for k in todo)))
        workers = []
        try:
            workers = [Worker(tmp, key, 100 * number + i) for i in range(n)]
            addrs = ",".join(w.address() for w in workers)
            tiles = {w.address(): 0 for w in workers}
            local_tiles = 0
            for level, cam, sh in todo:
                out = os.path.join(tmp, "net%d-%s-%s-%s.png" % (number, level, cam, sh))
                st = render(tmp, level, cam, sh, out, ["--workers", addrs, "--key-file", key, "--threads", threads])
                check(open(out, "rb").read() == local[(level, cam, sh)],
                      "%s %s %s: the PNG differs from local rendering" % (level, cam, sh))
                check(len(st.get("workers", [])) == n, "%s: --stats lists %s workers" % (cam, len(st.get("workers", []))))
                for ws in st["workers"]:
                    tiles[ws["address"]] += ws["tiles"]
                    check(ws["tiles"] == 0 or (ws["rays"] > 0 and ws["bytes_in"] > 0 and ws["bytes_out"] > 0),
                          "%s: worker %s did tiles without rays or bytes: %r" % (cam, ws["address"], ws))
                local_tiles += st["local_tiles"]
            for a, t in tiles.items():
                check(t > 0, "worker %s did no tile (tiles: %r)" % (a, tiles))
            if threads == "0":
                check(local_tiles == 0, "--threads 0 with workers connected traced %d tiles locally" % local_tiles)
            for w in workers:
                rc = w.stop()
                check(rc == 0, "mirage-worker exited %d on SIGTERM" % rc)
                log = open(w.log).read()
                check("bye to" in log and "authenticated" in log and "received" in log,
                      "worker log lacks authenticated / received / bye lines:\n" + log)
            workers = []
            print("ok %d - %s  # tiles %s, local %d" % (number, name, sorted(tiles.values()), local_tiles))
        except Fail as e:
            not_ok(number, name, str(e))
        finally:
            kill_left(workers)
    number = engines_at_once(tmp, key, local, number)
    number = cache(tmp, key, number)
    number = late(tmp, key, local, number)
    number = speeds(tmp, key, local, number)
    number = scheduler_bench(tmp, key, number)
    number += 1
    name = "a worker that is not running: the frame is rendered locally, identical, one line naming it"
    try:
        level, cam, sh = next(iter(local))
        out = os.path.join(tmp, "absent.png")
        args = [os.environ["MIRAGE_BIN"], "render", level, "--camera", cam, "--size", SIZE, "--shading", sh, "-o", out,
                "--workers", "127.0.0.1:9", "--key-file", key, "--threads", "1"]
        p = subprocess.run(args, cwd=tmp, env=env(), capture_output=True, text=True, timeout=TIMEOUT_S)
        check(p.returncode == 0, "exit %d: %s" % (p.returncode, p.stderr))
        check(open(out, "rb").read() == local[(level, cam, sh)], "the PNG differs from local rendering")
        lines = [l for l in p.stderr.splitlines() if "127.0.0.1:9" in l]
        check(len(lines) == 1 and "cannot connect" in lines[0], "stderr: %r" % p.stderr)
        print("ok %d - %s" % (number, name))
    except Fail as e:
        not_ok(number, name, str(e))


def command_line(tmp, key):
    """mirage-worker's own options: --help, --version, usage errors (2), a failure (1)."""
    name = "mirage-worker: --help and --version exit 0, a usage error exits 2 and a bad key file 1, one line each"
    try:
        def run(*args):
            return subprocess.run([os.environ["MIRAGE_WORKER_BIN"]] + list(args), cwd=tmp, env=env(),
                                  capture_output=True, text=True, timeout=60)
        p = run("--help")
        check(p.returncode == 0 and "--listen HOST:PORT" in p.stdout and "127.0.0.1:7878" in p.stdout,
              "--help: exit %d, %r" % (p.returncode, p.stdout))
        p = run("--version")
        check(p.returncode == 0 and "protocol 1." in p.stdout, "--version: exit %d, %r" % (p.returncode, p.stdout))
        for args, words in ((["--bogus"], ["--bogus"]), (["--key-file", key, "--listen", "nonsense"], ["--listen"]),
                            ([], ["--key-file"]), (["--key-file", key, "--threads", "0"], ["--threads"])):
            p = run(*args)
            lines = p.stderr.strip().splitlines()
            check(p.returncode == 2 and len(lines) == 1 and all(w in lines[0] for w in words),
                  "%s: exit %d, stderr %r" % (args, p.returncode, p.stderr))
        p = run("--key-file", os.path.join(tmp, "no-such-key"))
        lines = p.stderr.strip().splitlines()
        check(p.returncode == 1 and len(lines) == 1 and "no-such-key" in lines[0], "missing key: exit %d, %r" % (
            p.returncode, p.stderr))
        print("ok 1 - %s" % name)
    except Fail as e:
        not_ok(1, name, str(e))


def engines_at_once(tmp, key, local, number):
    """Two engines on one worker at once: both served, both frames identical to local ones."""
    number += 1
    name = "two engines at once on one worker: both served, both frames identical to local rendering"
    w = None
    try:
        w = Worker(tmp, key, 900)
        jobs = []
        for i, (level, cam, sh) in enumerate((list(local) * 2)[:2]):
            out = os.path.join(tmp, "pair%d.png" % i)
            args = [os.environ["MIRAGE_BIN"], "render", level, "--camera", cam, "--size", SIZE, "--shading", sh,
                    "-o", out, "--stats", out + ".json", "--workers", w.address(), "--key-file", key, "--threads", "0"]
            if sh == "lit":
                args += ["--shadows", "off"]
            jobs.append((subprocess.Popen(args, cwd=tmp, env=env(), stderr=subprocess.PIPE, text=True), out,
                         local[(level, cam, sh)]))
        for p, out, want in jobs:
            _, err = p.communicate(timeout=TIMEOUT_S)
            check(p.returncode == 0, "exit %d: %s" % (p.returncode, err))
            check(open(out, "rb").read() == want, "%s differs from local rendering" % out)
            st = json.load(open(out + ".json"))
            check(st["workers"][0]["tiles"] > 0 and st["local_tiles"] == 0, "stats: %r" % st["workers"])
        check(w.stop() == 0, "the worker did not exit 0 on SIGTERM")
        log = open(w.log).read()
        check(log.count("authenticated") == 2, "the worker's log:\n" + log)
        w = None
        print("ok %d - %s" % (number, name))
    except Fail as e:
        not_ok(number, name, str(e))
    finally:
        if w and w.proc.poll() is None:
            w.proc.kill()
    return number


def speeds(tmp, key, local, number):
    """Workers of different speeds and latencies: every frame identical, whoever traced what."""
    number += 1
    name = "4 workers at different speeds (--pace 2000, 6000, 20000, none; --delay-ms 20 on one), --frames 2, " \
           "--scheduler mirage and paper: every frame identical to local rendering, every worker did tiles"
    ws = []
    try:
        extra = [["--pace", "2000"], ["--pace", "6000", "--delay-ms", "20"], ["--pace", "20000"], []]
        ws = [Worker(tmp, key, 910 + i, x) for i, x in enumerate(extra)]
        level, cam, sh = next(iter(local))
        want = []
        for mode in ("local", "mirage", "paper"):
            pattern = os.path.join(tmp, "speeds-%s-%%d.png" % mode)
            more = ["--threads", "1"] if mode == "local" else \
                ["--workers", ",".join(w.address() for w in ws), "--key-file", key, "--threads", "0",
                 "--scheduler", mode]
            st = render(tmp, level, cam, sh, pattern, ["--frames", "2", "--fps", "4"] + more)
            frames = [open(pattern % i, "rb").read() for i in range(2)]
            if mode == "local":
                want = frames
                continue
            check(frames == want, "--scheduler %s: the frames differ from local rendering" % mode)
            tiles = [x["tiles"] for x in st["workers"]]
            check(all(t > 0 for t in tiles), "a worker did no tile: %r" % tiles)
        for w in ws:
            check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
        ws = []
        print("ok %d - %s  # tiles %s" % (number, name, tiles))
    except Fail as e:
        not_ok(number, name, str(e))
    finally:
        kill_left(ws)
    return number


def bench_cluster(tmp, key, workers, extra):
    """mirage-bench-cluster --verify on a short funhouse tour: its --json figures."""
    out = os.path.join(tmp, "bench-cluster.json")
    args = [os.environ["MIRAGE_BENCH_CLUSTER_BIN"], "--path", "funhouse:tour", "--steps", "4", "--rounds", "1",
            "--warmup", "1", "--threads", "1", "--pace", "10000", "--verify", "--json", out,
            "--workers", ",".join(w.address() for w in workers), "--key-file", key] + extra
    p = subprocess.run(args, cwd=tmp, env=env(), capture_output=True, text=True, timeout=TIMEOUT_S)
    check(p.returncode == 0, "mirage-bench-cluster %s: exit %d: %s" % (" ".join(extra), p.returncode, p.stderr[-2000:]))
    st = json.load(open(out))
    check(st.get("identical") is True, "%s: the results differ from one local thread's: %r" % (" ".join(extra), st))
    return st


def scheduler_bench(tmp, key, number):
    """The scheduler benchmark's quick configuration: work on both workers, results identical."""
    cases = [("2 paced workers (--pace 20000, 40000) and a paced local thread, mirage-bench-cluster --scheduler "
              "mirage and paper: results identical to one local thread's, both workers did tiles", False),
             ("the same with one worker killed halfway through (--disturb PID:kill): results identical, "
              "its tiles done elsewhere", True)]
    for name, kill in cases:
        number += 1
        ws = []
        try:
            ws = [Worker(tmp, key, 950 + 2 * number + i, ["--pace", str(p)]) for i, p in enumerate((20000, 40000))]
            tiles = {}
            for sched in ("mirage",) if kill else ("mirage", "paper"):
                extra = ["--scheduler", sched] + (["--disturb", "%d:kill" % ws[1].proc.pid] if kill else [])
                st = bench_cluster(tmp, key, ws, extra)
                tiles[sched] = [x["tiles"] for x in st["workers"]] + [st["local"]["tiles"]]
                if kill:
                    check(st["workers"][1]["state"] != "ready" and st["workers"][0]["tiles"] > 0,
                          "after the kill: %r" % st["workers"])
                else:
                    check(all(t > 0 for t in tiles[sched]), "--scheduler %s: workers, local: %r" % (sched, tiles[sched]))
            for w in ws[:1] if kill else ws:
                check(w.stop() == 0, "a worker did not exit 0 on SIGTERM")
            ws = []
            print("ok %d - %s  # tiles (workers, local) %r" % (number, name, tiles))
        except Fail as e:
            not_ok(number, name, str(e))
        finally:
            kill_left(ws)
    return number


def late(tmp, key, local, number):
    """A worker whose replies come after the tile deadline (5 s) is let go: its tiles are traced here."""
    number += 1
    name = "a worker that answers after the 5 s deadline: let go, its tiles re-issued here, the frame identical"
    w = None
    try:
        w = Worker(tmp, key, 904, ["--delay-ms", "8000"])
        level, cam, sh = next(iter(local))
        out = os.path.join(tmp, "late.png")
        t0 = time.time()
        st = render(tmp, level, cam, sh, out, ["--workers", w.address(), "--key-file", key, "--threads", "0"])
        took = time.time() - t0
        check(open(out, "rb").read() == local[(level, cam, sh)], "the PNG differs from local rendering")
        ws = st["workers"][0]
        check(ws["reissued"] > 0 and st["local_tiles"] > 0, "stats: %r, local %d" % (ws, st["local_tiles"]))
        # The 5 s deadline, then the frame traced here, stretched as this run is.
        check(took < 5 + 25 * slowdown(), "the frame took %.1f s (slowdown %.1f)" % (took, slowdown()))
        check(w.stop() == 0, "the worker did not exit 0 on SIGTERM")
        w = None
        print("ok %d - %s  # %.1f s, %d re-issued" % (number, name, took, ws["reissued"]))
    except Fail as e:
        not_ok(number, name, str(e))
    finally:
        if w and w.proc.poll() is None:
            w.proc.kill()
    return number


def cache(tmp, key, number):
    """--cache-dir keeps a level across runs; --cache-mb drops the least recently used."""
    cdir = os.path.join(tmp, "cache")

    def frame(w, level, cam):
        out = os.path.join(tmp, "cache-%s.png" % level)
        return render(tmp, level, cam, "unlit", out, ["--workers", w.address(), "--key-file", key, "--threads", "0"])

    number += 1
    name = "--cache-dir: a level sent once is loaded from the cache by the next run of the worker"
    w = None
    try:
        w = Worker(tmp, key, 901, ["--cache-dir", cdir])
        st = frame(w, "cornell-sphere", "front")
        check(st["workers"][0]["level_bytes"] > 0, "the first run was not sent the level: %r" % st["workers"])
        check(w.stop() == 0, "the worker did not exit 0 on SIGTERM")
        w = Worker(tmp, key, 902, ["--cache-dir", cdir])
        st = frame(w, "cornell-sphere", "front")
        check(st["workers"][0]["level_bytes"] == 0 and st["workers"][0]["tiles"] > 0,
              "the second run was sent the level again: %r" % st["workers"])
        check(w.stop() == 0, "the worker did not exit 0 on SIGTERM")
        log = open(w.log).read()
        check("received" not in log and "loaded" in log, "the second worker's log:\n" + log)
        w = None
        print("ok %d - %s" % (number, name))
    except Fail as e:
        not_ok(number, name, str(e))
    finally:
        if w and w.proc.poll() is None:
            w.proc.kill()
    number += 1
    name = "--cache-mb 3: a second level of 1.8 MB drops the first, which is sent again when asked for"
    w = None
    try:
        w = Worker(tmp, key, 903, ["--cache-mb", "3"])
        for level, cam in (("funhouse", "concave"), ("atrium", "sphere"), ("funhouse", "concave")):
            st = frame(w, level, cam)
            check(st["workers"][0]["level_bytes"] > 0, "%s was not sent: %r" % (level, st["workers"]))
        check(w.stop() == 0, "the worker did not exit 0 on SIGTERM")
        log = open(w.log).read()
        check(log.count("dropped from the cache") >= 2 and log.count("received") == 3, "the worker's log:\n" + log)
        w = None
        print("ok %d - %s" % (number, name))
    except Fail as e:
        not_ok(number, name, str(e))
    finally:
        if w and w.proc.poll() is None:
            w.proc.kill()
    return number


if __name__ == "__main__":
    main()
