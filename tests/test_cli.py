#!/usr/bin/env python3
"""Command-line contract of the `mirage` program (DESIGN.md section 1).

Runs the real binary ($MIRAGE_BIN) in a temporary directory and checks exit
statuses (0 success, 1 failure, 2 usage error), the one-line error messages,
`mirage check`'s counts, `mirage render`'s PNGs and --stats, frame sequences,
movers, and `mirage walk`'s fallback without a display. Prints TAP. Lit
renders whose case is not about shadows pass --shadows off: the gallery's
shadow classification is seconds a frame (test_shadows.py holds it), and
one case keeps the default.

Python 3 standard library only. Environment (set by tests/meson.build):
  MIRAGE_BIN      the mirage executable
  MIRAGE_SOURCE   the source root (levels/ lives there)
"""
import json
import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_png  # noqa: E402
from mirage_tap import Fail, check, not_ok  # noqa: E402

TIMEOUT_S = 120
LVP_ICD = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"




# ---- running the program ------------------------------------------------------------

class Result:
    def __init__(self, args, rc, out, err):
        self.args, self.rc, self.out, self.err = args, rc, out, err

    def lines(self):
        return [l for l in self.err.splitlines() if l.strip()]

    def describe(self):
        return "mirage %s -> exit %s\nstdout: %r\nstderr: %r" % (
            " ".join(self.args), self.rc, self.out[-800:], self.err[-800:])


