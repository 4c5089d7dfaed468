#!/usr/bin/env python3
"""LeakSanitizer still sees Mirage's leaks on paths through the validation layer.

Runs only in a -Db_sanitize=address,... build (tests/meson.build defines it
there alone). Renders a small level with `mirage render` and validation on,
LSAN_OPTIONS pointing at tests/lsan.supp, the file every sanitizer run uses:

  - without MIRAGE_TEST_PLANT_LEAK the run is clean (exit 0, no report);
  - MIRAGE_TEST_PLANT_LEAK=callback (engine/gpu/gpu_device.c, test only) drops a
    heap copy of a message in debug_cb, which the layer calls: LeakSanitizer
    reports it, with debug_cb and a frame of the layer in its stack;
  - MIRAGE_TEST_PLANT_LEAK=buffer leaves a VkBuffer undestroyed: LeakSanitizer
    reports lavapipe's allocation for it, and the layer reports the buffer at
    vkDestroyDevice (VUID-vkDestroyDevice-device-00378), a second net;
  - the library-wide suppression this file replaced
    (leak:libVkLayer_khronos_validation.so) hides the callback's leak, which is
    why it is gone.

Python 3 standard library only. Environment (set by tests/meson.build):
  MIRAGE_BIN      the mirage executable (sanitizer build)
  MIRAGE_SOURCE   the source root (levels/, tests/lsan.supp)
"""
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mirage_tap import check, not_ok  # noqa: E402

TIMEOUT_S = 120
LVP_ICD = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
LEAK_EXIT = 23  # LSAN_OPTIONS exitcode: a leak report, never Mirage's own 1 or 2
REPORT = "ERROR: LeakSanitizer: detected memory leaks"
LAYER = "libVkLayer_khronos_validation.so"


class Skip(Exception):
    pass


class Runner:
    def __init__(self, binary, source, tmp):
        self.binary, self.source, self.tmp = binary, source, tmp

    def render(self, plant=None, supp=None):
        """mirage render cornell-sphere under LeakSanitizer; (exit status, stderr)."""
        env = dict(os.environ)
        env.setdefault("VK_ICD_FILENAMES", LVP_ICD)
        env["MIRAGE_VALIDATION"] = "1"
        env.pop("MIRAGE_TEST_PLANT_LEAK", None)
        if plant:
            env["MIRAGE_TEST_PLANT_LEAK"] = plant
        supp = supp or os.path.join(self.source, "tests", "lsan.supp")
        env["LSAN_OPTIONS"] = "suppressions=%s:print_suppressions=1:exitcode=%d" % (supp, LEAK_EXIT)
        env["ASAN_OPTIONS"] = "detect_leaks=1"
        out = os.path.join(self.tmp, "%s.png" % (plant or "clean"))
        p = subprocess.run([self.binary, "render", "cornell-sphere", "--size", "64x48", "-o", out],
                           cwd=self.tmp, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, timeout=TIMEOUT_S, text=True, errors="replace")
        return p.returncode, p.stderr

    @staticmethod
    def describe(rc, err):
        return "exit %s, stderr:\n%s" % (rc, err[-3000:])


def report_of(err):
    """The LeakSanitizer report in stderr, from its first line on ('' if none)."""
    i = err.find(REPORT)
    return err[i:] if i >= 0 else ""


def define(r):
    cases = []

    def case(fn):
        cases.append((fn.__name__, fn))
        return fn

    @case
    def render_without_a_planted_leak_is_clean():
        rc, err = r.render()
        if rc != 0 and ("not installed" in err or "no Vulkan" in err or "cannot create a Vulkan" in err):
            ci = os.environ.get("CI", "")
            if not ci or ci == "0":
                raise Skip("no Vulkan device with the validation layer")
        check(rc == 0, "a clean render: " + r.describe(rc, err))
        check(REPORT not in err, "a clean render has a leak report: " + r.describe(rc, err))

    @case
    def a_leak_in_the_validation_callback_is_reported():
        rc, err = r.render("callback")
        rep = report_of(err)
        check(rc == LEAK_EXIT and rep, "callback leak not reported: " + r.describe(rc, err))
        check("in debug_cb" in rep and "gpu_device.c" in rep,
              "the report has no debug_cb frame: " + r.describe(rc, err))
        check(LAYER in rep, "the leak's stack does not pass through the layer: " + r.describe(rc, err))

    @case
    def an_undestroyed_vulkan_buffer_is_reported_twice():
        rc, err = r.render("buffer")
        rep = report_of(err)
        check(rc == LEAK_EXIT and rep, "buffer leak not reported: " + r.describe(rc, err))
        check("libvulkan_lvp.so" in rep, "the report has no lavapipe frame: " + r.describe(rc, err))
        check("VUID-vkDestroyDevice-device-00378" in err and "VK_OBJECT_TYPE_BUFFER" in err,
              "the layer did not report the buffer at vkDestroyDevice: " + r.describe(rc, err))

    @case
    def a_layer_wide_suppression_hides_the_callback_leak():
        supp = os.path.join(r.tmp, "layer-wide.supp")
        with open(supp, "w") as f:
            f.write("leak:%s\n" % LAYER)
        rc, err = r.render("callback", supp)
        check(rc == 0 and REPORT not in err, "expected the leak hidden: " + r.describe(rc, err))
        check("Suppressions used" in err and LAYER in err,
              "no suppression was used: " + r.describe(rc, err))

    return cases


def main():
    source = os.environ.get("MIRAGE_SOURCE") or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    binary = os.environ.get("MIRAGE_BIN") or os.path.join(source, "build-asan", "engine", "app", "mirage")
    if not os.access(binary, os.X_OK):
        print("Bail out! no mirage binary at %s (set MIRAGE_BIN)" % binary)
        return 1
    with tempfile.TemporaryDirectory(prefix="mirage-lsan-") as tmp:
        cases = define(Runner(os.path.abspath(binary), os.path.abspath(source), tmp))
        print("1..%d" % len(cases), flush=True)
        failed, skip = 0, None
        for n, (name, fn) in enumerate(cases, 1):
            try:
                if skip:
                    raise Skip(skip)
                fn()
                print("ok %d - %s" % (n, name), flush=True)
            except Skip as e:
                skip = str(e)  # the first case found no device: none of them can run
                print("ok %d - %s # SKIP %s" % (n, name, e), flush=True)
            except Exception as e:  # a Fail, or a bug in the test itself
                failed += 1
                not_ok(n, name, e)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
