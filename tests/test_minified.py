#!/usr/bin/env python3
"""A minified checkerboard in a curved mirror, against the Embree reference.

The level tests/data/levels/minified/ (tools/gen_minified.py) is a room whose
floor and back wall carry a checkerboard of 1.5625 cm checks, and a convex
half-cylinder mirror in which, from its camera `view` at 480x270, a check is
a small fraction of a pixel: what a curved window shows there is an average
over many texels, so texture filtering and the virtual object's uv
derivatives decide it, and a mesh refined for the texture would cost casts.

For unlit and lit shading (--shadows off), as in tests/test_accuracy.py
(whose Frames class renders and measures): the truth is the reference at
--aa 4 with its --mask; mean FLIP is taken over the curved-mirror window
(mask 170) on the frames before their rounding to 8 bits. Checks:

1. the raster at --aa 4 (default --vobj mirage) within the curved-window
   threshold of test_accuracy's table 1 (0.05);
2. the raster at --aa 1 within the reference's own --aa 1 error (the floor)
   + 0.01, as test_accuracy's table 2;
3. at --aa 1, the virtual object's paths (vobj_paths from --stats) are
   exactly those of the level's plain twin (minified_plain.json: the same
   geometry without the checkerboard): the minified texture makes the mesh
   refine nowhere, it is the sampler's business. Paths per curved window
   pixel are printed: on this level about 0.9, from the lattice (0.3) and
   the refinement of the cells the room's reflected edges and the window's
   outline tear, not from the texture.

Needs numpy and flip-evaluator, as test_accuracy does: from MIRAGE_SOURCE/.venv
when the running Python lacks them; without them the test skips locally and
fails in CI.
"""
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_frametest  # noqa: E402
import test_accuracy  # noqa: E402

LEVEL = os.path.join(test_accuracy.SRC, "tests", "data", "levels", "minified", "minified.json")
PLAIN = os.path.join(test_accuracy.SRC, "tests", "data", "levels", "minified", "minified_plain.json")
CAMERA = "view"
CURVED = test_accuracy.THRESHOLDS["curved"]
FLOOR_MARGIN = test_accuracy.FLOOR_MARGIN
MIN_PIXELS = test_accuracy.MIN_PIXELS
SHADINGS = ("unlit", "lit")


def measure(np, flip, tmp, shading):
    """The case's numbers: curved-window FLIP at aa 4 and aa 1, the floor, and paths per pixel."""
    fr = test_accuracy.Frames(np, flip, tmp, LEVEL, CAMERA, shading)
    fr.truth()
    aa4 = fr.measure(fr.render("mirage_aa4", ["--aa", "4"])[0])
    img1, st1 = fr.render("mirage_aa1", ["--aa", "1"])
    aa1 = fr.measure(img1)
    floor = fr.measure(fr.render("reference_aa1", ["--method", "raytrace"])[0])
    pixels = st1["portal_pixels_curved"]
    plain = test_accuracy.Frames(np, flip, tmp, PLAIN, CAMERA, shading)
    _, stp = plain.render("plain_aa1", ["--aa", "1"])
    return {
        "mask_pixels": aa4.get("curved_pixels", 0),
        "aa4": aa4.get("curved"), "aa1": aa1.get("curved"), "floor": floor.get("curved"),
        "frame_aa4": aa4["frame"], "frame_aa1": aa1["frame"], "frame_floor": floor["frame"],
        "vobj_paths": st1["vobj_paths"], "portal_pixels_curved": pixels, "plain_paths": stp["vobj_paths"],
        "paths_per_pixel": st1["vobj_paths"] / pixels if pixels else float("inf"),
        "errors": fr.errors + plain.errors,
    }


def checks(r):
    """(description, passed) for the case's three checks."""
    seen = r["mask_pixels"] >= MIN_PIXELS and r["aa4"] is not None
    return [
        ("curved FLIP at --aa 4 %.4f <= %.2f" % (r["aa4"] or float("nan"), CURVED),
         seen and r["aa4"] <= CURVED),
        ("curved FLIP at --aa 1 %.4f <= floor %.4f + %.2f" %
         (r["aa1"] or float("nan"), r["floor"] or float("nan"), FLOOR_MARGIN),
         seen and r["aa1"] <= r["floor"] + FLOOR_MARGIN),
        ("paths at --aa 1 %d, the plain twin's %d (%.3f per curved window pixel)" %
         (r["vobj_paths"], r["plain_paths"], r["paths_per_pixel"]),
         r["vobj_paths"] == r["plain_paths"]),
    ]


def main():
    if not mirage_frametest.have_numpy_and_flip(test_accuracy.SRC):
        if mirage_frametest.in_ci():
            print("1..1\nnot ok 1 - flip-evaluator and numpy are missing (CI: a failure; ./dev.sh test makes .venv)")
            return 1
        print("1..0 # SKIP flip-evaluator not installed (./dev.sh test makes .venv)")
        return 0
    import numpy as np
    import flip_evaluator as flip

    print("1..%d" % (3 * len(SHADINGS)))
    n, failures = 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for shading in SHADINGS:
            try:
                r = measure(np, flip, tmp, shading)
                results = checks(r)
                diag = ["%s: curved window %d px; FLIP aa 4 %.4f, aa 1 %.4f, floor (reference aa 1) %.4f; "
                        "frame aa 4 %.4f, aa 1 %.4f, floor %.4f; vobj_paths %d over %d px = %.3f per pixel" %
                        (shading, r["mask_pixels"], r["aa4"] or float("nan"), r["aa1"] or float("nan"),
                         r["floor"] or float("nan"), r["frame_aa4"], r["frame_aa1"], r["frame_floor"],
                         r["vobj_paths"], r["portal_pixels_curved"], r["paths_per_pixel"])]
                if r["mask_pixels"] < MIN_PIXELS:
                    diag.append("the curved mask covers %d px < %d: the level no longer shows its mirror" %
                                (r["mask_pixels"], MIN_PIXELS))
                if r["errors"]:
                    diag.append("error lines on stderr: %s" % r["errors"][:3])
                    results = [(d, False) for d, _ in results]
            except Exception as e:  # a crash of the test or of mirage is a failure too
                results = [("measure %s" % shading, False)] * 3
                diag = ["%s: %s" % (type(e).__name__, e)]
            for i, (desc, ok) in enumerate(results):
                n += 1
                failures += 0 if ok else 1
                print("%s %d - %s: %s" % ("ok" if ok else "not ok", n, shading, desc))
                if i == 0:
                    for d in diag:
                        print("# " + d)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
