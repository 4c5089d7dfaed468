#!/usr/bin/env python3
"""chart.py: Mirage's benchmark and accuracy JSON as PNG charts, drawn with matplotlib.

    .venv/bin/python3 tools/chart.py [--bench DIR] [--accuracy FILE] [--out DIR]

Reads what exists of (in --bench, default bench/)
  accuracy.json (tests/test_accuracy.py; --accuracy) -> speed_accuracy.png: per method (Mirage, the
                 paper's placement), mean FLIP in the curved-mirror and glass windows against rays cast
                 and against regeneration time, one point per camera and shading
  vobj.json     (tools/bench_vobj.py)      -> vobj_cost.png: per camera and shading, FLIP against the
                 --aa 4 truth over the curved/glass window pixels against casts per window pixel, and
                 against bytes per window pixel and layer, before -> after; with --sweep, FLIP against
                 bytes along the tolerance
  vobj_gen.json (mirage-bench-vobj)        -> vobj_efficiency.png: generation against raw Embree on
                 the same rays, per camera (target 60 %)
  vobj_gen.json, regen.json                -> speedup.png: speed-up against worker threads
                 (regeneration time and latency, and the window's regeneration latency)
  frames.json, frames_unlit.json (mirage-bench-frames) -> frames.png: frame time of each
                 configuration over flat, per camera
  regen.json    (tools/bench_regen.sh)     -> regen.png: the window's p99 while regenerating over its
                 p99 frozen and its median standing still, per thread count (target 1.5)
  cluster.json  (tools/bench_cluster.py)   -> cluster.png: parallel efficiency against workers for both
                 schedulers beside the paper's Table 1, efficiency against a reply's delay with the
                 bound of one round trip a step, and the disturbance runs (target 90 % at 8 workers)
and writes the PNGs to --out (default: --bench). Each chart's foot names the files it was drawn from
(with their "machine" and "date" where they have them). Charts whose input is missing are skipped;
the exit status is 1 when none was written. `./dev.sh charts` runs it with the venv's Python.
"""
import argparse
import json
import os
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker
except ImportError:
    sys.exit("chart.py: needs matplotlib (./dev.sh charts runs it with .venv's Python, which has it)")

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def load(path):
    if not path or not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


# ---- shared drawing ------------------------------------------------------------------------------
def figure(panels, title, height=5.0):
    fig, axes = plt.subplots(1, panels, figsize=(max(6.4 * panels, 9.6), height), squeeze=False)
    fig.suptitle(title, fontsize=11)
    for ax in axes[0]:
        ax.grid(True, alpha=0.3)
    return fig, axes[0]


def target(ax, y, label):
    ax.axhline(y, color="0.3", linestyle=":", linewidth=1)
    ax.annotate(label, (0.99, y), xycoords=("axes fraction", "data"), ha="right", va="bottom",
                fontsize=8, color="0.3")


def plain_log(axis):
    """A log axis labelled 20, 50, 200 rather than 2 x 10^1."""
    axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
    axis.set_minor_formatter(ticker.LogFormatter(labelOnlyBase=False, minor_thresholds=(1.5, 0.5)))


def legend_below(ax, ncol=1):
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, frameon=False)


def bars(ax, categories, series, fmt="%.2f"):
    """Grouped bars: one group per category, one bar per (label, values) in series, values on top."""
    w = 0.8 / len(series)
    for i, (label, ys) in enumerate(series):
        xs = [k + (i - (len(series) - 1) / 2) * w for k in range(len(categories))]
        ax.bar_label(ax.bar(xs, ys, w, label=label), fmt=fmt, fontsize=7, padding=1)
    tilt = len(categories) > 3
    ax.set_xticks(range(len(categories)), categories, rotation=25 if tilt else 0, ha="right" if tilt else "center")


