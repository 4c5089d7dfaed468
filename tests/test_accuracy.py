#!/usr/bin/env python3
"""Accuracy against the Embree reference, by mean FLIP (flip-evaluator).

The truth for a pixel is its integral: the reference tracer (--method
raytrace) at --aa 4, 16 samples per pixel of the level-0 texels. Every shipped
level's named cameras (paths at their start) are rendered at 480x270, unlit
and lit with --shadows off (DESIGN §6), and compared with that truth in two
tables, both for Mirage's virtual objects (default) and the paper's
nearest-vertex placement (--vobj paper):

1. the raster at --aa 4 against the truth: what the method gets wrong, with
   sampling taken out. Thresholds for the default method:
     whole frame                 <= 0.02
     planar-mirror windows       <= 0.01
     curved-mirror windows       <= 0.05
     glass windows               <= 0.08
2. the raster at --aa 1 (what the walkthrough shows) against the same truth,
   beside the reference's own --aa 1 error: one sample per pixel cannot
   integrate a pixel, and that floor is what point sampling costs anyone.
   Threshold for the default method: the floor + 0.01, for the whole frame
   and for each kind of window.

Mean FLIP is taken over the whole frame and inside each kind of portal window
(the truth's --mask: where the centre ray meets planar mirrors only, a curved
mirror, glass), on the frames before their rounding to 8 bits (--float), so
that the figures measure the methods and not two roundings. A kind of window
is judged on a camera where it covers at least 400 pixels. Results go to
accuracy.json (the chart tool reads it).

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
TRUTH_AA = "4"
THRESHOLDS = {"frame": 0.02, "planar": 0.01, "curved": 0.05, "glass": 0.08}
FLOOR_MARGIN = 0.01
MIN_PIXELS = 400
KINDS = [(85, "planar"), (170, "curved"), (255, "glass")]
MEASURES = ["frame"] + [k for _, k in KINDS]
METHODS = ("mirage", "paper")


class Frames:
    """Renders one case's frames and measures them against its truth."""

    def __init__(self, np, flip, tmp, lvl, cam, shading):
        self.np, self.flip, self.tmp = np, flip, tmp
        self.common = [lvl, "--camera", cam, "--size", SIZE, "--shading", shading, "--shadows", "off"]
        self.errors = []

    def render(self, name, args):
        png, pfm, stats = (os.path.join(self.tmp, "%s.%s" % (name, x)) for x in ("png", "pfm", "json"))
        stderr = mirage_frametest.render(BIN, self.common + args + ["-o", png, "--float", pfm, "--stats", stats])
        self.errors.extend(l for l in stderr.splitlines() if l.startswith("error"))
        with open(stats) as f:
            st = json.load(f)
        w, h, vals = mirage_png.read_pfm(pfm)
        return self.np.asarray(vals, dtype=self.np.float32).reshape(h, w, 3), st

    def truth(self):
        mask_png = os.path.join(self.tmp, "mask.png")
        self.ref, _ = self.render("truth", ["--method", "raytrace", "--aa", TRUTH_AA, "--mask", mask_png])
        w, h, c, data = mirage_png.decode(mask_png)
        self.mask = self.np.frombuffer(data, self.np.uint8).reshape(h, w, c)[..., 0]

    def measure(self, img):
        """Mean FLIP of img against the truth: the frame and each kind of window present."""
        err, mean, _ = self.flip.evaluate(self.ref, img, "LDR", applyMagma=False)
        err = err[..., 0]
        m = {"frame": float(mean)}
        for value, kind in KINDS:
            sel = self.mask == value
            if sel.sum() > 0:
                m[kind] = float(err[sel].mean())
                m[kind + "_pixels"] = int(sel.sum())
        return m

    def raster(self, method, aa):
        img, st = self.render("%s_aa%s" % (method, aa), ["--vobj", method, "--aa", aa])
        m = self.measure(img)
        for k in ("rays", "virtual_vertices", "regen_ms", "portal_pixels"):
            m[k] = st[k]
        for k in ("vobj_rays", "vobj_paths", "vobj_vertices", "vobj_bytes"):
            if k in st:
                m[k] = st[k]
        return m


def judged(m, kind):
    return kind in m and (kind == "frame" or m[kind + "_pixels"] >= MIN_PIXELS)


def check_aa4(row):
    """Table 1: the default method at --aa 4 within the thresholds."""
    mi = row["methods"]["mirage"]
    return ["aa 4: %s %.4f > %.2f" % (k, mi[k], THRESHOLDS[k]) for k in MEASURES
            if judged(mi, k) and mi[k] > THRESHOLDS[k]]


def check_aa1(row):
    """Table 2: the default method at --aa 1 within the reference's own --aa 1 error + FLOOR_MARGIN."""
    mi, floor = row["aa1"]["mirage"], row["aa1"]["reference"]
    return ["aa 1: %s %.4f > floor %.4f + %.2f" % (k, mi[k], floor[k], FLOOR_MARGIN) for k in MEASURES
            if judged(mi, k) and k in floor and mi[k] > floor[k] + FLOOR_MARGIN]


