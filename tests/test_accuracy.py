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

The paper's placement (--vobj paper) is asserted too, so that an ignored
option cannot pass for it: in every judged curved and glass window its mean
FLIP at --aa 4 lies in PAPER_BAND (measured 0.41 to 0.92 on this build's
cameras) and is at least PAPER_RATIO (5) times Mirage's (measured 13.7x at
the least): the shipped levels' receivers are coarse (walls and floors of a
few large triangles), which its nearest-vertex snapping cannot follow.

3. An independent truth for the optics: Mitsuba 3's unlit frames of every
   camera (tests/data/mitsuba, rendered by tools/mitsuba_truth.py with an
   integrator that shares no code with trc), against which the tracer's
   --aa 4 truth and the raster at --aa 4 are measured on unlit cases. The
   floor of that comparison is its mean FLIP on the pixels whose centre ray
   sees a diffuse surface directly (mask 0: texture filtering, the engine's
   resizing of textures to one array size, float rounding). Thresholds:
     tracer, each kind of window   <= that camera's floor + 0.005
     raster, each measure          <= the table 1 threshold + that floor
   A level whose files no longer hash to what the references were rendered
   from fails with the command that renders them again.

In a sanitizer tree (MIRAGE_QUICK=1) one camera a level in one shading
(mirage_frametest.QUICK_CAMERAS and QUICK_SHADING: both shadings, and the
Mitsuba comparison, among them), the same checks.

Needs numpy and flip-evaluator: from a virtualenv at MIRAGE_SOURCE/.venv
(./dev.sh test makes it) when the running Python lacks them. Without them the
test skips locally and fails in CI.
"""
import functools
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_frametest  # noqa: E402
import mirage_png  # noqa: E402
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools"))
import mitsuba_truth  # noqa: E402  (standard library only until its main() runs)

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
PAPER_BAND = (0.30, 0.98)
PAPER_RATIO = 5.0
MITSUBA_DIR = os.path.join(SRC, "tests", "data", "mitsuba")
MITSUBA_MARGIN = 0.005
DIRECT = 0  # the mask value of pixels whose centre ray sees a diffuse surface (or the background) directly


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

    def measure(self, img, ref=None):
        """Mean FLIP of img against the truth (or ref): the frame and each kind of window present."""
        err, mean, _ = self.flip.evaluate(self.ref if ref is None else ref, img, "LDR", applyMagma=False)
        err = err[..., 0]
        m = {"frame": float(mean)}
        if ref is not None:
            m["direct"] = float(err[self.mask == DIRECT].mean())
        for value, kind in KINDS:
            sel = self.mask == value
            if sel.sum() > 0:
                m[kind] = float(err[sel].mean())
                m[kind + "_pixels"] = int(sel.sum())
        return m

    def raster(self, method, aa):
        img, st = self.render("%s_aa%s" % (method, aa), ["--vobj", method, "--aa", aa])
        if method == "mirage" and aa == TRUTH_AA:
            self.mirage_aa4 = img
        m = self.measure(img)
        for k in ("rays", "virtual_vertices", "regen_ms", "portal_pixels"):
            m[k] = st[k]
        for k in ("vobj_rays", "vobj_paths", "vobj_vertices", "vobj_bytes"):
            if k in st:
                m[k] = st[k]
        return m


def read_png16(np, path):
    w, h, c, data = mirage_png.decode_depth(path, 16)
    return np.frombuffer(data, ">u2").reshape(h, w, c)[..., :3].astype(np.float32) / 65535.0


@functools.lru_cache(maxsize=None)
def mitsuba_level(lvl):
    """A level's entry in the Mitsuba manifest, once its files are known to hash to what it was rendered
    from; read and hashed once per level, however many cameras it has."""
    man_path = os.path.join(MITSUBA_DIR, "manifest.json")
    if not os.path.exists(man_path):
        raise RuntimeError("%s is missing: run ./dev.sh truth" % man_path)
    with open(man_path) as f:
        man = json.load(f)
    entry = man.get("levels", {}).get(lvl)
    again = "./dev.sh truth %s" % lvl
    if man.get("size") != SIZE:
        raise RuntimeError("Mitsuba references are %s, the test renders %s: run %s" % (man.get("size"), SIZE, again))
    have = mitsuba_truth.level_hash(os.path.join(SRC, "levels", lvl))
    if not entry or entry.get("hash") != have:
        raise RuntimeError("levels/%s changed since its Mitsuba references were rendered (hash %s, references %s): "
                           "run %s and commit tests/data/mitsuba" %
                           (lvl, have[:12], (entry or {}).get("hash", "none")[:12], again))
    return entry


def mitsuba_reference(np, lvl, cam):
    """The committed Mitsuba frame of a camera, or a failure that says how to render it again."""
    entry = mitsuba_level(lvl)
    if cam not in entry.get("cameras", {}):
        raise RuntimeError("no Mitsuba reference for %s %s: run ./dev.sh truth %s" % (lvl, cam, lvl))
    return read_png16(np, os.path.join(MITSUBA_DIR, entry["cameras"][cam]))


def check_paper(row):
    """The paper's placement in its band and PAPER_RATIO times Mirage's error, in each judged curved/glass window."""
    mi, pa = row["methods"]["mirage"], row["methods"]["paper"]
    bad = []
    for k in ("curved", "glass"):
        if not judged(mi, k):
            continue
        if not PAPER_BAND[0] <= pa[k] <= PAPER_BAND[1]:
            bad.append("paper: %s %.4f outside [%.2f, %.2f]" % (k, pa[k], PAPER_BAND[0], PAPER_BAND[1]))
        if pa[k] < PAPER_RATIO * mi[k]:
            bad.append("paper: %s %.4f < %.0f x Mirage's %.4f" % (k, pa[k], PAPER_RATIO, mi[k]))
    return bad


def check_mitsuba(row):
    """Table 3: the tracer within the comparison's floor + MITSUBA_MARGIN in every window; the raster
    within table 1's thresholds + that floor."""
    if "mitsuba" not in row:
        return []
    tr, ra = row["mitsuba"]["reference"], row["mitsuba"]["mirage"]
    floor = tr["direct"]
    bad = ["Mitsuba: tracer %s %.4f > floor %.4f + %.3f" % (k, tr[k], floor, MITSUBA_MARGIN)
           for _, k in KINDS if judged(tr, k) and tr[k] > floor + MITSUBA_MARGIN]
    bad += ["Mitsuba: raster %s %.4f > %.2f + floor %.4f" % (k, ra[k], THRESHOLDS[k], floor)
            for k in MEASURES if judged(ra, k) and ra[k] > THRESHOLDS[k] + floor]
    return bad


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
    if "mitsuba" in row:
        tr, ra = row["mitsuba"]["reference"], row["mitsuba"]["mirage"]
        lines.append("Mitsuba: floor (direct pixels) %.4f; tracer %s; raster %s" % (
            tr["direct"], " ".join("%s %.4f" % (k, tr[k]) for k in MEASURES if k in tr),
            " ".join("%s %.4f" % (k, ra[k]) for k in MEASURES if k in ra)))
    return lines