def save(fig, path, sources):
    """The foot of the chart names its inputs, so that every figure can be checked against them."""
    fig.text(0.005, 0.005, "from " + "; ".join(sources), fontsize=7, color="0.35", ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def source(name, doc):
    where = ", ".join(str(doc[k]) for k in ("machine", "date") if doc.get(k))
    return "%s (%s)" % (name, where) if where else name


# ---- the charts: each takes its JSON documents (None where absent) and returns a figure or None ---
def vo_flip(m):
    """Mean FLIP over a method's curved-mirror and glass windows (pixel-weighted), or None."""
    num = den = 0.0
    for kind in ("curved", "glass"):
        if kind in m and m.get(kind + "_pixels", 0) > 0:
            num += m[kind] * m[kind + "_pixels"]
            den += m[kind + "_pixels"]
    return num / den if den else None


def accuracy_points(acc, method, shading, key):
    pts = []
    for row in acc.get("results", []):
        m = row.get("methods", {}).get(method)
        if row.get("shading") == shading and m and m.get(key, 0) > 0 and vo_flip(m) is not None:
            pts.append((m[key], vo_flip(m)))
    return pts


def speed_accuracy(acc):
    fig, axes = figure(2, "Speed against accuracy: Mirage and the paper's placement (%s, every camera)"
                       % acc.get("size", ""))
    thresholds = acc.get("thresholds", {})
    for ax, key, xlabel, title in zip(axes, ("rays", "regen_ms"),
                                      ("rays cast per frame", "regeneration ms (trace + assembly)"),
                                      ("against rays cast", "against regeneration time")):
        for method, colour in (("mirage", "C0"), ("paper", "C3")):
            for shading, marker in (("unlit", "o"), ("lit", "^")):
                pts = accuracy_points(acc, method, shading, key)
                ax.scatter([x for x, _ in pts], [y for _, y in pts], color=colour, marker=marker, s=24,
                           label="%s, %s" % (method, shading))
        for kind in ("curved", "glass"):
            if kind in thresholds:
                target(ax, thresholds[kind], "%s threshold %g" % (kind, thresholds[kind]))
        ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel="mean FLIP, curved + glass windows",
               title=title)
        ax.legend(fontsize=8, loc="lower left")
    return fig


def cost_points(rows, which, xkey):
    pts = []
    for r in rows:
        m = r.get(which) or {}
        f = m.get("flip", {}).get(r.get("kind", "curved"))
        if f is not None and m.get(xkey) is not None:
            pts.append((m[xkey], f))
    return pts


def before_after(ax, rows, xkey):
    """Each row's before and after, joined by a grey line."""
    before, after = cost_points(rows, "before", xkey), cost_points(rows, "after", xkey)
    if len(before) == len(after):
        for (x0, y0), (x1, y1) in zip(before, after):
            ax.plot([x0, x1], [y0, y1], color="0.8", linewidth=0.8, zorder=1)
    for pts, label, colour in ((before, "before (the --baseline build)", "C0"), (after, "this build", "C3")):
        if pts:
            ax.scatter([x for x, _ in pts], [y for _, y in pts], color=colour, s=22, label=label, zorder=2)


def vobj_cost(doc):
    rows = doc.get("rows", [])
    if not any(r.get("after") for r in rows):
        return None
    sweeps = [r for r in rows if r.get("sweep")]
    fig, axes = figure(3 if sweeps else 2, "Virtual objects: cost and accuracy per camera and shading (%s)"
                       % doc.get("size", ""), height=5.8)
    ylabel = "mean FLIP against the --aa 4 truth"
    before_after(axes[0], rows, "casts_per_px")
    ref = [(r["reference_casts_per_px"], r["reference_flip"].get(r.get("kind", "curved"))) for r in rows
           if r.get("reference_casts_per_px") and r.get("reference_flip")]
    axes[0].scatter([x for x, y in ref if y is not None], [y for _, y in ref if y is not None], color="C2", s=22,
                    label="reference tracer, 1 sample per pixel")
    axes[0].set(xscale="log", xlabel="casts per curved/glass window pixel", ylabel=ylabel,
                title="accuracy against cost")
    before_after(axes[1], rows, "bytes_per_px_layer")
    axes[1].set(xscale="log", xlabel="GPU bytes per window pixel and layer", ylabel=ylabel,
                title="error against size: the old mesh and the new")
    if sweeps:
        vobj_sweep(axes[2], sweeps)
        axes[2].set_ylabel(ylabel)
    for ax in axes:
        plain_log(ax.xaxis)
        legend_below(ax, ncol=2)
    return fig


def vobj_sweep(ax, sweeps):
    taus = ", ".join("%g" % p["tolerance"] for p in sweeps[0]["sweep"])
    for i, r in enumerate(sweeps):
        xs, ys = [p["bytes_per_px"] for p in r["sweep"]], [p["flip"] for p in r["sweep"]]
        ax.plot(xs, ys, "-o", color="C%d" % i, markersize=4, label="%s %s" % (r["level"], r["camera"]))
        ax.plot(xs[:1], ys[:1], "s", color="C%d" % i, markersize=8, markeredgecolor="black")
    ax.plot([], [], "s", color="white", markeredgecolor="black",
            label="square: tau = %g" % sweeps[0]["sweep"][0]["tolerance"])
    ax.set(xscale="log", xlabel="GPU bytes per window pixel and layer",
           title="against the tolerance tau = %s px (lit, shadows off)" % taus)


