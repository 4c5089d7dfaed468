"""What the Python frame tests (test_accuracy.py, test_shadows.py) share:
whether this run is CI, numpy and flip-evaluator from MIRAGE_SOURCE/.venv
when the running Python lacks them, the cameras they sweep, and one
`mirage render`."""
import json
import os
import subprocess
import sys

# In a sanitizer tree (MIRAGE_QUICK=1, tests/meson.build) one camera a level:
# between them every kind of window (planar, curved with the concave fold,
# glass, mirror <-> glass chains) and every method's path; the plain tree
# sweeps every named camera. A test that renders both shadings takes there
# the one given here (QUICK_SHADING): unlit where the comparison with
# Mitsuba's frames runs, lit on the two levels with glass.
QUICK_CAMERAS = {"gallery": "corridor", "cornell-sphere": "front", "funhouse": "focus", "atrium": "mirror_glass"}
QUICK_SHADING = {"gallery": "unlit", "cornell-sphere": "lit", "funhouse": "unlit", "atrium": "lit"}


def quick():
    return os.environ.get("MIRAGE_QUICK") == "1"


def cameras(src, levels):
    """(level, camera) for every named camera of the levels, sorted; QUICK_CAMERAS alone under MIRAGE_QUICK."""
    out = []
    for lvl in levels:
        with open(os.path.join(src, "levels", lvl, lvl + ".json")) as f:
            names = sorted(json.load(f).get("cameras", {}))
        out += [(lvl, cam) for cam in names if not quick() or QUICK_CAMERAS.get(lvl) == cam]
    return out


def in_ci():
    return os.environ.get("CI", "") not in ("", "0")


def have_numpy_and_flip(src):
    """True when numpy and flip-evaluator import here. Otherwise, where
    src/.venv has a Python of its own, this script is run again under it
    (and this does not return); else False."""
    try:
        import numpy  # noqa: F401
        import flip_evaluator  # noqa: F401
        return True
    except ImportError:
        venv = os.path.join(src, ".venv")
        python = os.path.join(venv, "bin", "python3")
        # A virtualenv's python may be a link to this very one: tell them apart by prefix.
        if os.path.exists(python) and os.path.realpath(sys.prefix) != os.path.realpath(venv):
            os.execv(python, [python] + sys.argv)
        return False


def each_case(cases, run):
    """(n, case, run(n, *case)) for every case in order, n from 1, with the
    cases run two at a time (the test runs alone, and one case keeps under
    one and a half of the machine's two cores busy)."""
    import concurrent.futures
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(run, n, *case) for n, case in enumerate(cases, 1)]
        for n, (case, fut) in enumerate(zip(cases, futures), 1):
            yield n, case, fut.result()


def render(binary, args):
    """Runs `binary render ARGS`; its stderr, or RuntimeError with its tail."""
    p = subprocess.run([binary, "render"] + args, capture_output=True, text=True, timeout=900)
    if p.returncode != 0:
        raise RuntimeError("mirage render %s -> exit %d\n%s" % (" ".join(args), p.returncode, p.stderr[-2000:]))
    return p.stderr
