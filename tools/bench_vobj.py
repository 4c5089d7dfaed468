#!/usr/bin/env python3
"""What a curved mirror's or glass's virtual object costs, beside what it gets wrong.

    .venv/bin/python tools/bench_vobj.py [--json bench/vobj.json] [--baseline OLD_BUILD_DIR]
                                         [--size 1280x720] [--rounds 5] [--case LEVEL:CAMERA]...

For each camera (funhouse concave, convex, wavy, focus; atrium sphere,
glass_wall, tour by default) at 1280x720, and each shading (lit with shadows
off, lit with shadows on, unlit):
  - the truth: `mirage render --method raytrace --aa 4` with its portal mask,
    which says which pixels see a curved mirror (170) or glass (255) on their
    main path: the window pixels every figure is divided by;
  - the reference's own cost for those pixels: `--method raytrace` at one
    sample per pixel, its casts counted per mask class (rays_curved, rays_glass),
    and its own error against the truth (what one sample per pixel costs);
  - the raster (`mirage render`, its --stats): casts (every ray, shadow and
    Fresnel rays included), paths, distinct vertices and GPU bytes of the
    virtual objects, per window pixel, and mean FLIP against the truth over
    the curved and the glass pixels (flip-evaluator);
  - request latency on one thread (submit -> result: median, p90, max) from
    `mirage-bench-vobj --part 3`, and the one-thread regeneration time of the
    frame (`mirage render --threads 1`, regen_ms: what the frame waited).
With --baseline DIR, DIR/engine/app/mirage (an older build) is measured the
same way in the same run, interleaved camera by camera, so that before and
after stand side by side; the figures an older build does not report are
left empty. Targets of the lean-virtual-object work, every shading: at most
1.0 cast per curved-mirror window pixel and 2.5 per glass pixel, every layer,
shadow and Fresnel rays included (a camera that sees both is held to the
pixel-weighted mix); at most 0.35 distinct vertices and 24 bytes per window
pixel and layer; generation on one thread at most 0.25x the reference
tracer's time on the same window pixels lit with shadows, 0.5x unlit
(gen/ref, from mirage-bench-vobj --part 3). With --sweep, the lit frames
(shadows off) are rendered again at each --tolerance of the sweep: FLIP
against bytes per window pixel, for tools/chart.py. Nothing here fails on
time or on a target: it prints, and writes the same numbers as JSON, with
the machine and date of the run (tools/bench_machine.py).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, os.path.join(SRC, "tests"))
import mirage_png  # noqa: E402
from bench_machine import stamp  # noqa: E402

CASES = ["funhouse:concave", "funhouse:convex", "funhouse:wavy", "funhouse:focus", "atrium:sphere",
         "atrium:glass_wall", "atrium:tour"]
SHADINGS = [("lit", "off"), ("lit", "on"), ("unlit", "off")]
TARGET = {"curved": 1.0, "glass": 2.5}
VERTEX_TARGET, BYTE_TARGET = 0.35, 24.0  # per window pixel and layer
GEN_TARGET = {"lit": 0.25, "unlit": 0.5}  # generation / reference time (lit: with shadows)
VOB_VERTEX_BYTES = 92  # what a build before the indexed meshes used per triangle-list vertex


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError("%s -> exit %d\n%s" % (" ".join(cmd), p.returncode, p.stderr[-2000:]))
    return p


def render(binary, args, tmp, name):
    """mirage render with --stats and --float: (stats, float image)."""
    import numpy as np
    stats, pfm, png = (os.path.join(tmp, "%s.%s" % (name, x)) for x in ("json", "pfm", "png"))
    run([binary, "render"] + args + ["-o", png, "--float", pfm, "--stats", stats])
    with open(stats) as f:
        st = json.load(f)
    w, h, vals = mirage_png.read_pfm(pfm)
    return st, np.asarray(vals, dtype=np.float32).reshape(h, w, 3)


def mean_flip(flip, truth, img, mask):
    err, frame, _ = flip.evaluate(truth, img, "LDR", applyMagma=False)
    err = err[..., 0]
    out = {"frame": float(frame)}
    for value, kind in ((170, "curved"), (255, "glass")):
        sel = mask == value
        if sel.sum():
            out[kind] = float(err[sel].mean())
    return out


def measure_build(binary, common, tmp, name, flip, truth, mask, px, regen=True):
    """One build's frame: its costs per window pixel and its error."""
    st, img = render(binary, common, tmp, name)
    win = px["curved"] + px["glass"]
    casts = st.get("vobj_rays", st.get("rays", 0))
    m = {"casts": casts, "casts_per_px": casts / win if win else None, "flip": mean_flip(flip, truth, img, mask)}
    if "vobj_paths" in st:
        m.update(paths=st["vobj_paths"], vertices=st["vobj_vertices"], triangles=st["vobj_triangles"],
                 bytes=st["vobj_bytes"], coarsened_cells=st.get("coarsened_cells", 0),
                 layers=st.get("vobj_layers"), windows=st.get("vobj_windows"))
    else:  # an older build: a triangle list of 92-byte vertices, its length in virtual_vertices
        m.update(paths=None, vertices=st["virtual_vertices"], triangles=st["virtual_vertices"] // 3,
                 bytes=st["virtual_vertices"] * VOB_VERTEX_BYTES)
    for k in ("paths", "vertices", "bytes"):
        m[k + "_per_px"] = m[k] / win if (win and m[k] is not None) else None
    # Per layer: lit glass draws two over the same pixels.
    per_window = m["layers"] / m["windows"] if m.get("layers") and m.get("windows") else 1.0
    for k in ("vertices", "bytes"):
        m[k + "_per_px_layer"] = m[k + "_per_px"] / per_window if m[k + "_per_px"] is not None else None
    if regen:
        st1, _ = render(binary, common + ["--threads", "1"], tmp, name + "_t1")
        m["regen_ms_1_thread"] = st1["regen_ms"]
    return m