def vobj_efficiency(gen):
    g = (gen or {}).get("generation")
    if not g or not g.get("cases"):
        return None
    cases, tot = g["cases"], g.get("total", {})
    cats = ["%s %s" % (c["level"], c["camera"]) for c in cases] + ["all"]
    series = [(label, [100 * c.get(key, 0) for c in cases] + [100 * tot.get(key, 0)])
              for key, label in (("efficiency", "vs ray_cast"), ("efficiency_cpu", "vs ray_cast, thread CPU time"),
                                 ("efficiency_vs_packets", "vs packets of 16"))]
    fig, axes = figure(1, "Virtual-object generation against raw Embree on the same rays (one thread, %sx%s)"
                       % (gen.get("width", "?"), gen.get("height", "?")))
    bars(axes[0], cats, series, fmt="%.1f")
    goal = 100 * tot.get("target_efficiency", 0.6)
    target(axes[0], goal, "target %g %%" % goal)
    axes[0].set(ylabel="% of raw Embree rays/s", title="generation speed / raw speed")
    axes[0].legend(fontsize=8, loc="upper left")
    return fig


def speedup(gen, regen):
    series, cores = [], (gen or {}).get("cores") or (regen or {}).get("cores")
    res = (gen or {}).get("threads", {}).get("results", [])
    if res:
        xs = [r["threads"] for r in res]
        series.append(("vob_system: path time", xs, [r["speedup"] for r in res]))
        series.append(("vob_system: median latency", xs, [r["latency_speedup"] for r in res]))
    runs = [r for r in (regen or {}).get("runs", []) if "latency_speedup" in r]
    if runs:
        series.append(("window: regeneration latency", [r["threads"] for r in runs],
                       [r["latency_speedup"] for r in runs]))
    if not series:
        return None
    fig, axes = figure(1, "Speed-up against worker threads (funhouse, 1 thread = 1)")
    ax = axes[0]
    for label, xs, ys in series:
        ax.plot(xs, ys, "-o", label=label)
    ideal = list(range(1, max(x for _, xs, _ in series for x in xs) + 1))
    ax.plot(ideal, [min(n, cores or n) for n in ideal], "--", color="0.5", label="ideal (%s cores)" % (cores or "?"))
    ax.set_xticks(ideal)
    ax.set(xlabel="worker threads", ylabel="speed-up against 1 thread")
    ax.legend(fontsize=8)
    return fig


def frames_panel(ax, doc):
    res = doc.get("results", [])
    cams = list(dict.fromkeys(r["camera"] for r in res))
    cfgs = list(dict.fromkeys(r["config"] for r in res))
    ratio = {(r["camera"], r["config"]): r["ratio_to_flat"] for r in res}
    bars(ax, cams, [(cfg, [ratio.get((cam, cfg), 0) for cam in cams]) for cfg in cfgs])
    target(ax, 1.0, "flat")
    ax.set(ylabel="median frame time / flat", title="%s, %s" % (doc.get("level", ""), doc.get("shading", "")))
    legend_below(ax, ncol=len(cfgs))


def frames(lit, unlit):
    docs = [d for d in (lit, unlit) if d and d.get("results")]
    if not docs:
        return None
    fig, axes = figure(len(docs), "Frame time with mirrors over flat (median, %sx%s, %s)" % (
        docs[0].get("width", "?"), docs[0].get("height", "?"), docs[0].get("device", "")))
    for ax, doc in zip(axes, docs):
        frames_panel(ax, doc)
    return fig


def regen_chart(regen):
    runs = [r for r in regen.get("runs", []) if "p99_ratio" in r]
    if not runs:
        return None
    cats = ["%d thread%s" % (r["threads"], "" if r["threads"] == 1 else "s") for r in runs]
    series = [("p99 moving / median still", [r["p99_ratio"] for r in runs]),
              ("median moving / median still", [r["median_ratio"] for r in runs])]
    if all("p99_frozen_ratio" in r for r in runs):
        series.append(("p99 moving / p99 frozen (regeneration off)", [r["p99_frozen_ratio"] for r in runs]))
    fig, axes = figure(1, "Window while regenerating: %s %s, %d frames, %sx%s" % (
        regen.get("level", ""), regen.get("camera", ""), regen.get("frames", 0), regen.get("width", "?"),
        regen.get("height", "?")))
    bars(axes[0], cats, series)
    t = regen.get("target_p99_frozen_ratio", regen.get("target_p99_ratio", 1.5))
    target(axes[0], t, "target %g: p99 moving / p99 frozen, 1 thread" % t)
    axes[0].set(ylabel="ratio", title="moving eye against standing still and against frozen")
    legend_below(axes[0], ncol=len(series))
    return fig


# PAPER.md §4, Table 1: the time to create the virtual objects on 1..8 nodes (s).
PAPER_TABLE1 = {"paper, scene 1": [21.20, 11.78, 7.85, 6.06, 4.83, 4.16, 3.65, 3.42],
                "paper, scene 2": [78.44, 43.58, 29.05, 23.77, 19.13, 16.34, 14.80, 13.76]}