class Runner:
    def __init__(self, binary, workdir, env):
        self.binary, self.workdir, self.env = binary, workdir, env

    def run(self, *args, env=None, cwd=None):
        try:
            p = subprocess.run([self.binary] + list(args), cwd=cwd or self.workdir,
                               env=env if env is not None else self.env,
                               stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise Fail("mirage %s: no exit within %d s" % (" ".join(args), TIMEOUT_S))
        r = Result(args, p.returncode,
                   p.stdout.decode("utf-8", "replace"), p.stderr.decode("utf-8", "replace"))
        check(r.rc >= 0, "killed by signal %d\n%s" % (-r.rc, r.describe()))
        return r

    def ok(self, *args, **kw):
        """Runs a command that must succeed: exit 0, no `error` line on stderr."""
        r = self.run(*args, **kw)
        check(r.rc == 0, "expected exit 0\n" + r.describe())
        bad = [l for l in r.err.splitlines() if l.startswith("error")]
        check(not bad, "error line(s) on stderr of a successful run\n" + r.describe())
        return r

    def fails(self, status, *args, must_name=None, **kw):
        """Runs a command that must exit with `status`, one line on stderr naming
        `must_name` (a string, or a list of strings that must all appear)."""
        r = self.run(*args, **kw)
        check(r.rc == status, "expected exit %d\n%s" % (status, r.describe()))
        lines = r.lines()
        check(len(lines) == 1, "expected exactly one line on stderr, got %d\n%s" % (len(lines), r.describe()))
        check(r.out == "", "expected nothing on stdout\n" + r.describe())
        names = [must_name] if isinstance(must_name, str) else (must_name or [])
        for n in names:
            check(n in lines[0], "the message does not name %r\n%s" % (n, r.describe()))
        return r


# ---- PNG ------------------------------------------------------------------------------

def png_header(path):
    try:
        return mirage_png.header(path)
    except mirage_png.PngError as e:
        raise Fail(str(e))


def png_decode(path):
    """Decodes an 8-bit RGB or RGBA, non-interlaced PNG to (w, h, channels, bytes)."""
    try:
        img = mirage_png.decode(path)
    except mirage_png.PngError as e:
        raise Fail(str(e))
    check(img[2] in (3, 4), "%s: %d channels, expected RGB or RGBA" % (path, img[2]))
    return img


def rgb_pixels(img):
    w, h, bpp, data = img
    return [tuple(data[i:i + 3]) for i in range(0, w * h * bpp, bpp)]


def check_png(path, w, h):
    check(os.path.isfile(path), "%s was not written" % path)
    hd = png_header(path)
    check((hd["width"], hd["height"]) == (w, h),
          "%s is %dx%d, expected %dx%d" % (path, hd["width"], hd["height"], w, h))
    return png_decode(path)


def differing_pixels(a, b):
    check(a[:3] == b[:3], "images of different shape")
    bpp = a[2]
    return sum(1 for i in range(0, len(a[3]), bpp) if a[3][i:i + 3] != b[3][i:i + 3])


# ---- the cases ------------------------------------------------------------------------

class Cases:
    def __init__(self, runner, source, tmp):
        self.r, self.source, self.tmp = runner, source, tmp
        self.cases = []

    def case(self, name):
        def deco(fn):
            self.cases.append((name, fn))
            return fn
        return deco

    def path(self, name):
        return os.path.join(self.tmp, name)

    def write(self, name, text):
        with open(self.path(name), "w") as f:
            f.write(text)
        return self.path(name)


STATS_KEYS = ["method", "width", "height", "portals_visible", "portal_pixels", "rays",
              "virtual_vertices", "triangles_drawn", "regen_ms", "draw_ms", "total_ms",
              "portal_pixels_planar", "portal_pixels_curved", "portal_pixels_glass"]
VOBJ_KEYS = ["vobj_rays", "vobj_paths", "vobj_vertices", "vobj_triangles", "vobj_bytes", "vobj_layers",
             "vobj_tolerance_px", "vobj_leaves", "vobj_shadow_pieces"]
VOB_VERTEX_BYTES = 32  # engine/vobj/vob.h: struct vob_vertex (its size is asserted there)


def define(c):
    r = c.r

    # -- help and version --
    for args in (["--help"], ["render", "--help"], ["check", "--help"], ["walk", "--help"]):
        @c.case("mirage %s: exit 0, usage on stdout, nothing on stderr" % " ".join(args))
        def _(args=args):
            res = r.ok(*args)
            check(res.out.startswith("usage: mirage"), "stdout does not start with usage\n" + res.describe())
            check(res.err == "", "stderr is not empty\n" + res.describe())
            if args[0] == "render":
                for opt in ("--camera", "--size", "--method", "--stats", "--frames", "-o"):
                    check(opt in res.out, "render usage does not mention %s" % opt)

    @c.case("mirage --version prints mirage X.Y.Z")
    def _():
        res = r.ok("--version")
        check(re.fullmatch(r"mirage \d+\.\d+\.\d+\n", res.out), "unexpected version output %r" % res.out)
        check(res.err == "", "stderr is not empty\n" + res.describe())

    # -- usage errors: exit 2, one line naming the option, nothing written --
    usage = [
        ("unknown option", ["render", "gallery", "--bogus", "-o", "x.png"], "--bogus"),
        ("missing value at the end", ["render", "gallery", "-o", "x.png", "--size"], ["--size", "missing"]),
        ("--size 12", ["render", "gallery", "-o", "x.png", "--size", "12"], ["--size", "12"]),
        ("--depth 9", ["render", "gallery", "-o", "x.png", "--depth", "9"], ["--depth", "9"]),
        ("--depth -1", ["render", "gallery", "-o", "x.png", "--depth", "-1"], ["--depth", "-1"]),
        ("--aa 0", ["render", "gallery", "-o", "x.png", "--aa", "0"], "--aa"),
        ("--fov abc", ["render", "gallery", "-o", "x.png", "--fov", "abc"], ["--fov", "abc"]),
        ("--eye 1,2", ["render", "gallery", "-o", "x.png", "--eye", "1,2", "--at", "0,0,0"], ["--eye", "1,2"]),
        ("walk --method raytrace", ["walk", "gallery", "--method", "raytrace"], ["--method", "raytrace"]),
        ("--method envmap", ["render", "gallery", "-o", "x.png", "--method", "envmap"],
         ["--method", "envmap", "not in this build yet"]),
        ("--vobj foo", ["render", "gallery", "-o", "x.png", "--vobj", "foo"], ["--vobj", "foo"]),
        ("--anisotropy 17", ["render", "gallery", "-o", "x.png", "--anisotropy", "17"], ["--anisotropy", "17"]),
        ("walk --anisotropy 0", ["walk", "gallery", "--anisotropy", "0"], ["--anisotropy", "0"]),
        ("--mask without raytrace", ["render", "gallery", "-o", "x.png", "--mask", "m.png"], ["--mask", "raytrace"]),
        ("--shadows maybe", ["render", "gallery", "-o", "x.png", "--shadows", "maybe"],
         ["--shadows", "maybe", "not on or off"]),
        ("--workers without --key-file", ["render", "gallery", "-o", "x.png", "--workers", "h:1"],
         ["--workers", "--key-file"]),
        ("--workers not HOST:PORT", ["render", "gallery", "-o", "x.png", "--workers", "h", "--key-file", "k"],
         ["--workers", "HOST:PORT"]),
        ("--threads 0 without --workers", ["render", "gallery", "-o", "x.png", "--threads", "0"],
         ["--threads", "--workers"]),
        ("walk --workers without --key-file", ["walk", "gallery", "--workers", "h:1"], ["--workers", "--key-file"]),
        ("--scheduler without --workers", ["render", "gallery", "-o", "x.png", "--scheduler", "paper"],
         ["--scheduler", "--workers"]),
        ("--scheduler unknown", ["render", "gallery", "-o", "x.png", "--workers", "h:1", "--key-file", "k",
                                 "--scheduler", "fast"], ["--scheduler", "fast", "mirage", "paper"]),
        ("--method foo", ["render", "gallery", "-o", "x.png", "--method", "foo"], ["--method", "foo"]),
        ("--eye without --at", ["render", "gallery", "-o", "x.png", "--eye", "1,2,3"], ["--eye", "--at"]),
        ("--eye equal to --at", ["render", "gallery", "-o", "x.png", "--eye", "0,1.6,0", "--at", "0,1.6,0"],
         ["--eye", "--at", "same point"]),
        ("--eye/--at straight down, default up", ["render", "gallery", "-o", "x.png", "--eye", "0,1.6,0",
                                                  "--at", "0,0,0"], ["--eye", "--at", "up 0,1,0"]),
        ("--up along the view", ["render", "gallery", "-o", "x.png", "--eye", "0,1.6,0", "--at", "0,1.6,-1",
                                 "--up", "0,0,2"], ["--up", "parallel"]),
        ("--up against the view", ["render", "gallery", "-o", "x.png", "--eye", "0,1.6,0", "--at", "0,1.6,-1",
                                   "--up", "0,0,-1"], ["--up", "parallel"]),
        ("--up 0,0,0", ["render", "gallery", "-o", "x.png", "--eye", "0,1.6,0", "--at", "0,1.6,-1",
                        "--up", "0,0,0"], ["--up", "zero"]),
        ("--frames 3 without a %d pattern", ["render", "gallery", "--frames", "3", "-o", "x.png"],
         ["-o", "x.png"]),
        ("render without LEVEL", ["render", "-o", "x.png"], "LEVEL"),
        ("render without -o", ["render", "gallery"], "-o"),
        ("check without LEVEL", ["check"], "LEVEL"),
        ("check unknown option", ["check", "gallery", "--bogus"], "--bogus"),
        ("walk unknown option", ["walk", "gallery", "--bogus"], "--bogus"),
        ("unknown camera", ["render", "gallery", "--size", "16x16", "--camera", "nope", "-o", "x.png"],
         ["--camera", "nope"]),
    ]
    for name, args, must in usage:
        @c.case("usage error exits 2 with one line: " + name)
        def _(args=args, must=must):
            out = c.path("x.png")
            if os.path.exists(out):
                os.remove(out)
            r.fails(2, *args, must_name=must)
            check(not os.path.exists(out), "x.png was written despite the usage error")

    # -- failures: exit 1, one line naming the file --
    @c.case("missing level file: exit 1, the line starts with its path")
    def _():
        res = r.fails(1, "check", "/nonexistent/x.json", must_name="/nonexistent/x.json")
        check(res.err.startswith("/nonexistent/x.json"), "the line does not start with the path\n" + res.describe())

    @c.case("a bare NAME that does not exist: exit 1 naming it")
    def _():
        for cmd in (["check"], ["render", "-o", "x.png"]):
            res = r.fails(1, *(cmd[:1] + ["no-such-level"] + cmd[1:]), must_name="no-such-level")
            check(res.err.startswith("no-such-level"), "the line does not start with the name\n" + res.describe())

    tri_obj = "o tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"

    @c.case("unknown key in a level: exit 1, path:LINE: unknown key")
    def _():
        c.write("tri.obj", tri_obj)
        js = c.write("colour.json", '{\n  "mesh": "tri.obj",\n  "lights": [\n'
                     '    { "position": [0, 2, 0], "colour": [1, 1, 1], "intensity": 1 }\n  ]\n}\n')
        res = r.fails(1, "check", js, must_name=["unknown key", "colour"])
        check(res.err.startswith(js + ":4:"), "the line does not start with %s:4:\n%s" % (js, res.describe()))
        # the same level through render fails the same way, before any rendering
        res2 = r.fails(1, "render", js, "--size", "16x16", "-o", "x.png")
        check(res2.err == res.err, "render reports the level differently from check\n" + res2.describe())
        check(not os.path.exists(c.path("x.png")), "x.png was written for a broken level")

    @c.case("wrong vector length in a level: exit 1 naming file, line and key")
    def _():
        c.write("tri.obj", tri_obj)
        js = c.write("vec.json", '{\n  "mesh": "tri.obj",\n  "ambient": [0.1, 0.1]\n}\n')
        res = r.fails(1, "check", js, must_name=["ambient"])
        check(res.err.startswith(js + ":3:"), "the line does not start with %s:3:\n%s" % (js, res.describe()))

    @c.case("a camera path that turns through eye = at: exit 1 naming file, line and key")
    def _():
        c.write("tri.obj", tri_obj)
        js = c.write("turn.json", '{\n  "mesh": "tri.obj",\n  "cameras": { "turn": { "path": [\n'
                     '    { "eye": [0, 1, 2], "at": [0, 1, 1] },\n'
                     '    { "eye": [0, 1, 2], "at": [0, 1, 3] } ] } }\n}\n')
        for cmd in (["check", js], ["render", js, "--camera", "turn", "--size", "16x16", "-o", "x.png"]):
            res = r.fails(1, *cmd, must_name=["cameras.turn.path[1]", "up"])
            check(res.err.startswith(js + ":5:"), "the line does not start with %s:5:\n%s" % (js, res.describe()))
        check(not os.path.exists(c.path("x.png")), "x.png was written for a broken level")

    @c.case("OBJ with an out-of-range face index: exit 1 naming the .obj and line")
    def _():
        obj = c.write("bad.obj", tri_obj + "f 1 2 7\n")
        js = c.write("bad.json", '{ "mesh": "bad.obj" }\n')
        res = r.fails(1, "check", js, must_name=["bad.obj", "7"])
        check(res.err.startswith(obj + ":6:"), "the line does not start with %s:6:\n%s" % (obj, res.describe()))

    @c.case("a small good level written to disk checks clean")
    def _():
        c.write("tri.obj", tri_obj)
        js = c.write("tri.json", '{ "name": "Tri", "mesh": "tri.obj" }\n')
        res = r.ok("check", js)
        check(res.err == "", "stderr is not empty\n" + res.describe())
        check(re.search(r"^  triangles\s+1 ", res.out, re.M), "triangles line missing\n" + res.describe())

    # -- mirage check on the shipped levels --
    def counts(out):
        def num(pat):
            m = re.search(pat, out, re.M)
            check(m, "no line matching %r in\n%s" % (pat, out))
            return [int(g) for g in m.groups()]
        (tris,) = num(r"^  triangles\s+(\d+) ")
        mats, diff, mirr, glass = num(r"^  materials\s+(\d+): (\d+) diffuse, (\d+) mirror, (\d+) glass")
        ports, planar, curved = num(r"^  portals\s+(\d+): (\d+) planar, (\d+) curved")
        (lights,) = num(r"^  lights\s+(\d+)")
        (ncam,) = num(r"^  cameras\s+(\d+)(?::|$)")
        (nmov,) = num(r"^  movers\s+(\d+)(?::|$)")
        cam_line = re.search(r"^  cameras.*$", out, re.M).group(0)
        mov_line = re.search(r"^  movers.*$", out, re.M).group(0)
        check(diff + mirr + glass == mats, "material kinds do not add up: " + out)
        check(planar + curved == ports, "portal kinds do not add up: " + out)
        return dict(triangles=tris, materials=mats, mirror=mirr, glass=glass, portals=ports, planar=planar,
                    curved=curved, lights=lights, cameras=ncam, movers=nmov, cam_line=cam_line, mov_line=mov_line)

    def level_json(name):
        with open(os.path.join(c.source, "levels", name, name + ".json")) as f:
            return json.load(f)

    @c.case("mirage check gallery: counts lines")
    def _():
        res = r.ok("check", "gallery")
        check(res.err == "", "stderr is not empty\n" + res.describe())
        check(res.out.splitlines()[0].endswith("gallery.json: Gallery"), "first line\n" + res.describe())
        k = counts(res.out)
        lv = level_json("gallery")
        check(k["triangles"] > 1000, "gallery has only %d triangles" % k["triangles"])
        check(k["mirror"] >= 1, "gallery has no mirror material")
        check(k["portals"] >= 1 and k["planar"] >= 1, "gallery has no planar portal")
        listed = re.findall(r"^    \S+\s+(mirror|glass)\s+(planar|curved)\s+\d+ triangles", res.out, re.M)
        check(len(listed) == k["portals"], "%d portal lines for %d portals" % (len(listed), k["portals"]))
        check(k["lights"] == len(lv["lights"]), "lights %d, the level has %d" % (k["lights"], len(lv["lights"])))
        check(k["cameras"] == len(lv["cameras"]), "cameras %d, the level has %d" % (k["cameras"], len(lv["cameras"])))
        for cam in lv["cameras"]:
            check(re.search(r"[ :]%s\b" % re.escape(cam), k["cam_line"]), "camera %s not listed" % cam)
        check(re.search(r"\bcorridor\b", k["cam_line"]), "no corridor camera: " + k["cam_line"])
        check(re.search(r"\btour \(path of %d," % len(lv["cameras"]["tour"]["path"]), k["cam_line"]),
              "tour path not listed: " + k["cam_line"])
        check(k["movers"] == len(lv["movers"]), "movers %d, the level has %d" % (k["movers"], len(lv["movers"])))
        check("door (rotate, pingpong)" in k["mov_line"], "no door mover: " + k["mov_line"])

    @c.case("mirage check cornell-sphere: counts, trailing-dot warning with line 5753, exit 0")
    def _():
        res = r.ok("check", "cornell-sphere")
        k = counts(res.out)
        lv = level_json("cornell-sphere")
        check(k["triangles"] == 2188, "triangles %d, expected 2188 (CornellBox-Sphere.obj)" % k["triangles"])
        check(k["mirror"] == 1 and k["glass"] == 1, "expected 1 mirror and 1 glass material: " + res.out)
        check(k["portals"] == 2 and k["curved"] == 2 and k["planar"] == 0, "expected 2 curved portals: " + res.out)
        check(re.search(r"^    leftSphere\s+mirror\s+curved", res.out, re.M), "leftSphere mirror not listed")
        check(re.search(r"^    rightSphere\s+glass\s+curved", res.out, re.M), "rightSphere glass not listed")
        check(k["lights"] == len(lv.get("lights", [])), "lights count differs from the level file")
        check(k["cameras"] == len(lv.get("cameras", {})), "cameras count differs from the level file")
        warn = [l for l in res.err.splitlines() if l.startswith("warn  level:")]
        check(len(warn) == 1, "expected one 'warn  level:' line\n" + res.describe())
        check("CornellBox-Sphere.obj:5753:" in warn[0] and "trailing" in warn[0],
              "the warning does not name CornellBox-Sphere.obj:5753 and the trailing dot: " + warn[0])

    # -- mirage render --
    def stats(path):
        check(os.path.isfile(path), "%s was not written" % path)
        with open(path) as f:
            try:
                st = json.load(f)
            except ValueError as e:
                raise Fail("%s is not JSON: %s" % (path, e))
        missing = [k for k in STATS_KEYS if k not in st]
        check(not missing, "stats lack %s" % missing)
        return st

    images = {}

    @c.case("render gallery corridor 160x90: valid PNG and --stats")
    def _():
        res = r.ok("render", "gallery", "--camera", "corridor", "--size", "160x90", "-o", "a.png",
                   "--stats", "s.json")
        images["lit"] = check_png(c.path("a.png"), 160, 90)
        st = stats(c.path("s.json"))
        check(st["method"] == "vobj", "method %r" % st["method"])
        check(st["width"] == 160 and st["height"] == 90, "size %sx%s" % (st["width"], st["height"]))
        check(st["portals_visible"] >= 1, "portals_visible %r" % st["portals_visible"])
        check(st["portal_pixels"] > 0, "portal_pixels %r" % st["portal_pixels"])
        check(st["triangles_drawn"] > 0, "triangles_drawn %r" % st["triangles_drawn"])
        check(st.get("validation_messages") == 0, "validation_messages %r" % st.get("validation_messages"))
        for k in ("regen_ms", "draw_ms", "total_ms"):
            check(isinstance(st[k], (int, float)) and st[k] >= 0, "%s %r" % (k, st[k]))
        check(st["total_ms"] > 0, "total_ms %r" % st["total_ms"])
        check(len(set(rgb_pixels(images["lit"]))) >= 20, "the lit frame has under 20 colours")

    @c.case("render --stats of curved mirrors and glass: the virtual objects' counts add up")
    def _():
        for lvl, cam, kind in (("funhouse", "concave", "curved"), ("atrium", "sphere", "glass")):
            r.ok("render", lvl, "--camera", cam, "--size", "160x90", "--shadows", "off", "-o", "%s.png" % cam,
                 "--stats", "%s.json" % cam)
            st = stats(c.path("%s.json" % cam))
            missing = [k for k in VOBJ_KEYS if k not in st]
            check(not missing, "%s stats lack %s" % (cam, missing))
            check(st["portal_pixels_planar"] + st["portal_pixels_curved"] + st["portal_pixels_glass"] ==
                  st["portal_pixels"], "%s: the kinds' pixels do not add up to portal_pixels: %r" % (cam, st))
            check(st["portal_pixels_" + kind] > 0, "%s: no %s window pixels" % (cam, kind))
            check(st["vobj_rays"] >= st["vobj_paths"] > 0, "%s: %d casts for %d paths" %
                  (cam, st["vobj_rays"], st["vobj_paths"]))
            check(0 < st["vobj_vertices"] <= st["virtual_vertices"] == 3 * st["vobj_triangles"],
                  "%s: %d distinct vertices, %d drawn, %d triangles" %
                  (cam, st["vobj_vertices"], st["virtual_vertices"], st["vobj_triangles"]))
            want = VOB_VERTEX_BYTES * st["vobj_vertices"] + 6 * st["vobj_triangles"]  # 16-bit indices
            check(st["vobj_bytes"] == want, "%s: vobj_bytes %d, its vertices and indices are %d" %
                  (cam, st["vobj_bytes"], want))
            check(st["vobj_layers"] >= (2 if kind == "glass" else 1), "%s: %d layers" % (cam, st["vobj_layers"]))
            check(st["vobj_shadow_pieces"] is False, "%s: shadows off, yet lights from pieces" % cam)
            check(st["vobj_tolerance_px"] == 0 and st["vobj_leaves"] == st["cells"],
                  "%s: the default tolerance %r merged %d cells into %d" %
                  (cam, st["vobj_tolerance_px"], st["cells"], st["vobj_leaves"]))
        # Lit with shadows: the lights come from the classified pieces; a
        # tolerance merges cells.
        r.ok("render", "funhouse", "--camera", "concave", "--size", "160x90", "--tolerance", "0.5", "-o", "sp.png",
             "--stats", "sp.json")
        st = stats(c.path("sp.json"))
        check(st["vobj_shadow_pieces"] is True, "shadows on: lights not from the pieces: %r" % st)
        check(st["vobj_tolerance_px"] == 0.5 and 0 < st["vobj_leaves"] < st["cells"],
              "tolerance 0.5: %r, %d cells drawn of %d" % (st["vobj_tolerance_px"], st["vobj_leaves"], st["cells"]))
        # The texture filter the frame used: as asked, and none for supersampled frames.
        for args, want in ((["--anisotropy", "4"], 4), (["--anisotropy", "4", "--aa", "2"], 1)):
            r.ok("render", "gallery", "--camera", "grazing", "--size", "64x36", "--shadows", "off", "-o", "an.png",
                 "--stats", "an.json", *args)
            st = stats(c.path("an.json"))
            check(st.get("anisotropy") == want, "%s: anisotropy %r, expected %d" % (args, st.get("anisotropy"), want))

    @c.case("render --method flat: portals_visible 0")
    def _():
        r.ok("render", "gallery", "--camera", "corridor", "--size", "160x90", "--method", "flat", "--shadows", "off",
             "-o", "flat.png", "--stats", "flat.json")
        check_png(c.path("flat.png"), 160, 90)
        st = stats(c.path("flat.json"))
        check(st["method"] == "flat", "method %r" % st["method"])
        check(st["portals_visible"] == 0, "portals_visible %r with --method flat" % st["portals_visible"])
        check(st["portal_pixels"] == 0, "portal_pixels %r with --method flat" % st["portal_pixels"])

    @c.case("render --shading unlit: many colours, differs from lit")
    def _():
        r.ok("render", "gallery", "--camera", "corridor", "--size", "160x90", "--shading", "unlit",
             "-o", "unlit.png", "--stats", "unlit.json")
        unlit = check_png(c.path("unlit.png"), 160, 90)
        st = stats(c.path("unlit.json"))
        check(st.get("shading") == "unlit", "shading %r" % st.get("shading"))
        colours = set(rgb_pixels(unlit))
        check(len(colours) >= 20, "the unlit frame has only %d distinct colours" % len(colours))
        check("lit" in images, "the lit frame is missing (an earlier case failed)")
        n = differing_pixels(images["lit"], unlit)
        check(n > 160 * 90 // 10, "lit and unlit differ in only %d pixels" % n)

    @c.case("render --frames 4 --fps 2 along the tour: f_00..f_03, consecutive frames differ")
    def _():
        res = r.ok("render", "gallery", "--camera", "tour", "--frames", "4", "--fps", "2", "--size", "96x54",
                   "--shadows", "off", "-o", "f_%02d.png")
        frames = [check_png(c.path("f_%02d.png" % i), 96, 54) for i in range(4)]
        check(not os.path.exists(c.path("f_04.png")), "a fifth frame was written")
        for i in range(3):
            n = differing_pixels(frames[i], frames[i + 1])
            check(n > 0, "frames %d and %d are identical" % (i, i + 1))

    @c.case("render --camera door at --time 0 and --time 2: the door swings")
    def _():
        for t in ("0", "2"):
            r.ok("render", "gallery", "--camera", "door", "--size", "96x54", "--shading", "unlit",
                 "--time", t, "-o", "door_%s.png" % t)
        a = check_png(c.path("door_0.png"), 96, 54)
        b = check_png(c.path("door_2.png"), 96, 54)
        check(differing_pixels(a, b) > 0, "--time 0 and --time 2 give the same image")
        # and the same time twice gives the same image (deterministic)
        r.ok("render", "gallery", "--camera", "door", "--size", "96x54", "--shading", "unlit",
             "--time", "0", "-o", "door_0b.png")
        check(differing_pixels(a, check_png(c.path("door_0b.png"), 96, 54)) == 0,
              "the same frame rendered twice differs")

    @c.case("render --eye/--at explicit camera works")
    def _():
        r.ok("render", "gallery", "--eye", "0,1.7,4", "--at", "0,1.5,0", "--fov", "70", "--size", "64x36",
             "--shadows", "off", "-o", "eye.png")
        check_png(c.path("eye.png"), 64, 36)

    @c.case("render to an unwritable PNG path: exit 1 naming the file")
    def _():
        r.fails(1, "render", "gallery", "--size", "16x16", "-o", "/nonexistent/dir/x.png",
                must_name="/nonexistent/dir/x.png")

    @c.case("render with an unwritable --stats path: exit 1 naming the file")
    def _():
        r.fails(1, "render", "gallery", "--size", "16x16", "-o", "st.png", "--stats", "/nonexistent/dir/s.json",
                must_name="/nonexistent/dir/s.json")

    # -- mirage walk without a display --
    @c.case("walk without a display: exit 0, says so, writes mirage-spawn.png")
    def _():
        env = {k: v for k, v in r.env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
        wd = os.path.join(c.tmp, "walk")
        os.makedirs(wd, exist_ok=True)
        res = r.ok("walk", "gallery", "--size", "160x90", env=env, cwd=wd)
        check(any("no display" in l for l in res.err.splitlines()), "no 'no display' line\n" + res.describe())
        check_png(os.path.join(wd, "mirage-spawn.png"), 160, 90)


def main():
    source = os.environ.get("MIRAGE_SOURCE") or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    binary = os.environ.get("MIRAGE_BIN") or os.path.join(source, "build", "engine", "app", "mirage")
    if not os.access(binary, os.X_OK):
        print("Bail out! no mirage binary at %s (set MIRAGE_BIN)" % binary)
        return 1
    env = dict(os.environ)
    env.setdefault("VK_ICD_FILENAMES", LVP_ICD)
    with tempfile.TemporaryDirectory(prefix="mirage-cli-") as tmp:
        c = Cases(Runner(os.path.abspath(binary), tmp, env), os.path.abspath(source), tmp)
        define(c)
        print("1..%d" % len(c.cases), flush=True)
        failed = 0
        for n, (name, fn) in enumerate(c.cases, 1):
            try:
                fn()
                print("ok %d - %s" % (n, name), flush=True)
            except Exception as e:  # a Fail, or a bug in the test itself
                failed += 1
                not_ok(n, name, e)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