def target_for(px):
    win = px["curved"] + px["glass"]
    return (TARGET["curved"] * px["curved"] + TARGET["glass"] * px["glass"]) / win if win else None


def fmt(v, spec="%.2f", missing="-"):
    return missing if v is None else spec % v


def print_table(rows, baseline):
    print()
    print("Per curved/glass window pixel (the truth's mask); FLIP against the --aa 4 truth over those pixels;")
    print("latency: submit -> result on one thread, median / p90 / max; regen: the frame's regeneration on one thread.")
    print("vertices/px and bytes/px are per layer; gen/ref: generation on one thread over the reference tracer's time")
    print("for the same window pixels (mirage-bench-vobj --part 3).")
    cols = "%-18s %-17s %7s %7s | %12s %6s %6s %11s %12s %10s | %14s %10s %14s %7s"
    print(cols % ("camera", "shading", "curved", "glass", "casts/px", "ref", "target", "paths/px", "vertices/px",
                  "bytes/px", "FLIP", "regen ms", "latency ms", "gen/ref"))
    for r in rows:
        a, b = r["after"], r.get("before")

        def pair(key, spec):
            return fmt(a[key], spec) if not b else "%s->%s" % (fmt(b[key], spec, "n/a"), fmt(a[key], spec))

        fl = r["kind"]
        flip_s = fmt(a["flip"].get(fl), "%.4f") if not b else "%s->%s" % (
            fmt(b["flip"].get(fl), "%.4f"), fmt(a["flip"].get(fl), "%.4f"))
        lat = r.get("latency")
        lat_s = "%.0f/%.0f/%.0f" % (lat["latency_ms_median"], lat["latency_ms_p90"], lat["latency_ms_max"]) if lat else "-"
        print(cols % ("%s %s" % (r["level"], r["camera"]), "%s, shadows %s" % (r["shading"], r["shadows"]),
                      r["pixels"]["curved"], r["pixels"]["glass"], pair("casts_per_px", "%.2f"),
                      fmt(r["reference_casts_per_px"]), fmt(r["target"]),
                      pair("paths_per_px", "%.2f"), pair("vertices_per_px_layer", "%.2f"),
                      pair("bytes_per_px_layer", "%.0f"), flip_s, pair("regen_ms_1_thread", "%.0f"), lat_s,
                      fmt(r.get("gen_ratio"), "%.3f")))

    def report(name, rows_in, value, target):
        ok = [r for r in rows_in if value(r) is not None and value(r) <= target(r)]
        miss = [r for r in rows_in if r not in ok]
        print("%s: %d of %d rows%s." % (name, len(ok), len(rows_in), "" if not miss else "; missed: " + ", ".join(
            "%s %s %s/%s %s > %.2f" % (r["level"], r["camera"], r["shading"], r["shadows"], fmt(value(r)), target(r))
            for r in miss)))

    print()
    tgt = [r for r in rows if r["target"] is not None]
    report("Casts per window pixel within the target", tgt, lambda r: r["after"]["casts_per_px"], lambda r: r["target"])
    report("Distinct vertices per window pixel and layer <= %.2f" % VERTEX_TARGET, tgt,
           lambda r: r["after"].get("vertices_per_px_layer"), lambda r: VERTEX_TARGET)
    report("Bytes per window pixel and layer <= %.0f" % BYTE_TARGET, tgt,
           lambda r: r["after"].get("bytes_per_px_layer"), lambda r: BYTE_TARGET)
    gen = [r for r in rows if r.get("gen_ratio") is not None and (r["shading"] == "unlit" or r["shadows"] == "on")]
    report("Generation against the reference (lit with shadows <= 0.25, unlit <= 0.5)", gen,
           lambda r: r["gen_ratio"], lambda r: GEN_TARGET[r["shading"]])
    if baseline:
        print("Before > after: %s against this build." % baseline)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=os.path.join(SRC, "bench", "vobj.json"))
    ap.add_argument("--build", default=os.path.join(SRC, "build"))
    ap.add_argument("--baseline", help="an older build directory to measure beside this one")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--rounds", type=int, default=5, help="latency rounds (mirage-bench-vobj --part 3)")
    ap.add_argument("--case", action="append", help="LEVEL:CAMERA (default: %s)" % ", ".join(CASES))
    ap.add_argument("--sweep", default="", help="tolerances to render the lit frames at again, e.g. 0,0.25,0.5,1,2")
    a = ap.parse_args()
    import numpy as np
    import flip_evaluator as flip

    os.environ.setdefault("VK_ICD_FILENAMES", "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
    mirage = os.path.join(a.build, "engine", "app", "mirage")
    old = os.path.join(a.baseline, "engine", "app", "mirage") if a.baseline else None
    cases = a.case or CASES
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        lat_json = os.path.join(tmp, "latency.json")
        w, h = a.size.split("x")
        bench = [os.path.join(a.build, "tools", "mirage-bench-vobj"), "--part", "3", "--size", a.size,
                 "--rounds", str(a.rounds), "--json", lat_json]
        for c in cases:
            bench += ["--case", c]
        print("mirage-bench-vobj --part 3 (%d rounds)..." % a.rounds, file=sys.stderr)
        print(run(bench).stdout)
        with open(lat_json) as f:
            latency = json.load(f)["latency"]
        for c in cases:
            lvl, cam = c.split(":")
            for shading, shadows in SHADINGS:
                print("%s %s %s, shadows %s..." % (lvl, cam, shading, shadows), file=sys.stderr)
                common = [lvl, "--camera", cam, "--size", a.size, "--shading", shading, "--shadows", shadows]
                mask_png = os.path.join(tmp, "mask.png")
                _, truth = render(mirage, common + ["--method", "raytrace", "--aa", "4", "--mask", mask_png], tmp,
                                  "truth")
                mw, mh, mc, data = mirage_png.decode(mask_png)
                mask = np.frombuffer(data, np.uint8).reshape(mh, mw, mc)[..., 0]
                ref, ref_img = render(mirage, common + ["--method", "raytrace", "--mask", mask_png], tmp, "ref")
                px = {"curved": ref["portal_pixels_curved"], "glass": ref["portal_pixels_glass"]}
                win = px["curved"] + px["glass"]
                row = {"level": lvl, "camera": cam, "shading": shading, "shadows": shadows, "pixels": px,
                       "kind": "glass" if px["glass"] > px["curved"] else "curved",
                       "reference_casts": ref["rays_curved"] + ref["rays_glass"],
                       "reference_casts_per_px": (ref["rays_curved"] + ref["rays_glass"]) / win if win else None,
                       "reference_flip": mean_flip(flip, truth, ref_img, mask), "target": target_for(px)}
                # Before and after one after the other, camera by camera.
                if old:
                    row["before"] = measure_build(old, common, tmp, "before", flip, truth, mask, px)
                row["after"] = measure_build(mirage, common, tmp, "after", flip, truth, mask, px)
                for l in latency:
                    if ((l["level"], l["camera"], l["shading"], l["shadows"]) == (lvl, cam, shading, shadows == "on")
                            and not l.get("shadow_rays")):
                        row["latency"] = l
                        if l.get("reference_ms"):
                            row["gen_ratio"] = l["view_ms"] / l["reference_ms"]
                    if ((l["level"], l["camera"], l["shading"]) == (lvl, cam, shading) and shadows == "on"
                            and l.get("shadow_rays")):
                        row["latency_shadow_rays"] = l
                if a.sweep and shading == "lit" and shadows == "off":
                    row["sweep"] = []
                    for tol in a.sweep.split(","):
                        m = measure_build(mirage, common + ["--tolerance", tol], tmp, "sweep", flip, truth, mask, px,
                                          regen=False)
                        row["sweep"].append({"tolerance": float(tol), "flip": m["flip"].get(row["kind"]),
                                             "bytes_per_px": m["bytes_per_px_layer"], "casts_per_px": m["casts_per_px"],
                                             "vertices_per_px": m["vertices_per_px_layer"]})
                rows.append(row)
    print_table(rows, a.baseline)
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    with open(a.json, "w") as f:
        json.dump(dict(stamp(), size=a.size, targets=TARGET, baseline=a.baseline, rows=rows), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
