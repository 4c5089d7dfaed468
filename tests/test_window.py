#!/usr/bin/env python3
"""The walkthrough window under Xvfb on lavapipe, validation on: scripted
walks that move the player, stop at walls, take screenshots and quit on Esc,
and a funhouse walk with live regeneration in which no frame waits
(frames_waited, counted by the render thread itself; MIRAGE_TEST_BLOCK_RENDER=1
makes frames wait on purpose to show that they are counted), and the window
under abuse: resized to 1 x 1, 4000 x 50, 50 x 3000, through 50 sizes one step
apart and 50 within one step, and minimised and restored, with frames drawn
again after each.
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


def walk(tmp, script, frames, size="480x270", level="gallery", args=(), env_add=None, screen="1024x768"):
    env = dict(os.environ)
    env.pop("MIRAGE_TEST_BLOCK_RENDER", None)
    env.update(env_add or {})
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 %sx24" % screen, BIN, "walk", level, "--frames", str(frames),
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


# Walks about movement and quitting draw the level plainly (mirrors as
# surfaces, no shadows), and walks about the window without shadows: what
# they test does not depend on it, and the gallery's portals and its shadow
# classification (the tour walk draws both) cost a walk of 380 frames 33 s
# (8 s drawn plainly).
NOT_DRAWING = ["--method", "flat", "--shadows", "off"]
NO_SHADOWS = ["--shadows", "off"]
# In a sanitizer tree (MIRAGE_QUICK=1) the tour walks without shadows too (84 s
# with them under ASan): the funhouse walks keep the background classification.
QUICK = os.environ.get("MIRAGE_QUICK") == "1"


def t_tour():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "tour.script", 260, args=NO_SHADOWS if QUICK else ())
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
        p, st, shots = walk(tmp, "wall.script", 380, args=NOT_DRAWING)
        common(p, st)
        x, z = st["feet"][0], st["feet"][2]
        # The hall's east wall is at x = 6.9 with the long mirror 2 cm in front
        # and its frame 1 cm further: the body (radius 0.25) stops before it.
        assert x < 6.87 - 0.25 + 0.02, "walked into the east wall: x = %.3f" % x
        assert x > 4.0, "stopped far short of the wall: x = %.3f" % x
        assert -0.9 + 0.24 < z < 6.9 - 0.24, "left the hall: z = %.3f" % z


def t_escape():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "escape.script", 500, args=NOT_DRAWING)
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


def t_resize_abuse():
    with tempfile.TemporaryDirectory() as tmp:
        # A screen of 4096 x 4096, so that 4000 x 50 and 50 x 3000 fit on it.
        p, st, shots = walk(tmp, "resize.script", 120, screen="4096x4096", args=NO_SHADOWS)
        common(p, st)
        # No size has no area: every step drew its frame, the last one too.
        assert st["steps"] == 120 and st["frames"] == 120, st
        assert st["frames_no_area"] == 0 and st["frames_minimized"] == 0, st
        assert st["last_frame_step"] == 119, st
        assert (st["width"], st["height"]) == (400, 240), st
        # Each screenshot is the swapchain's size at its step: 1 x 1, the two
        # extremes, the burst's last size, the last of the 50 in one step, the end.
        sizes = [png_size_and_colours(os.path.join(tmp, f)) for f in shots]
        assert [(w, h) for w, h, _ in sizes] == [(1, 1), (4000, 50), (50, 3000), (913, 579), (219, 539), (400, 240)], sizes
        for w, h, colours in sizes[1:]:
            assert colours > 20, "a %d x %d screenshot looks blank (%d colours)" % (w, h, colours)
        # Steps with a resize: 5 single ones, the 50 of the burst, the step of 50
        # sizes (one rebuild) and the last. Each rebuild drains the device, a
        # counted wait; the screenshots' frames may wait for their pixels.
        rebuilds = 5 + 50 + 1 + 1
        assert rebuilds <= st["frames_waited"] <= rebuilds + st["screenshots"], st
        # W was held throughout: the walk went on walking.
        dx, dz = st["feet"][0] + 1.0, st["feet"][2] - 6.0
        assert (dx * dx + dz * dz) ** 0.5 > 1.0, "player did not move: %s" % st["feet"]
        print("# resized 106 times (1 x 1, 4000 x 50, 50 x 3000, 50 one step apart, 50 in one step): "
              "%d of %d steps drawn, "
              "frames_waited %d (%.1f ms), median %.1f ms" % (st["frames"], st["steps"], st["frames_waited"],
                                                             st["wait_ms"], st["median_ms"]))


def t_minimize_pauses_and_restore_resumes():
    with tempfile.TemporaryDirectory() as tmp:
        p, st, shots = walk(tmp, "minimize.script", 80, args=NO_SHADOWS)
        common(p, st)
        # Minimised over steps 10-39, 50-54 and 58-59: those draw nothing.
        assert st["steps"] == 80 and st["frames_minimized"] == 30 + 5 + 2, st
        assert st["frames"] == 80 - st["frames_minimized"] and st["frames_no_area"] == 0, st
        assert st["last_frame_step"] == 79, st
        # W was held and released while minimised: paused, the player stayed.
        assert st["feet"] == [-1.0, 0.0, 6.0], "the player moved while minimised: %s" % st["feet"]
        # F12 tapped while minimised is taken by the first frame after the
        # restore, at the size then; the second after the resize made while minimised.
        assert len(shots) == 2, shots
        sizes = [png_size_and_colours(os.path.join(tmp, f)) for f in shots]
        assert [(w, h) for w, h, _ in sizes] == [(480, 270), (360, 200)], sizes
        for w, h, colours in sizes:
            assert colours > 50, "a %d x %d screenshot looks blank (%d colours)" % (w, h, colours)
        assert (st["width"], st["height"]) == (360, 200), st
        # Two rebuilds (a resize, and the one made while minimised, at the restore).
        assert 2 <= st["frames_waited"] <= 2 + st["screenshots"], st
        print("# minimised 3 times: %d steps skipped, %d drawn, frames_waited %d"
              % (st["frames_minimized"], st["frames"], st["frames_waited"]))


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
    check("resizes_to_1x1_very_wide_very_tall_and_in_bursts_keep_drawing", t_resize_abuse)
    check("minimised_the_walk_pauses_and_restored_it_resumes", t_minimize_pauses_and_restore_resumes)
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
