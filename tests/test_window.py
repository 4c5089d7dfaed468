#!/usr/bin/env python3
"""The walkthrough window under Xvfb on lavapipe, validation on: scripted
walks that move the player, stop at walls, take screenshots and quit on Esc,
and a funhouse walk with live regeneration in which no frame waits
(frames_waited, counted by the render thread itself; MIRAGE_TEST_BLOCK_RENDER=1
makes frames wait on purpose to show that they are counted).
Prints TAP. Without xvfb-run the test skips locally and fails in CI."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_png  # noqa: E402

BIN = os.environ["MIRAGE_BIN"]
SRC = os.environ["MIRAGE_SOURCE"]
SCRIPTS = os.path.join(SRC, "tests", "data", "walk")
results = []


def png_size_and_colours(path):
    """Width, height and the number of distinct RGB colours (sampled every 7 pixels)."""
    w, h, bpp, data = mirage_png.decode(path)
    colours = set(data[i:i + 3] for i in range(0, w * h * bpp, bpp * 7))
    return w, h, len(colours)


def walk(tmp, script, frames, size="480x270", level="gallery", args=(), env_add=None):
    env = dict(os.environ)
    env.pop("MIRAGE_TEST_BLOCK_RENDER", None)
    env.update(env_add or {})
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", BIN, "walk", level, "--frames", str(frames),
           "--script", os.path.join(SCRIPTS, script), "--size", size, "--stats", os.path.join(tmp, "stats.json"),
           "--screenshot-dir", tmp] + list(args)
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
        # The screenshot's frame waits for its own pixels; no other frame waits.
        assert st["frames_waited"] <= st["screenshots"], st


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


FUNHOUSE = ("funhouse.script", ["--camera", "concave"])


def t_no_frame_waits():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, FUNHOUSE[0], 120, level="funhouse", args=FUNHOUSE[1])
        common(p, st)
        assert st["frames"] == 120, st
        # Regeneration was live: the moving eye's virtual objects kept landing.
        assert not st["vobj_frozen"] and st["regen_results"] >= 60, st
        assert st["frames_waited"] == 0, "%d frames waited (%.1f ms in all)" % (st["frames_waited"], st["wait_ms"])
        assert st["wait_ms"] == 0, st
        print("# funhouse, 120 frames: %d results landed, frames_waited %d, median %.1f ms"
              % (st["regen_results"], st["frames_waited"], st["median_ms"]))


def t_blocked_frames_are_counted():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, FUNHOUSE[0], 40, level="funhouse", args=FUNHOUSE[1],
                            env_add={"MIRAGE_TEST_BLOCK_RENDER": "1"})
        common(p, st)
        assert st["frames"] == 40, st
        # A lock held 20 ms of every 40, taken once a frame: some frames find it held.
        assert 0 < st["frames_waited"] <= st["frames"], st
        assert st["wait_ms"] > 0, st
        print("# funhouse, 40 frames with MIRAGE_TEST_BLOCK_RENDER=1: frames_waited %d, %.1f ms waited"
              % (st["frames_waited"], st["wait_ms"]))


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
    check("funhouse_walk_with_live_regeneration_never_waits", t_no_frame_waits)
    check("frames_that_block_on_a_lock_are_counted", t_blocked_frames_are_counted)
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
