#!/bin/sh
# bench_regen.sh: frame time of the real window while curved mirrors'
# virtual objects regenerate, against the same window standing still, per
# number of regeneration threads. Never fails on time.
#
#   tools/bench_regen.sh [OUT.json]          (default bench/regen.json)
#
# For each N in $REGEN_THREADS (default "1 2"), three runs of
#   mirage walk funhouse --camera concave --frames $REGEN_FRAMES --size 1280x720
#         --no-vsync --threads N --stats FILE   (under xvfb-run)
# one after the other: "moving" (tools/walk/funhouse_mirrors.script: the eye
# moves every frame past the concave mirror, towards the convex and the wavy
# one, so every frame asks for new virtual objects), "frozen" (the same
# script with --freeze-vobj: each window's object is made once and kept, so
# the frames draw alike without regenerating) and "still"
# (tools/walk/funhouse_still.script: no input, so nothing is regenerated after
# the first frames; turning would regenerate too). From the window's --stats
# JSON it prints p99 moving / p99 frozen (target with 1 thread: <= 1.5),
# p99 moving / median still, median moving / median still, frames in which
# the render thread waited for regeneration (target 0; the window never waits
# by design, so this checks that), regeneration results and their latency in
# frames and ms (median; target: at most 1 frame). The JSON also names the
# machine and date of the run (tools/bench_machine.py).
#
# Environment: MIRAGE_BIN (default build/engine/app/mirage), REGEN_THREADS,
# REGEN_FRAMES (default 400), VK_ICD_FILENAMES (default lavapipe).
# Needs xvfb-run and python3 (for the JSON).
set -eu
cd "$(dirname "$0")/.."
out=${1:-bench/regen.json}
bin=${MIRAGE_BIN:-build/engine/app/mirage}
threads=${REGEN_THREADS:-1 2}
frames=${REGEN_FRAMES:-400}
export VK_ICD_FILENAMES="${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM

i=0
for n in $threads; do
    # Alternate which of the pair goes first, so that drift hits both alike.
    if [ $((i % 2)) -eq 0 ]; then order="moving frozen still"; else order="still frozen moving"; fi
    i=$((i + 1))
    for mode in $order; do
        freeze=
        case $mode in
        moving) script=tools/walk/funhouse_mirrors.script ;;
        frozen) script=tools/walk/funhouse_mirrors.script freeze=--freeze-vobj ;;
        *) script=tools/walk/funhouse_still.script ;;
        esac
        printf 'bench_regen: %s, %s thread(s), %s frames\n' "$mode" "$n" "$frames" >&2
        if ! xvfb-run -a -s "-screen 0 1280x800x24" "$bin" walk funhouse --camera concave --frames "$frames" \
            --script "$script" --size 1280x720 --no-vsync --threads "$n" $freeze \
            --stats "$tmp/${mode}_$n.json" >"$tmp/${mode}_$n.log" 2>&1; then
            printf 'bench_regen: mirage walk (%s, %s threads) failed:\n' "$mode" "$n" >&2
            tail -n 5 "$tmp/${mode}_$n.log" >&2
            rm -f "$tmp/${mode}_$n.json"
        fi
    done
done

mkdir -p "$(dirname "$out")"
python3 - "$out" "$tmp" "$frames" $threads <<'PY'
import json, os, sys
sys.path.insert(0, "tools")
from bench_machine import stamp

out, tmp, frames = sys.argv[1], sys.argv[2], int(sys.argv[3])
threads = [int(t) for t in sys.argv[4:]]
KEYS = ("frames", "seconds", "fps", "median_ms", "p99_ms", "regen_threads", "regen_results", "regen_latency_ms",
        "regen_latency_max_ms", "regen_latency_frames", "regen_latency_ms_median", "regen_latency_frames_median",
        "frames_waited", "feet", "device")


def load(mode, n):
    p = os.path.join(tmp, "%s_%d.json" % (mode, n))
    if not os.path.exists(p):
        return None
    with open(p) as f:
        s = json.load(f)
    return {k: s[k] for k in KEYS if k in s}


runs, ok = [], 0
print("Regeneration under a moving eye: funhouse from camera concave, 1280x720, %d frames, --no-vsync" % frames)
print("p99/frozen = p99 moving / p99 of the same walk with regeneration frozen (target with 1 thread <= 1.5);")
print("p99/still = p99 moving / median still; waited = frames blocked on regeneration; latency: median landed")
print("result, frames (target <= 1) and ms")
print("%7s %9s %9s %9s %9s %9s %10s %9s %8s %7s %8s %8s %8s" % (
    "threads", "still_med", "froz_med", "froz_p99", "move_med", "move_p99", "p99/frozen", "p99/still", "med/med",
    "waited", "results", "lat_fr", "lat_ms"))
for n in threads:
    still, moving, frozen = load("still", n), load("moving", n), load("frozen", n)
    row = {"threads": n, "still": still, "moving": moving, "frozen": frozen}
    if still and moving and frozen and still["median_ms"] > 0 and frozen["p99_ms"] > 0:
        ok += 1
        row["p99_ratio"] = moving["p99_ms"] / still["median_ms"]
        row["p99_frozen_ratio"] = moving["p99_ms"] / frozen["p99_ms"]
        row["median_ratio"] = moving["median_ms"] / still["median_ms"]
        row["frames_waited"] = moving["frames_waited"] + still["frames_waited"]
        print("%7d %9.1f %9.1f %9.1f %9.1f %9.1f %9.2fx %8.2fx %7.2fx %7d %8d %8.1f %8.1f" % (
            n, still["median_ms"], frozen["median_ms"], frozen["p99_ms"], moving["median_ms"], moving["p99_ms"],
            row["p99_frozen_ratio"], row["p99_ratio"], row["median_ratio"], row["frames_waited"],
            moving["regen_results"], moving.get("regen_latency_frames_median", float("nan")),
            moving.get("regen_latency_ms_median", float("nan"))))
    else:
        print("%7d  (a run failed: no figures)" % n)
    runs.append(row)
base = next((r for r in runs if r["threads"] == 1 and "p99_ratio" in r), None)
for r in runs:
    if base and "p99_ratio" in r and r["moving"]["regen_latency_ms"] > 0:
        r["latency_speedup"] = base["moving"]["regen_latency_ms"] / r["moving"]["regen_latency_ms"]
if base:
    print("regeneration latency (moving) speed-up against 1 thread: " + ", ".join(
        "%d threads %.2fx" % (r["threads"], r["latency_speedup"]) for r in runs if "latency_speedup" in r))
try:
    load_avg = list(os.getloadavg())
except OSError:
    load_avg = None
doc = {**stamp(), "level": "funhouse", "camera": "concave", "width": 1280, "height": 720, "frames": frames,
       "moving_script": "tools/walk/funhouse_mirrors.script", "still_script": "tools/walk/funhouse_still.script",
       "target_p99_ratio": 1.5, "target_p99_frozen_ratio": 1.5, "target_latency_frames_median": 1, "cores": os.cpu_count(), "load_average_after": load_avg, "runs": runs}
with open(out, "w") as f:
    json.dump(doc, f, indent=1)
sys.exit(0 if ok else 1)
PY
