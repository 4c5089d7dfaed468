#!/usr/bin/env python3
"""chart.py: Mirage's benchmark JSON as PNG charts.

    tools/chart.py [--bench DIR] [--accuracy FILE] [--out DIR] [--plain]

Reads what exists of
  build/accuracy.json   (tests/test_accuracy.py)   -> speed_accuracy.png: per method (mirage, paper),
                         mean FLIP in the curved-mirror and glass windows against rays cast and
                         against regeneration time, one point per camera and shading
  bench/vobj.json       (tools/bench_vobj.py)      -> vobj_cost.png: per camera and shading, FLIP
                         against the --aa 4 truth over the curved/glass window pixels against
                         casts per window pixel, and against bytes per window pixel and layer,
                         before -> after; with --sweep, FLIP against bytes along the tolerance
  bench/vobj_gen.json   (mirage-bench-vobj)        -> vobj_efficiency.png: generation against raw
                         Embree on the same rays, per camera (target 60 %)
  bench/vobj_gen.json, bench/regen.json            -> speedup.png: speed-up against worker threads
                         (regeneration time and latency, and the window's regeneration latency)
  bench/frames.json, bench/frames_unlit.json (mirage-bench-frames) -> frames.png: frame time of
                         each configuration over flat, per camera
  bench/regen.json      (tools/bench_regen.sh)      -> regen.png: the window's p99 while regenerating
                         over its median standing still, per thread count (target 1.5)
and writes the PNGs to --out (default bench/). Charts whose input is missing are skipped.

Uses matplotlib when it can be imported (.venv/bin/pip install matplotlib); otherwise, or with
--plain, draws the same charts with a small standard-library rasteriser and PNG writer (5x7
font, no antialiasing). Nothing in the tests needs this tool.
"""
import argparse
import json
import math
import os
import struct
import sys
import zlib

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]


# ---- chart specs: plain data that both back ends draw ----------------------------------------
# A figure is {"title", "panels": [panel]}; a panel is
#   {"kind": "xy"|"bar", "title", "xlabel", "ylabel", "xlog": bool, "ylog": bool,
#    "series": [{"label", "x": [...], "y": [...], "line": bool}]   (xy)
#    "categories": [...], "series": [{"label", "y": [...]}]        (bar: one value per category)
#    "hlines": [{"y", "label"}]}


def load(path):
    if not path or not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def vo_flip(m):
    """Mean FLIP over a method's curved-mirror and glass windows (pixel-weighted), or None."""
    num = den = 0.0
    for kind in ("curved", "glass"):
        if kind in m and m.get(kind + "_pixels", 0) > 0:
            num += m[kind] * m[kind + "_pixels"]
            den += m[kind + "_pixels"]
    return num / den if den else None


def speed_accuracy(acc):
    panels = []
    for xkey, xlabel in (("rays", "rays cast (per frame)"), ("regen_ms", "regeneration ms (trace + assembly)")):
        series = []
        for mi, method in enumerate(("mirage", "paper")):
            xs, ys = [], []
            for row in acc.get("results", []):
                m = row.get("methods", {}).get(method)
                if not m or m.get(xkey, 0) <= 0:
                    continue
                f = vo_flip(m)
                if f is None:
                    continue
                xs.append(m[xkey])
                ys.append(f)
            series.append({"label": method, "x": xs, "y": ys, "line": False})
        panels.append({"kind": "xy", "title": "FLIP against " + xkey, "xlabel": xlabel,
                       "ylabel": "mean FLIP, curved + glass windows", "xlog": True, "series": series,
                       "hlines": [{"y": acc.get("thresholds", {}).get("curved", 0.05), "label": "curved target"}]})
    return {"title": "Speed against accuracy (%s, every camera, lit and unlit)" % acc.get("size", ""),
            "panels": panels}


