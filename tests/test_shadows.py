#!/usr/bin/env python3
"""The paper's shadow method against traced shadows (PAPER §1.3, DESIGN §6).

Every shipped level's named cameras are rendered lit at 480x270 four ways:
the raster (lit and shadow polygons from engine/shadow; virtual objects take
shadow rays at their hits) and the Embree reference (shadow rays), each with
--shadows on and off, on the frames before their rounding to 8 bits, both at
--aa 2: the same 4 samples per pixel on both sides, textures sampled alike,
so that the two shadow methods are compared and not two texture filters
(one sample per pixel, the raster mipmaps and the reference does not). A
pixel is in shadow where switching shadows on darkens it by more than
SHADOW_STEP in some channel; the same rule on both sides gives two shadow
masks, and their edges (pixels whose 4-neighbours differ) are compared:

  edges    of the raster's shadow-edge pixels, the share that lie within
           2 px of a traced one, and the other way round (the issue's
           criterion: raster shadow edges within 2 px of the traced ones)
  wrong    pixels whose shadow class differs from the reference's and that
           lie farther than 2 px from any traced shadow edge, as a share of
           the frame (a wall all lit that should be half dark shows here)
  flip     mean FLIP of the shadowed raster frame against the shadowed
           reference (reported; the accuracy suite holds the FLIP targets
           on frames without shadows)

Thresholds, stated here and justified in the README:
  edges  >= 0.97 both ways, on cameras whose traced frame has at least 200
         edge pixels (the reference's count alone: a raster that draws no
         shadow edge there fails, its traced edges having none near them)
  wrong  <= 0.002
Results go to shadows.json beside the build's accuracy.json. In a sanitizer
tree (MIRAGE_QUICK=1) one camera a level (mirage_frametest.QUICK_CAMERAS).

Needs numpy (and flip-evaluator for the FLIP column): from MIRAGE_SOURCE/.venv
when the running Python lacks them; without numpy the test skips locally and
fails in CI.
"""
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_frametest  # noqa: E402
import mirage_png  # noqa: E402

SRC = os.environ.get("MIRAGE_SOURCE", os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
BIN = os.environ.get("MIRAGE_BIN", os.path.join(SRC, "build", "engine", "app", "mirage"))
LEVELS = ["gallery", "cornell-sphere", "funhouse", "atrium"]
SIZE = "480x270"
AA = "2"
SHADOW_STEP = 0.01   # sRGB-encoded units: a light blocked moves a pixel more than this,
SHADOW_SHARE = 0.05  # and more than this share of its unshadowed value
REACH = 2            # pixels
EDGES_MIN = 0.97
WRONG_MAX = 0.002
MIN_EDGE_PIXELS = 200


def render(args):
    mirage_frametest.render(BIN, args)


def main():
    if not mirage_frametest.have_numpy_and_flip(SRC):
        if mirage_frametest.in_ci():
            print("1..1\nnot ok 1 - numpy and flip-evaluator are missing (CI: a failure; ./dev.sh test makes .venv)")
            return 1
        print("1..0 # SKIP numpy not installed (./dev.sh test makes .venv)")
        return 0
    import numpy as np
    import flip_evaluator as flip

    def pfm(path):
        w, h, vals = mirage_png.read_pfm(path)
        return np.asarray(vals, dtype=np.float32).reshape(h, w, 3)

    def shadow_mask(on, off):
        d = (off - on).max(axis=2)
        return (d > SHADOW_STEP) & (d > SHADOW_SHARE * off.max(axis=2))

    def edges(m):
        e = np.zeros_like(m)
        e[:, 1:] |= m[:, 1:] != m[:, :-1]
        e[:, :-1] |= m[:, 1:] != m[:, :-1]
        e[1:, :] |= m[1:, :] != m[:-1, :]
        e[:-1, :] |= m[1:, :] != m[:-1, :]
        return e

    def dilate(m, r):
        out = m.copy()
        h, w = m.shape
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                src = m[max(0, -dy):h - max(0, dy), max(0, -dx):w - max(0, dx)]
                out[max(0, dy):h - max(0, -dy), max(0, dx):w - max(0, -dx)] |= src
        return out

    cases = mirage_frametest.cameras(SRC, LEVELS)
    print("1..%d" % len(cases))
    results, failures = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        def run(n, lvl, cam):
            """One camera in a folder of its own: (row, the TAP line's tail, its failures), or an exception's text."""
            case_tmp = os.path.join(tmp, str(n))
            os.mkdir(case_tmp)
            try:
                frames = {}
                for method in ("raster", "raytrace"):
                    for sh in ("on", "off"):
                        path = os.path.join(case_tmp, "%s_%s.pfm" % (method, sh))
                        args = [lvl, "--camera", cam, "--size", SIZE, "--aa", AA, "--shading", "lit", "--shadows", sh,
                                "-o", os.path.join(case_tmp, "x.png"), "--float", path]
                        if method == "raytrace":
                            args += ["--method", "raytrace"]
                        render(args)
                        frames[method, sh] = pfm(path)
                sr = shadow_mask(frames["raster", "on"], frames["raster", "off"])
                st = shadow_mask(frames["raytrace", "on"], frames["raytrace", "off"])
                er, et = edges(sr), edges(st)
                near_t, near_r = dilate(et, REACH), dilate(er, REACH)
                nr, nt = int(er.sum()), int(et.sum())
                r_ok = float((er & near_t).sum()) / nr if nr else 1.0
                t_ok = float((et & near_r).sum()) / nt if nt else 1.0
                wrong = float(((sr != st) & ~near_t).mean())
                _, fl, _ = flip.evaluate(frames["raytrace", "on"], frames["raster", "on"], "LDR", applyMagma=False)
                row = {"level": lvl, "camera": cam, "shadow_pixels": int(st.sum()), "edge_pixels": nt,
                       "raster_edge_pixels": nr,
                       "raster_edges_near": r_ok, "traced_edges_near": t_ok, "wrong": wrong, "flip": float(fl)}
                bad = []
                if nt >= MIN_EDGE_PIXELS and min(r_ok, t_ok) < EDGES_MIN:
                    bad.append("edges within %d px %.3f / %.3f < %.2f" % (REACH, r_ok, t_ok, EDGES_MIN))
                if wrong > WRONG_MAX:
                    bad.append("wrong %.4f > %.3f" % (wrong, WRONG_MAX))
                line = "edges %.3f / %.3f (%d px traced, %d raster), wrong %.4f, flip %.4f" % (
                    r_ok, t_ok, nt, nr, wrong, fl)
                return row, line, bad
            except Exception as e:  # one camera's failure must not hide the others
                return None, str(e), None

        for n, (lvl, cam), (row, line, bad) in mirage_frametest.each_case(cases, run):
            name = "%s %s" % (lvl, cam)
            if row is None:
                failures += 1
                print("not ok %d - %s" % (n, name))
                for l in line.splitlines():
                    print("# " + l)
            elif bad:
                results.append(row)
                failures += 1
                print("not ok %d - %s: %s" % (n, name, "; ".join(bad)))
                print("# " + line)
            else:
                results.append(row)
                print("ok %d - %s: %s" % (n, name, line))
            sys.stdout.flush()
    out = os.environ.get("MIRAGE_SHADOWS_JSON", os.path.join(os.path.dirname(BIN), "..", "..", "shadows.json"))
    try:
        with open(out, "w") as f:
            json.dump({"size": SIZE, "cases": results}, f, indent=1)
    except OSError as e:
        print("# cannot write %s: %s" % (out, e))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
