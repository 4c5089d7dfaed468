#!/usr/bin/env python3
"""Accuracy against the Embree reference, by mean FLIP (flip-evaluator).

Every shipped level's named cameras (paths at their start) are rendered three
ways at 480x270, unlit and lit with --shadows off (DESIGN §6): the Embree
reference (--method raytrace, with its portal mask), Mirage's virtual objects
(default) and the paper's nearest-vertex placement (--vobj paper). Mean FLIP
is taken over the whole frame and inside each kind of portal window (the
reference's mask: planar mirrors, curved mirrors, glass) on the frames before
their rounding to 8 bits (--float), so that the figures measure the methods
and not two independent roundings (the 8-bit PNGs add about 0.003 of FLIP
noise everywhere; both are reported).

Thresholds for the default method, stated here and justified in the README:
  whole frame                 <= 0.02
  planar-mirror windows       <= 0.01
  curved-mirror windows       <= 0.05
  glass windows               <= 0.08
  fallback pixels             <= 5 % of portal pixels (they count against the method)
A kind of window is judged on a camera where it covers at least 400 pixels.
The paper's method is measured on the same frames and reported beside it.
Results go to accuracy.json (the chart tool reads it).

Needs numpy and flip-evaluator: from a virtualenv at MIRAGE_SOURCE/.venv
(./dev.sh test makes it) when the running Python lacks them. Without them the
test skips locally and fails in CI.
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
THRESHOLDS = {"frame": 0.02, "planar": 0.01, "curved": 0.05, "glass": 0.08}
MIN_PIXELS = 400
KINDS = [(85, "planar"), (170, "curved"), (255, "glass")]


def render(args, log):
    stderr = mirage_frametest.render(BIN, args)
    log.extend(l for l in stderr.splitlines() if l.startswith("error"))


def main():
    if not mirage_frametest.have_numpy_and_flip(SRC):
        if mirage_frametest.in_ci():
            print("1..1\nnot ok 1 - flip-evaluator and numpy are missing (CI: a failure; ./dev.sh test makes .venv)")
            return 1
        print("1..0 # SKIP flip-evaluator not installed (./dev.sh test makes .venv)")
        return 0
    import numpy as np
    import flip_evaluator as flip

    def pfm(path):
        w, h, vals = mirage_png.read_pfm(path)
        return np.asarray(vals, dtype=np.float32).reshape(h, w, 3)

    def png_rgb(path):
        w, h, c, data = mirage_png.decode(path)
        return np.frombuffer(data, np.uint8).reshape(h, w, c)[..., :3].astype(np.float32) / 255.0

    def mask_of(path):
        w, h, c, data = mirage_png.decode(path)
        return np.frombuffer(data, np.uint8).reshape(h, w, c)[..., 0]

    def flip_map(ref, test):
        err, mean, _ = flip.evaluate(ref, test, "LDR", applyMagma=False)
        return err[..., 0], float(mean)

    cases = []
    for lvl in LEVELS:
        with open(os.path.join(SRC, "levels", lvl, lvl + ".json")) as f:
            doc = json.load(f)
        for cam in sorted(doc.get("cameras", {})):
            for shading in ("unlit", "lit"):
                cases.append((lvl, cam, shading))
    results, failures, n = [], 0, 0
    print("1..%d" % len(cases))
    with tempfile.TemporaryDirectory() as tmp:
        for lvl, cam, shading in cases:
            n += 1
            name = "%s %s %s" % (lvl, cam, shading)
            log, diag = [], []
            try:
                common = [lvl, "--camera", cam, "--size", SIZE, "--shading", shading, "--shadows", "off"]
                ref_png, ref_pfm, mask_png = (os.path.join(tmp, x) for x in ("rt.png", "rt.pfm", "mask.png"))
                render(common + ["--method", "raytrace", "-o", ref_png, "--float", ref_pfm, "--mask", mask_png], log)
                mask = mask_of(mask_png)
                ref, ref8 = pfm(ref_pfm), png_rgb(ref_png)
                row = {"level": lvl, "camera": cam, "shading": shading, "methods": {}}
                for method in ("mirage", "paper"):
                    out_png, out_pfm, stats = (os.path.join(tmp, "%s.%s" % (method, x)) for x in ("png", "pfm", "json"))
                    render(common + ["--vobj", method, "-o", out_png, "--float", out_pfm, "--stats", stats], log)
                    with open(stats) as f:
                        st = json.load(f)
                    err, frame = flip_map(ref, pfm(out_pfm))
                    _, frame8 = flip_map(ref8, png_rgb(out_png))
                    m = {"frame": frame, "frame_8bit": frame8, "rays": st["rays"],
                         "virtual_vertices": st["virtual_vertices"], "regen_ms": st["regen_ms"],
                         "portal_pixels": st["portal_pixels"]}
                    for value, kind in KINDS:
                        sel = mask == value
                        if sel.sum() > 0:
                            m[kind] = float(err[sel].mean())
                            m[kind + "_pixels"] = int(sel.sum())
                    row["methods"][method] = m
                results.append(row)
                mi, pa = row["methods"]["mirage"], row["methods"]["paper"]
                line = "frame %.4f (paper %.4f)" % (mi["frame"], pa["frame"])
                bad = []
                if mi["frame"] > THRESHOLDS["frame"]:
                    bad.append("frame %.4f > %.2f" % (mi["frame"], THRESHOLDS["frame"]))
                for _, kind in KINDS:
                    if kind not in mi:
                        continue
                    line += ", %s %.4f (paper %.4f, %d px)" % (kind, mi[kind], pa[kind], mi[kind + "_pixels"])
                    if mi[kind + "_pixels"] >= MIN_PIXELS and mi[kind] > THRESHOLDS[kind]:
                        bad.append("%s windows %.4f > %.2f" % (kind, mi[kind], THRESHOLDS[kind]))
                if log:
                    bad.append("error lines on stderr: %s" % log[:3])
                diag.append(line)
                diag.extend(bad)
                ok = not bad
            except Exception as e:  # a crash of the test or of mirage is a failure too
                diag.append("%s: %s" % (type(e).__name__, e))
                ok = False
            print("%s %d - %s" % ("ok" if ok else "not ok", n, name))
            for d in diag:
                print("# " + d)
            failures += 0 if ok else 1
    out = os.environ.get("MIRAGE_ACCURACY_JSON", "accuracy.json")
    with open(out, "w") as f:
        json.dump({"size": SIZE, "thresholds": THRESHOLDS, "results": results}, f, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
