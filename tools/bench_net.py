#!/usr/bin/env python3
"""What the cluster costs on the wire: for each shipped level, one fresh
mirage-worker on loopback (an empty cache, so the level is sent), one
`mirage render --workers ... --threads 0` frame of a curved camera at
1280x720, unlit; the handshake (connected -> authenticated), the level's
transfer (authenticated -> ready: pack sent, unpacked and loaded there), its
bytes, the tiles and the bytes on the wire per tile and per frame (both
directions, the level's transfer and the handshake left out), from --stats.

    python3 tools/bench_net.py [--json bench/net.json] [--build build]

Prints one line per level and writes the same figures as JSON. Loopback on
one machine: the times are this machine's CPU, not a LAN's latency.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(SRC, "tools"))
import bench_machine  # noqa: E402

CASES = [("funhouse", "concave"), ("atrium", "sphere"), ("gallery", "corridor"), ("cornell-sphere", "front")]


def run_case(build, tmp, key, level, camera, frames):
    wdir = tempfile.mkdtemp(dir=tmp, prefix="worker-")
    ready = os.path.join(wdir, "port")
    log = open(os.path.join(wdir, "log"), "w")
    worker = subprocess.Popen([os.path.join(build, "net", "mirage-worker"), "--listen", "127.0.0.1:0", "--key-file", key,
                               "--ready-file", ready], cwd=wdir, stderr=log)
    try:
        for _ in range(200):
            if os.path.exists(ready) and open(ready).read().strip():
                break
            time.sleep(0.05)
        port = int(open(ready).read())
        out = os.path.join(tmp, "%s.png" % level)
        stats = out + ".json"
        args = [os.path.join(build, "engine", "app", "mirage"), "render", level, "--camera", camera, "--size", "1280x720",
                "--shading", "unlit", "--workers", "127.0.0.1:%d" % port, "--key-file", key, "--threads", "0",
                "-o", out, "--stats", stats]
        if frames > 1:
            args += ["--frames", str(frames), "--fps", "30", "-o", os.path.join(tmp, level + "_%03d.png")]
            args.remove(out)
            args.remove("-o")
        subprocess.run(args, cwd=tmp, check=True, capture_output=True)
        st = json.load(open(stats))
    finally:
        worker.send_signal(signal.SIGTERM)
        worker.wait(timeout=30)
        log.close()
    w = st["workers"][0]
    # The handshake and the level are the run's fixed cost (setup_bytes); the rest is tiles.
    tile_bytes = w["bytes_in"] + w["bytes_out"] - w["setup_bytes"]
    return {
        "level": level, "camera": camera, "frames": frames,
        "handshake_ms": w["handshake_ms"], "level_ms": w["level_ms"], "level_bytes": w["level_bytes"],
        "tiles": w["tiles"], "local_tiles": st["local_tiles"],
        "bytes_in": w["bytes_in"], "bytes_out": w["bytes_out"],
        "bytes_per_tile": round(tile_bytes / w["tiles"], 1) if w["tiles"] else None,
        "bytes_per_frame": round(tile_bytes / frames, 1),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=os.path.join(SRC, "bench", "net.json"))
    ap.add_argument("--build", default=os.path.join(SRC, "build"))
    ap.add_argument("--frames", type=int, default=1)
    a = ap.parse_args()
    rows = []
    env_icd = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
    os.environ.setdefault("VK_ICD_FILENAMES", env_icd)
    with tempfile.TemporaryDirectory() as tmp:
        key = os.path.join(tmp, "key")
        subprocess.run([os.path.join(a.build, "net", "mirage-worker"), "--new-key", key], check=True, capture_output=True)
        for level, camera in CASES:
            r = run_case(a.build, tmp, key, level, camera, a.frames)
            rows.append(r)
            print("%-15s %-9s handshake %6.2f ms  level %7.1f KB in %7.1f ms  %5d tiles  %s B/tile  %.0f B/frame" % (
                level, camera, r["handshake_ms"], r["level_bytes"] / 1e3, r["level_ms"], r["tiles"],
                r["bytes_per_tile"], r["bytes_per_frame"]))
    doc = dict(bench_machine.stamp(), benchmark="net", build="debugoptimized", rows=rows)
    with open(a.json, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")


if __name__ == "__main__":
    main()