def describe(row):
    mi, pa = row["methods"]["mirage"], row["methods"]["paper"]
    a1, fl, p1 = row["aa1"]["mirage"], row["aa1"]["reference"], row["aa1"]["paper"]
    lines = []
    for k in MEASURES:
        if k not in mi:
            continue
        px = "" if k == "frame" else ", %d px" % mi[k + "_pixels"]
        lines.append("%-6s aa 4: %.4f (paper %.4f)   aa 1: %.4f (paper %.4f, floor %.4f)%s" %
                     (k, mi[k], pa.get(k, float("nan")), a1[k], p1.get(k, float("nan")), fl.get(k, float("nan")), px))
    return lines


def summary(results):
    """The two tables over every case: worst (mean) per measure."""
    def stat(get):
        vals = [v for v in (get(r) for r in results) if v is not None]
        return "%.4f (%.4f)" % (max(vals), sum(vals) / len(vals)) if vals else "-"

    def val(r, table, method, k):
        m = r["methods"][method] if table == "aa4" else r["aa1"][method]
        mm = r["methods"]["mirage"]
        return m[k] if k in m and judged(mm, k) else None

    out = ["", "table 1: raster --aa 4 against the --aa 4 truth, worst (mean)",
           "%-8s %-9s %-18s %-18s" % ("measure", "threshold", "Mirage", "paper")]
    for k in MEASURES:
        out.append("%-8s %-9.2f %-18s %-18s" % (k, THRESHOLDS[k], stat(lambda r: val(r, "aa4", "mirage", k)),
                                               stat(lambda r: val(r, "aa4", "paper", k))))
    out += ["", "table 2: raster --aa 1 against the same truth, beside the reference's --aa 1 (the floor)",
            "%-8s %-18s %-18s %-18s %-18s" % ("measure", "floor", "Mirage", "Mirage - floor", "paper")]
    for k in MEASURES:
        def over(r, k=k):
            a, f = val(r, "aa1", "mirage", k), val(r, "aa1", "reference", k)
            return None if a is None or f is None else a - f
        out.append("%-8s %-18s %-18s %-18s %-18s" % (k, stat(lambda r: val(r, "aa1", "reference", k)),
                                                   stat(lambda r: val(r, "aa1", "mirage", k)), stat(over),
                                                   stat(lambda r: val(r, "aa1", "paper", k))))
    return out


def cases():
    out = []
    for lvl in LEVELS:
        with open(os.path.join(SRC, "levels", lvl, lvl + ".json")) as f:
            doc = json.load(f)
        for cam in sorted(doc.get("cameras", {})):
            for shading in ("unlit", "lit"):
                out.append((lvl, cam, shading))
    return out


def main():
    if not mirage_frametest.have_numpy_and_flip(SRC):
        if mirage_frametest.in_ci():
            print("1..1\nnot ok 1 - flip-evaluator and numpy are missing (CI: a failure; ./dev.sh test makes .venv)")
            return 1
        print("1..0 # SKIP flip-evaluator not installed (./dev.sh test makes .venv)")
        return 0
    import numpy as np
    import flip_evaluator as flip

    todo = cases()
    results, failures = [], 0
    print("1..%d" % len(todo))
    with tempfile.TemporaryDirectory() as tmp:
        for n, (lvl, cam, shading) in enumerate(todo, 1):
            diag = []
            try:
                fr = Frames(np, flip, tmp, lvl, cam, shading)
                fr.truth()
                row = {"level": lvl, "camera": cam, "shading": shading,
                       "methods": {m: fr.raster(m, "4") for m in METHODS},
                       "aa1": {m: fr.raster(m, "1") for m in METHODS}}
                ref1, _ = fr.render("reference_aa1", ["--method", "raytrace"])
                row["aa1"]["reference"] = fr.measure(ref1)
                results.append(row)
                diag = describe(row)
                bad = check_aa4(row) + check_aa1(row)
                if fr.errors:
                    bad.append("error lines on stderr: %s" % fr.errors[:3])
                diag.extend(bad)
                ok = not bad
            except Exception as e:  # a crash of the test or of mirage is a failure too
                diag.append("%s: %s" % (type(e).__name__, e))
                ok = False
            print("%s %d - %s %s %s" % ("ok" if ok else "not ok", n, lvl, cam, shading))
            for d in diag:
                print("# " + d)
            failures += 0 if ok else 1
    for line in summary(results):
        print("# " + line)
    out = os.environ.get("MIRAGE_ACCURACY_JSON", "accuracy.json")
    with open(out, "w") as f:
        json.dump({"size": SIZE, "truth_aa": int(TRUTH_AA), "thresholds": THRESHOLDS, "floor_margin": FLOOR_MARGIN,
                   "results": results}, f, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
