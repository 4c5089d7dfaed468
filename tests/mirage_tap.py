"""What the Python TAP tests (test_cli.py, test_lsan.py, test_readme.py, the
net tests) share: the failure a check raises, the `not ok` line with its
diagnostics, and the factor by which a time bound stretches here."""
import functools
import os
import subprocess
import sys
import time
import traceback

# `mirage check funhouse` (start, the level's OBJ/MTL read and checked, the
# scene finalised: Mirage's own code, instrumented as the build is), best of
# three, on the plain tree of the 2-core machine the time bounds were set
# on. Measured there: plain 0.16 s, ASan/UBSan 0.33 s, ThreadSanitizer
# 1.25-1.8 s.
CALIBRATION_S = 0.16


class Fail(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Fail(msg)


def not_ok(n, name, e):
    """Case n failed with e: a Fail's message, or the traceback of a bug in the test itself."""
    print("not ok %d - %s" % (n, name))
    text = str(e) if isinstance(e, Fail) else traceback.format_exc()
    for line in text.splitlines():
        print("# " + line)
    sys.stdout.flush()


@functools.lru_cache(maxsize=None)
def slowdown():
    """How many times slower than where the bounds were set this run goes:
    the calibration's best of three here over CALIBRATION_S, never below 1. A
    sanitizer, a slower machine and a loaded one all show in it. A test's
    wall-clock bound is its timers' own time plus the work's time multiplied
    by this, so that it holds wherever the suite runs (a 3 s bound missed by
    a TSan run on a slower machine is what made this)."""
    binary = os.environ.get("MIRAGE_BIN")
    if not binary:
        return 1.0
    best = None
    for _ in range(3):
        t0 = time.monotonic()
        subprocess.run([binary, "check", "funhouse"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=300)
        t = time.monotonic() - t0
        best = t if best is None else min(best, t)
    return max(1.0, best / CALIBRATION_S)