def summary(results):
    """The three tables over every case: worst (mean) per measure."""
    def stat(get, rows=results):
        vals = [v for v in (get(r) for r in rows) if v is not None]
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
    mits = [r for r in results if "mitsuba" in r]

    def mval(r, who, k):
        m = r["mitsuba"][who]
        return m[k] if k in m and (k in ("frame", "direct") or judged(r["methods"]["mirage"], k)) else None

    def mover(r, who, k):
        v = mval(r, who, k)
        return None if v is None else v - r["mitsuba"]["reference"]["direct"]
    out += ["", "table 3: unlit, against Mitsuba 3 (tests/data/mitsuba), worst (mean); floor = direct pixels",
            "%-8s %-18s %-18s %-18s %-18s" % ("measure", "tracer", "tracer - floor", "raster", "raster - floor")]
    for k in ["direct"] + MEASURES:
        out.append("%-8s %-18s %-18s %-18s %-18s" % (
            k, stat(lambda r: mval(r, "reference", k), mits), stat(lambda r: mover(r, "reference", k), mits),
            stat(lambda r: mval(r, "mirage", k), mits), stat(lambda r: mover(r, "mirage", k), mits)))
    return out


def cases():
    return [(lvl, cam, shading) for lvl, cam in mirage_frametest.cameras(SRC, LEVELS) for shading in ("unlit", "lit")
            if not mirage_frametest.quick() or mirage_frametest.QUICK_SHADING[lvl] == shading]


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
    print("1..%d" % len(todo), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        def run(n, lvl, cam, shading):
            """One case in a folder of its own: (ok, row or None, diagnostics)."""
            case_tmp = os.path.join(tmp, str(n))
            os.mkdir(case_tmp)
            try:
                fr = Frames(np, flip, case_tmp, lvl, cam, shading)
                fr.truth()
                row = {"level": lvl, "camera": cam, "shading": shading,
                       "methods": {m: fr.raster(m, "4") for m in METHODS},
                       "aa1": {m: fr.raster(m, "1") for m in METHODS}}
                ref1, _ = fr.render("reference_aa1", ["--method", "raytrace"])
                row["aa1"]["reference"] = fr.measure(ref1)
                if shading == "unlit":
                    mits = mitsuba_reference(np, lvl, cam)
                    row["mitsuba"] = {"reference": fr.measure(fr.ref, mits), "mirage": fr.measure(fr.mirage_aa4, mits)}
                bad = check_aa4(row) + check_aa1(row) + check_paper(row) + check_mitsuba(row)
                if fr.errors:
                    bad.append("error lines on stderr: %s" % fr.errors[:3])
                return not bad, row, describe(row) + bad
            except Exception as e:  # a crash of the test or of mirage is a failure too
                return False, None, ["%s: %s" % (type(e).__name__, e)]

        for n, (lvl, cam, shading), (ok, row, diag) in mirage_frametest.each_case(todo, run):
            if row:
                results.append(row)
            print("%s %d - %s %s %s" % ("ok" if ok else "not ok", n, lvl, cam, shading))
            for d in diag:
                print("# " + d)
            sys.stdout.flush()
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
