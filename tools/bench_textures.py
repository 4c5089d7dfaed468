#!/usr/bin/env python3
"""What anisotropic filtering buys in curved mirrors: mean FLIP of the curved
window against the --aa 4 truth, at --aa 1 (what the walkthrough shows), with
the device's anisotropy (16x on lavapipe) and with --anisotropy 1 (trilinear
alone), unlit, 480x270, on the funhouse's focus and concave cameras.

    .venv/bin/python3 tools/bench_textures.py --json bench/textures.json

Prints one line per camera and writes the same figures as JSON. Uses the
accuracy test's Frames (tests/test_accuracy.py): its renders, truth and mask.
"""
import argparse
import json
import os
import sys
import tempfile

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(SRC, "tests"))
sys.path.insert(0, os.path.join(SRC, "tools"))
import bench_machine  # noqa: E402
import test_accuracy  # noqa: E402

CAMERAS = ["focus", "concave"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=os.path.join(SRC, "bench", "textures.json"))
    a = ap.parse_args()
    import numpy as np
    import flip_evaluator as flip
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for cam in CAMERAS:
            fr = test_accuracy.Frames(np, flip, tmp, "funhouse", cam, "unlit")
            fr.truth()
            row = {"level": "funhouse", "camera": cam}
            for name, extra in (("anisotropic", []), ("trilinear", ["--anisotropy", "1"])):
                img, st = fr.render("%s_%s" % (cam, name), ["--aa", "1"] + extra)
                m = fr.measure(img)
                row[name] = {"curved": m.get("curved"), "frame": m["frame"], "anisotropy": st.get("anisotropy")}
            rows.append(row)
            print("funhouse %-8s curved window FLIP at --aa 1: anisotropic %.4f, trilinear %.4f" %
                  (cam, row["anisotropic"]["curved"], row["trilinear"]["curved"]))
    doc = dict(bench_machine.stamp(), size=test_accuracy.SIZE, shading="unlit", aa=1, rows=rows)
    with open(a.json, "w") as f:
        json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