def vobj_cost(doc):
    """Cost against accuracy per camera and shading: one point for this build, one for the baseline."""
    rows = doc.get("rows", [])
    if not rows:
        return None
    series = []
    for which, label in (("before", "before (%s)" % (doc.get("baseline") or "baseline")), ("after", "this build")):
        xs, ys, bx, by = [], [], [], []
        for r in rows:
            m = r.get(which)
            if not m or m.get("casts_per_px") is None:
                continue
            f = m.get("flip", {}).get(r.get("kind", "curved"))
            if f is None:
                continue
            b = m.get("bytes_per_px_layer", m.get("bytes_per_px"))
            xs.append(m["casts_per_px"])
            ys.append(f)
            if b:
                bx.append(b)
                by.append(f)
        if xs:
            series.append((label, xs, ys, bx, by))
    if not series:
        return None
    ref = [(r["reference_casts_per_px"], r["reference_flip"].get(r.get("kind", "curved")))
           for r in rows if r.get("reference_casts_per_px") and r.get("reference_flip")]
    ref = [(x, y) for x, y in ref if y is not None]
    panels = [
        {"kind": "xy", "title": "accuracy against cost", "xlabel": "casts per curved/glass window pixel",
         "ylabel": "mean FLIP against the --aa 4 truth", "xlog": True,
         "series": [{"label": l, "x": xs, "y": ys, "line": False} for l, xs, ys, _, _ in series] +
                   [{"label": "reference tracer, 1 sample per pixel", "x": [x for x, _ in ref],
                     "y": [y for _, y in ref], "line": False}],
         "hlines": []},
        {"kind": "xy", "title": "error against size: the old mesh and the new", "xlabel":
         "GPU bytes per window pixel and layer", "ylabel": "mean FLIP against the --aa 4 truth", "xlog": True,
         "series": [{"label": l, "x": bx, "y": by, "line": False} for l, _, _, bx, by in series], "hlines": []},
    ]
    sweeps = [r for r in rows if r.get("sweep")]
    if sweeps:
        panels.append({
            "kind": "xy", "title": "against the tolerance (lit; points at tau = %s px)" % ", ".join(
                "%g" % p["tolerance"] for p in sweeps[0]["sweep"]),
            "xlabel": "GPU bytes per window pixel and layer", "ylabel": "mean FLIP against the --aa 4 truth",
            "xlog": True,
            "series": [{"label": "%s %s" % (r["level"], r["camera"]),
                        "x": [p["bytes_per_px"] for p in r["sweep"]], "y": [p["flip"] for p in r["sweep"]],
                        "line": True} for r in sweeps], "hlines": []})
    return {"title": "Virtual objects: cost and accuracy per camera and shading (%s)" % doc.get("size", ""),
            "panels": panels}


def vobj_efficiency(vobj):
    cases = vobj.get("generation", {}).get("cases", [])
    cats = ["%s %s" % (c["level"], c["camera"]) for c in cases] + ["all"]
    tot = vobj.get("generation", {}).get("total", {})
    eff = [100 * c["efficiency"] for c in cases] + [100 * tot.get("efficiency", 0)]
    pkt = [100 * c["efficiency_vs_packets"] for c in cases] + [100 * tot.get("efficiency_vs_packets", 0)]
    cpu = [100 * c.get("efficiency_cpu", 0) for c in cases] + [100 * tot.get("efficiency_cpu", 0)]
    return {"title": "Virtual-object generation against raw Embree on the same rays (one thread, %dx%d)" % (
        vobj.get("width", 0), vobj.get("height", 0)),
            "panels": [{"kind": "bar", "title": "generation speed / raw speed", "xlabel": "",
                        "ylabel": "% of raw Embree rays/s", "categories": cats,
                        "series": [{"label": "vs ray_cast", "y": eff},
                                   {"label": "vs ray_cast, thread CPU time", "y": cpu},
                                   {"label": "vs packets of 16", "y": pkt}],
                        "hlines": [{"y": 60, "label": "target 60 %"}]}]}


