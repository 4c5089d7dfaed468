#!/usr/bin/env python3
"""The walkthrough window under Xvfb on lavapipe, validation on: scripted
walks that move the player, stop at walls, take screenshots and quit on Esc.
Prints TAP. Without xvfb-run the test skips locally and fails in CI."""
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

BIN = os.environ["MIRAGE_BIN"]
SRC = os.environ["MIRAGE_SOURCE"]
SCRIPTS = os.path.join(SRC, "tests", "data", "walk")
results = []


def png_size_and_colours(path):
    """Width, height and the number of distinct RGB colours (8-bit RGB/RGBA PNG)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat = 8, b""
    w = h = ctype = 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and ctype in (2, 6)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    bpp = 4 if ctype == 6 else 3
    raw = zlib.decompress(idat)
    stride = w * bpp
    prev = bytearray(stride)
    colours = set()
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pr) & 255
        for x in range(0, stride, bpp * 7):
            colours.add(bytes(line[x:x + 3]))
        prev = line
    return w, h, len(colours)


def walk(tmp, script, frames, size="480x270"):
    env = dict(os.environ)
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", BIN, "walk", "gallery", "--frames", str(frames),
           "--script", os.path.join(SCRIPTS, script), "--size", size, "--stats", os.path.join(tmp, "stats.json"),
           "--screenshot-dir", tmp]
    p = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
    stats = None
    if os.path.exists(os.path.join(tmp, "stats.json")):
        stats = json.load(open(os.path.join(tmp, "stats.json")))
    shots = sorted(f for f in os.listdir(tmp) if f.startswith("mirage-") and f.endswith(".png"))
    return p, stats, shots


def check(name, fn):
    try:
        fn()
        results.append((name, None))
    except AssertionError as e:
        results.append((name, str(e) or "assertion failed"))
    except Exception as e:  # a crash in the test itself is a failure too
        results.append((name, "%s: %s" % (type(e).__name__, e)))


def common(p, stats):
    assert p.returncode == 0, "exit %d, stderr: %s" % (p.returncode, p.stderr[-2000:])
    assert stats is not None, "no stats written"
    assert stats["validation_layer"], "the validation layer did not load"
    assert stats["validation_messages"] == 0, "validation reported %d messages" % stats["validation_messages"]
    assert not [l for l in p.stderr.splitlines() if l.startswith("error")], p.stderr


def t_tour():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "tour.script", 260)
        common(p, st)
        assert st["frames"] == 260, st
        # The spawn is (-1, 0, 6): the walk must have taken the player somewhere.
        dx, dz = st["feet"][0] + 1.0, st["feet"][2] - 6.0
        assert (dx * dx + dz * dz) ** 0.5 > 1.0, "player did not move: %s" % st["feet"]
        assert abs(st["feet"][1]) < 1e-3, "player left the floor: %s" % st["feet"]
        assert len(shots) == 1, shots
        w, h, colours = png_size_and_colours(os.path.join(tmp, shots[0]))
        assert (w, h) == (480, 270), (w, h)
        assert colours > 50, "screenshot looks blank (%d colours)" % colours


def t_wall():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "wall.script", 380)
        common(p, st)
        x, z = st["feet"][0], st["feet"][2]
        # The hall's east wall is at x = 6.9 with the long mirror 2 cm in front
        # and its frame 1 cm further: the body (radius 0.25) stops before it.
        assert x < 6.87 - 0.25 + 0.02, "walked into the east wall: x = %.3f" % x
        assert x > 4.0, "stopped far short of the wall: x = %.3f" % x
        assert -0.9 + 0.24 < z < 6.9 - 0.24, "left the hall: z = %.3f" % z


def t_escape():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "escape.script", 500)
        common(p, st)
        assert st["frames"] < 60, "Esc twice did not quit (%d frames)" % st["frames"]


def main():
    if not shutil.which("xvfb-run"):
        if os.environ.get("CI", "") not in ("", "0"):
            print("1..1\nnot ok 1 - xvfb-run is missing (CI: a failure)")
            return 1
        print("1..0 # SKIP xvfb-run not installed")
        return 0
    check("scripted_walk_moves_the_player_and_takes_a_screenshot", t_tour)
    check("walking_into_a_wall_stops_at_the_body_radius", t_wall)
    check("escape_twice_quits", t_escape)
    print("1..%d" % len(results))
    failed = 0
    for i, (name, err) in enumerate(results, 1):
        if err:
            failed += 1
            print("not ok %d - %s" % (i, name))
            for line in err.splitlines():
                print("# " + line)
        else:
            print("ok %d - %s" % (i, name))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