def cluster_chart(doc):
    if not doc or not doc.get("paths"):
        return None
    fig, axes = figure(3, "The cluster on loopback: workers paced %s x %.0f rays/s (Mirage) against the paper's "
                       "Table 1 (8 equal PCs, 10 Mbit/s)" % (":".join(str(r) for r in doc["ratios"]), doc["base_rate"]))
    ax = axes[0]
    for t in doc["paths"]:
        rows = t["rows"]
        ax.plot([r["count"] for r in rows], [100 * r["efficiency"] for r in rows],
                "-o" if t["scheduler"] == "mirage" else "--s",
                label="%s, --scheduler %s" % (t["path"].split(":")[0], t["scheduler"]))
    for label, times in PAPER_TABLE1.items():
        ns = [1, 2, 4, 8]
        ax.plot(ns, [100 * times[0] / (n * times[n - 1]) for n in ns], ":^", color="0.45" if "1" in label else "0.65",
                label=label)
    target(ax, 90, "target 90 %")
    ax.set_xticks([1, 2, 4, 8])
    ax.set(xlabel="workers (the engine's own thread is worker 1)", ylabel="parallel efficiency (%)",
           title="efficiency = (rays / paced rates' sum) / time", ylim=(50, 102))
    ax.legend(fontsize=7, loc="lower left")
    ax = axes[1]
    for t in doc.get("delays", []):
        rows = t["rows"]
        ax.plot([r["delay_ms"] for r in rows], [100 * r["efficiency"] for r in rows],
                "-o" if t["scheduler"] == "mirage" else "--s", label="--scheduler %s" % t["scheduler"])
    if doc.get("delays"):
        rows = doc["delays"][0]["rows"]
        ax.plot([r["delay_ms"] for r in rows], [100 * r["bound"] for r in rows], ":", color="0.4",
                label="bound: one round trip a step")
        ax.set_xscale("symlog", linthresh=2)
        ax.set_xticks([r["delay_ms"] for r in rows], [str(r["delay_ms"]) for r in rows])
    ax.set(xlabel="--delay-ms on every reply (8 workers, %s)" % doc["paths"][0]["path"].split(":")[0],
           ylabel="parallel efficiency (%)", ylim=(0, 102), title="latency hidden by the credit window")
    ax.legend(fontsize=8)
    ax = axes[2]
    dist = doc.get("disturbances", [])
    if dist:
        cats = [r["disturb"] for r in dist[0]["rows"]]
        bars(ax, ["none", "fastest slowed to 1/4", "fastest killed"][:len(cats)],
             [("--scheduler %s" % t["scheduler"], [100 * r["efficiency"] for r in t["rows"]]) for t in dist],
             fmt="%.1f")
        ax.set(ylabel="efficiency against the capacity left (%)", ylim=(0, 110),
               title="disturbed halfway through (8 workers)")
        ax.legend(fontsize=8, loc="lower right")
    return fig


# A chart, the function that draws it and its inputs (file names in --bench; accuracy.json is --accuracy).
CHARTS = [
    ("speed_accuracy.png", speed_accuracy, ["accuracy.json"]),
    ("vobj_cost.png", vobj_cost, ["vobj.json"]),
    ("vobj_efficiency.png", vobj_efficiency, ["vobj_gen.json"]),
    ("speedup.png", speedup, ["vobj_gen.json", "regen.json"]),
    ("frames.png", frames, ["frames.json", "frames_unlit.json"]),
    ("regen.png", regen_chart, ["regen.json"]),
    ("cluster.png", cluster_chart, ["cluster.json"]),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bench", default=os.path.join(SRC, "bench"), help="where the benchmark JSON is")
    ap.add_argument("--accuracy", help="the accuracy suite's JSON (default: accuracy.json in --bench)")
    ap.add_argument("--out", help="where the PNGs go (default: --bench)")
    a = ap.parse_args()
    out = a.out or a.bench
    os.makedirs(out, exist_ok=True)
    paths = {name: os.path.join(a.bench, name) for _, _, names in CHARTS for name in names}
    paths["accuracy.json"] = a.accuracy or paths["accuracy.json"]
    docs = {name: load(path) for name, path in paths.items()}
    made = 0
    for png, draw, names in CHARTS:
        present = [n for n in names if docs[n]]
        fig = draw(*(docs[n] for n in names)) if present else None
        if not fig:
            print("chart.py: %s skipped (nothing to draw from %s)" % (png, " or ".join(names)))
            continue
        path = os.path.join(out, png)
        save(fig, path, [source(os.path.relpath(paths[n], SRC), docs[n]) for n in present])
        made += 1
        print("chart.py: wrote %s" % path)
    return 0 if made else 1


if __name__ == "__main__":
    sys.exit(main())