def speedup(vobj, regen):
    series, cores, maxn = [], None, 1
    if vobj and vobj.get("threads", {}).get("results"):
        res = vobj["threads"]["results"]
        cores = vobj.get("cores")
        xs = [r["threads"] for r in res]
        maxn = max(maxn, max(xs))
        series.append({"label": "vob_system: path time", "x": xs, "y": [r["speedup"] for r in res], "line": True})
        series.append({"label": "vob_system: median latency", "x": xs, "y": [r["latency_speedup"] for r in res],
                       "line": True})
    if regen and regen.get("runs"):
        rs = [r for r in regen["runs"] if "latency_speedup" in r]
        if rs:
            cores = cores or regen.get("cores")
            xs = [r["threads"] for r in rs]
            maxn = max(maxn, max(xs))
            series.append({"label": "window: regen latency", "x": xs, "y": [r["latency_speedup"] for r in rs],
                           "line": True})
    if not series:
        return None
    ideal = list(range(1, maxn + 1))
    series.append({"label": "ideal (%s cores)" % (cores or "?"), "x": ideal,
                   "y": [min(n, cores or n) for n in ideal], "line": True, "dashed": True})
    return {"title": "Speed-up against worker threads (funhouse tour, 1 thread = 1)",
            "panels": [{"kind": "xy", "title": "", "xlabel": "worker threads", "ylabel": "speed-up",
                        "series": series, "hlines": []}]}


def frames(fr_lit, fr_unlit):
    panels = []
    for doc in (fr_lit, fr_unlit):
        if not doc:
            continue
        res = doc.get("results", [])
        cams = []
        for r in res:
            if r["camera"] not in cams:
                cams.append(r["camera"])
        cfgs = []
        for r in res:
            if r["config"] not in cfgs:
                cfgs.append(r["config"])
        series = []
        for cfg in cfgs:
            ys = []
            for cam in cams:
                v = [r["ratio_to_flat"] for r in res if r["camera"] == cam and r["config"] == cfg]
                ys.append(v[0] if v else 0)
            series.append({"label": cfg, "y": ys})
        panels.append({"kind": "bar", "title": "%s, %s" % (doc.get("level", ""), doc.get("shading", "")),
                       "xlabel": "camera", "ylabel": "frame time / flat", "categories": cams, "series": series,
                       "hlines": [{"y": 1.0, "label": "flat"}]})
    if not panels:
        return None
    return {"title": "Frame time with mirrors over flat (median, %sx%s)" % (
        (fr_lit or fr_unlit).get("width", ""), (fr_lit or fr_unlit).get("height", "")), "panels": panels}


def regen_chart(regen):
    rs = [r for r in regen.get("runs", []) if "p99_ratio" in r]
    if not rs:
        return None
    cats = ["%d thread%s" % (r["threads"], "" if r["threads"] == 1 else "s") for r in rs]
    return {"title": "Window while regenerating: funhouse, %d frames, 1280x720" % regen.get("frames", 0),
            "panels": [{"kind": "bar", "title": "moving eye against standing still", "xlabel": "",
                        "ylabel": "ratio to median standing still", "categories": cats,
                        "series": [{"label": "p99 moving", "y": [r["p99_ratio"] for r in rs]},
                                   {"label": "median moving", "y": [r["median_ratio"] for r in rs]}] +
                                  ([{"label": "p99 moving / p99 frozen (regeneration off)",
                                     "y": [r["p99_frozen_ratio"] for r in rs]}]
                                   if all("p99_frozen_ratio" in r for r in rs) else []),
                        "hlines": [{"y": regen.get("target_p99_ratio", 1.5), "label": "target p99"}]}]}


# ---- matplotlib back end ------------------------------------------------------------------------
def draw_mpl(fig_spec, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = fig_spec["panels"]
    fig, axes = plt.subplots(1, len(panels), figsize=(max(6.4 * len(panels), 9.6), 5.2), squeeze=False)
    for ax, p in zip(axes[0], panels):
        if p["kind"] == "xy":
            for i, s in enumerate(p["series"]):
                style = "--" if s.get("dashed") else "-"
                if s.get("line"):
                    ax.plot(s["x"], s["y"], style, marker="o", color=COLOURS[i % len(COLOURS)], label=s["label"])
                else:
                    ax.scatter(s["x"], s["y"], color=COLOURS[i % len(COLOURS)], label=s["label"], s=22)
            if p.get("xlog"):
                ax.set_xscale("log")
            if p.get("ylog"):
                ax.set_yscale("log")
        else:
            n, cats = len(p["series"]), p["categories"]
            w = 0.8 / max(n, 1)
            for i, s in enumerate(p["series"]):
                ax.bar([k + (i - (n - 1) / 2) * w for k in range(len(cats))], s["y"], w,
                       color=COLOURS[i % len(COLOURS)], label=s["label"])
            ax.set_xticks(range(len(cats)))
            ax.set_xticklabels(cats, rotation=30 if len(cats) > 3 else 0, ha="right" if len(cats) > 3 else "center")
        for h in p.get("hlines", []):
            ax.axhline(h["y"], color="#444444", linestyle=":", linewidth=1)
            ax.annotate(h["label"], (0.99, h["y"]), xycoords=("axes fraction", "data"), ha="right", va="bottom",
                        fontsize=8, color="#444444")
        ax.set_title(p.get("title", ""))
        ax.set_xlabel(p.get("xlabel", ""))
        ax.set_ylabel(p.get("ylabel", ""))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(fig_spec["title"], fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---- standard-library back end ------------------------------------------------------------------
FONT = {  # 5x7 glyphs, one string of 5 bits per row
    "0": "01110 10001 10011 10101 11001 10001 01110", "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111", "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010", "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110", "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110", "9": "01110 10001 10001 01111 00001 00010 01100",
    "A": "01110 10001 10001 11111 10001 10001 10001", "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110", "D": "11100 10010 10001 10001 10001 10010 11100",
    "E": "11111 10000 10000 11110 10000 10000 11111", "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111", "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110", "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001", "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001", "N": "10001 10001 11001 10101 10011 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110", "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101", "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110", "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110", "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010", "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 10001 01010 00100 00100 00100", "Z": "11111 00001 00010 00100 01000 10000 11111",
    " ": "00000 00000 00000 00000 00000 00000 00000", ".": "00000 00000 00000 00000 00000 01100 01100",
    ",": "00000 00000 00000 00000 01100 00100 01000", "-": "00000 00000 00000 11111 00000 00000 00000",
    "+": "00000 00100 00100 11111 00100 00100 00000", "%": "11000 11001 00010 00100 01000 10011 00011",
    ":": "00000 01100 01100 00000 01100 01100 00000", "/": "00000 00001 00010 00100 01000 10000 00000",
    "(": "00010 00100 01000 01000 01000 00100 00010", ")": "01000 00100 00010 00010 00010 00100 01000",
    "=": "00000 00000 11111 00000 11111 00000 00000", "<": "00010 00100 01000 10000 01000 00100 00010",
    ">": "01000 00100 00010 00001 00010 00100 01000", "_": "00000 00000 00000 00000 00000 00000 11111",
    "*": "00000 00100 10101 01110 10101 00100 00000", "?": "11111 10001 10001 10001 10001 10001 11111",
}


def hex_rgb(h):
    return (int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16))


class Canvas:
    def __init__(self, w, h):
        self.w, self.h = w, h
        self.px = bytearray(b"\xff" * (w * h * 3))

    def dot(self, x, y, c):
        if 0 <= x < self.w and 0 <= y < self.h:
            i = (y * self.w + x) * 3
            self.px[i:i + 3] = bytes(c)

    def rect(self, x0, y0, x1, y1, c):
        x0, x1 = max(0, min(x0, x1)), min(self.w, max(x0, x1))
        y0, y1 = max(0, min(y0, y1)), min(self.h, max(y0, y1))
        row = bytes(c) * (x1 - x0)
        for y in range(y0, y1):
            i = (y * self.w + x0) * 3
            self.px[i:i + len(row)] = row

    def line(self, x0, y0, x1, y1, c, dash=0):
        dx, dy = abs(x1 - x0), -abs(y1 - y0)
        sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
        err, n = dx + dy, 0
        while True:
            if not dash or (n // dash) % 2 == 0:
                self.dot(x0, y0, c)
            n += 1
            if x0 == x1 and y0 == y1:
                break
            e2 = 2 * err
            if e2 >= dy:
                err += dy
                x0 += sx
            if e2 <= dx:
                err += dx
                y0 += sy

    def text(self, x, y, s, c=(0, 0, 0), scale=1):
        for ch in s.upper():
            rows = FONT.get(ch, FONT["?"]).split()
            for ry, bits in enumerate(rows):
                for rx, b in enumerate(bits):
                    if b == "1":
                        self.rect(x + rx * scale, y + ry * scale, x + (rx + 1) * scale, y + (ry + 1) * scale, c)
            x += 6 * scale

    def png(self, path):
        raw = b"".join(b"\x00" + bytes(self.px[y * self.w * 3:(y + 1) * self.w * 3]) for y in range(self.h))

        def chunk(tag, data):
            return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xffffffff)
        with open(path, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.w, self.h, 8, 2, 0, 0, 0)) +
                    chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def text_width(s, scale=1):
    return 6 * scale * len(s)


def nice_ticks(lo, hi, n=5):
    if hi <= lo:
        hi = lo + 1
    step = 10 ** math.floor(math.log10((hi - lo) / n))
    for m in (1, 2, 5, 10):
        if (hi - lo) / (step * m) <= n:
            step *= m
            break
    k0, k1 = math.floor(lo / step + 1e-9), math.ceil(hi / step - 1e-9)
    return [round(k * step, 12) for k in range(k0, max(k1, k0 + 1) + 1)]


def fmt(v):
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e6:
        return "%gM" % (v / 1e6)
    if a >= 1e4:
        return "%gK" % (v / 1e3)
    return "%g" % float("%.3g" % v)


def draw_panel(cv, p, X0, Y0, W, H):
    L, R, T, B = 70, 20, 30, 80
    x0, x1, y0, y1 = X0 + L, X0 + W - R, Y0 + T, Y0 + H - B
    grey, black = (200, 200, 200), (0, 0, 0)
    cv.text(X0 + L, Y0 + 8, p.get("title", ""), black)
    ys = [v for s in p["series"] for v in s["y"]] + [h["y"] for h in p.get("hlines", [])]
    ylo, yhi = min(ys + [0]), max(ys + [1e-9])
    yt = nice_ticks(ylo, yhi * 1.05)
    ylo, yhi = yt[0], yt[-1]

    def Y(v):
        return int(round(y1 - (v - ylo) / (yhi - ylo) * (y1 - y0)))
    for t in yt:
        cv.line(x0, Y(t), x1, Y(t), grey)
        cv.text(x0 - 6 - text_width(fmt(t)), Y(t) - 3, fmt(t), black)
    if p["kind"] == "xy":
        xs = [v for s in p["series"] for v in s["x"]]
        if not xs:
            xs = [1, 10]
        xlog = p.get("xlog") and min(xs) > 0
        if xlog:
            lo, hi = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)))
            if hi == lo:
                hi += 1
            xt = [10 ** e for e in range(lo, hi + 1)]

            def X(v):
                return int(round(x0 + (math.log10(v) - lo) / (hi - lo) * (x1 - x0)))
        else:
            xt = nice_ticks(min(xs + [0]), max(xs))

            def X(v):
                return int(round(x0 + (v - xt[0]) / (xt[-1] - xt[0]) * (x1 - x0)))
        for t in xt:
            cv.line(X(t), y0, X(t), y1, grey)
            cv.text(X(t) - text_width(fmt(t)) // 2, y1 + 6, fmt(t), black)
        for i, s in enumerate(p["series"]):
            c = hex_rgb(COLOURS[i % len(COLOURS)])
            pts = [(X(x), Y(y)) for x, y in zip(s["x"], s["y"]) if not xlog or x > 0]
            if s.get("line"):
                for a, b in zip(pts, pts[1:]):
                    cv.line(a[0], a[1], b[0], b[1], c, dash=4 if s.get("dashed") else 0)
            for x, y in pts:
                cv.rect(x - 2, y - 2, x + 3, y + 3, c)
    else:
        cats, n = p["categories"], len(p["series"])
        slot = (x1 - x0) / max(len(cats), 1)
        bw = max(2, int(slot * 0.8 / max(n, 1)))
        for k, cat in enumerate(cats):
            cx = int(x0 + slot * (k + 0.5))
            for i, s in enumerate(p["series"]):
                bx = int(cx + (i - n / 2) * bw)
                cv.rect(bx, Y(s["y"][k]), bx + bw - 1, Y(max(ylo, 0)), hex_rgb(COLOURS[i % len(COLOURS)]))
            # Category names, wrapped on spaces, under their bars.
            for j, word in enumerate(cat.split(" ")[:3]):
                cv.text(cx - text_width(word) // 2, y1 + 6 + 10 * j, word, black)
    for h in p.get("hlines", []):
        cv.line(x0, Y(h["y"]), x1, Y(h["y"]), (60, 60, 60), dash=3)
        cv.text(x1 - text_width(h["label"]), Y(h["y"]) - 10, h["label"], (60, 60, 60))
    cv.line(x0, y0, x0, y1, black)
    cv.line(x0, y1, x1, y1, black)
    cv.text(x0, y1 + 40, p.get("xlabel", ""), black)
    cv.text(X0 + 4, Y0 + 18, p.get("ylabel", ""), (90, 90, 90))
    # Legend, under the axis label.
    lx = x0
    for i, s in enumerate(p["series"]):
        c = hex_rgb(COLOURS[i % len(COLOURS)])
        cv.rect(lx, y1 + 58, lx + 8, y1 + 66, c)
        cv.text(lx + 12, y1 + 59, s["label"], black)
        lx += 12 + text_width(s["label"]) + 16


def draw_plain(fig_spec, path):
    panels = fig_spec["panels"]
    PW, PH = 640, 480
    cv = Canvas(PW * len(panels), PH + 30)
    cv.text(10, 8, fig_spec["title"], (0, 0, 0), 2 if text_width(fig_spec["title"], 2) < cv.w - 20 else 1)
    for i, p in enumerate(panels):
        draw_panel(cv, p, i * PW, 30, PW, PH)
    cv.png(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    ap.add_argument("--bench", default=os.path.join(src, "bench"), help="where the benchmark JSON is")
    ap.add_argument("--accuracy", default=os.path.join(src, "build", "accuracy.json"))
    ap.add_argument("--out", default=None, help="where the PNGs go (default: --bench)")
    ap.add_argument("--plain", action="store_true", help="the standard-library PNG writer even with matplotlib")
    a = ap.parse_args()
    out = a.out or a.bench
    os.makedirs(out, exist_ok=True)
    draw, backend = draw_plain, "plain PNG writer"
    if not a.plain:
        try:
            import matplotlib  # noqa: F401
            draw, backend = draw_mpl, "matplotlib"
        except ImportError:
            pass

    def b(name):
        return load(os.path.join(a.bench, name))
    acc, vobj, cost, regen = load(a.accuracy), b("vobj_gen.json"), b("vobj.json"), b("regen.json")
    charts = [
        ("speed_accuracy.png", speed_accuracy(acc) if acc else None, a.accuracy),
        ("vobj_cost.png", vobj_cost(cost) if cost else None, "vobj.json"),
        ("vobj_efficiency.png", vobj_efficiency(vobj) if vobj and vobj.get("generation") else None, "vobj_gen.json"),
        ("speedup.png", speedup(vobj, regen), "vobj_gen.json or regen.json"),
        ("frames.png", frames(b("frames.json"), b("frames_unlit.json")), "frames.json"),
        ("regen.png", regen_chart(regen) if regen else None, "regen.json"),
    ]
    made = 0
    for name, spec, needs in charts:
        if not spec:
            print("chart.py: %s skipped (no %s)" % (name, needs))
            continue
        path = os.path.join(out, name)
        draw(spec, path)
        made += 1
        print("chart.py: wrote %s (%s)" % (path, backend))
    return 0 if made else 1


if __name__ == "__main__":
    sys.exit(main())
