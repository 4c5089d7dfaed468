#!/usr/bin/env python3
"""The README's commands run as written (from the repository root, after set-up).

Every command line in the README's fenced code blocks and inline code spans
that starts with `bin/`, `./dev.sh `, `tools/` or `.venv/bin/python3 tools/`
is checked:

- `bin/mirage render|check|walk ...` and `bin/mirage --help|--version` with
  no placeholder run, with $MIRAGE_BIN for bin/mirage, in a temporary
  directory: what they write (`-o`, `--stats`, `--float`, `--mask`,
  `--screenshot-dir`) goes there and must be written, `--size` becomes
  64x36 (added where absent, for render and walk) and `--frames` at most 2,
  so that the whole run stays short (in a sanitizer tree, MIRAGE_QUICK=1,
  `--shadows off` too where the line does not set it); a path that names a file of the source
  tree is given as that file. The exit status must be 0, or the one the line
  documents (`# exit 2` after it in a code block). `walk` runs with no
  DISPLAY: it parses its options, loads the level and takes its fallback,
  the spawn view to mirage-spawn.png (no window to script here; the window
  test drives the real one).
- A line with placeholders (an upper-case word such as LEVEL, N, FILE.json,
  `[...]`, `a|b`) is a synopsis: each option it names must be in the
  program's `--help`. So must the options of `bin/mirage-bench-*` lines,
  which are not run (they take minutes).
- `bin/NAME` must be a program meson builds (what dev.sh links into bin/),
  `./dev.sh VERB` a verb dev.sh accepts (dev.sh is not run), and a
  `tools/` script must exist; with `.venv/bin/python3` present, a Python
  tool's options must be in its `--help`.

argv[1]: the build root (its meson-info/intro-targets.json names the
programs). Environment: MIRAGE_BIN, MIRAGE_SOURCE. Prints TAP.
"""
import glob
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mirage_png  # noqa: E402
from mirage_tap import Fail, check, not_ok  # noqa: E402

SRC = os.environ.get("MIRAGE_SOURCE") or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LVP_ICD = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
TIMEOUT_S = 120
SIZE = "64x36"
QUICK = os.environ.get("MIRAGE_QUICK") == "1"
MAX_FRAMES = 2
OUTPUTS = ("-o", "--stats", "--float", "--mask", "--screenshot-dir")
# A command: VAR=value words first, maybe; then a program of bin/, dev.sh or a tools/ script.
COMMAND = re.compile(r"([A-Z_][A-Z0-9_]*=\S*\s+)*"
                     r"(bin/\S|\./dev\.sh\b|(\.venv/bin/python3\s+)?tools/\S+\.(py|sh)\b)")


# ---- the README's commands ------------------------------------------------------------

def commands(path):
    """[(line number, command, expected exit status or None)]: the README's command lines,
    from fenced code blocks (a comment after the command, `# exit N`, gives its status; two
    spaces or more end a command and start its description) and inline code spans (joined
    across line breaks)."""
    out = []
    with open(path, encoding="utf-8") as f:
        lines = f.read().split("\n")
    prose, fence = [], False
    for n, line in enumerate(lines, 1):
        if line.startswith("```"):
            fence = not fence
            prose.append("")
            continue
        if not fence:
            prose.append(line)
            continue
        prose.append("")
        line = line.strip()
        end = re.search(r"\s+#|\s{2,}", line)
        cmd, note = (line[:end.start()], line[end.end():]) if end else (line, "")
        m = re.search(r"\bexit (\d+)", note)
        out.append((n, cmd, int(m.group(1)) if m else None))
    text = "\n".join(prose)
    for m in re.finditer(r"`([^`]+)`", text):
        out.append((text.count("\n", 0, m.start()) + 1, " ".join(m.group(1).split()), None))
    return [(n, c, s) for n, c, s in out if COMMAND.match(c)]


PLACEHOLDER = re.compile(r"[\[\]|]|\.\.\.|^[A-Z][A-Z0-9_]*(\.\w+)?$|=[A-Z][A-Z0-9_]*$")


def words(cmd):
    """The command's words, leading VAR=value assignments left out."""
    w = shlex.split(cmd)
    while w and re.match(r"[A-Z_][A-Z0-9_]*=", w[0]):
        w.pop(0)
    return w


def is_synopsis(w):
    return any(PLACEHOLDER.search(x) for x in w)


def options(w):
    return [x.split("=", 1)[0] for x in w if re.match(r"--?[A-Za-z]", x)]


# ---- what the tree offers -------------------------------------------------------------

def programs(build):
    """{name: path} of the executables meson defines outside tests/ (dev.sh's bin/)."""
    with open(os.path.join(build, "meson-info", "intro-targets.json")) as f:
        targets = json.load(f)
    with open(os.path.join(build, "meson-info", "meson-info.json")) as f:
        source = os.path.realpath(json.load(f)["directories"]["source"])
    out = {}
    for t in targets:
        where = os.path.relpath(os.path.realpath(t["defined_in"]), source)
        if t["type"] == "executable" and not where.startswith("tests" + os.sep):
            for p in t["filename"]:
                out[os.path.basename(p)] = p
    return out


def dev_verbs():
    """The verbs of dev.sh's `case "$cmd" in` (its catch-all `*` left out)."""
    with open(os.path.join(SRC, "dev.sh")) as f:
        text = f.read()
    body = text[text.index('case "$cmd" in'):]
    body = body[:body.index("\nesac")]
    verbs = set()
    for m in re.finditer(r"^(\S[^)\n]*)\)\s*$", body, re.M):
        verbs.update(v.strip() for v in m.group(1).split("|"))
    verbs.discard("*")
    return verbs


# ---- running --------------------------------------------------------------------------

def run(argv, cwd, env):
    try:
        p = subprocess.run(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Fail("%s: no exit within %d s" % (" ".join(argv), TIMEOUT_S))
    return p.returncode, p.stdout.decode("utf-8", "replace"), p.stderr.decode("utf-8", "replace")


def describe(argv, rc, out, err):
    return "ran: %s\nexit %s\nstdout: %r\nstderr: %r" % (" ".join(shlex.quote(a) for a in argv), rc,
                                                         out[-600:], err[-600:])


class Readme:
    def __init__(self, build, binary, tmp, env):
        self.progs = programs(build)
        self.progs["mirage"] = binary
        self.tmp, self.env = tmp, env
        self.helps = {}
        self.verbs = dev_verbs()
        self.count = 0

    def help(self, argv):
        key = tuple(argv)
        if key not in self.helps:
            rc, out, err = run(list(argv) + ["--help"], self.tmp, self.env)
            check(rc == 0, "no usage from --help\n" + describe(list(argv) + ["--help"], rc, out, err))
            self.helps[key] = out + err
        return self.helps[key]

    def check_options(self, argv, opts, what):
        text = self.help(argv)
        bad = [o for o in opts if not re.search(r"(^|[\s\[(,])%s([\s=\]|,)]|$)" % re.escape(o), text, re.M)]
        check(not bad, "%s: option(s) %s not in `%s --help`" % (what, ", ".join(bad), " ".join(
            [os.path.basename(argv[0])] + list(argv[1:]))))

    def mirage(self, w, status):
        """Runs one bin/mirage line (or checks a synopsis's options)."""
        binary = self.progs["mirage"]
        args = w[1:]
        sub = args[0] if args and args[0] in ("render", "check", "walk") else None
        if is_synopsis(w):
            if sub:
                head = [binary, sub]
            elif "[walk]" in args or (args and not args[0].startswith("-")):
                head = [binary, "walk"]
            else:
                head = [binary]
            self.check_options(head, options(args), "synopsis")
            return "options in --help"
        if sub is None and (not args or not args[0].startswith("-")):
            sub = "walk"  # mirage [LEVEL] is mirage walk [LEVEL]
            args = ["walk"] + args
        argv, outputs, i, sized = [binary], [], 0, False
        while i < len(args):
            a = args[i]
            if a in OUTPUTS and i + 1 < len(args):
                dest = os.path.join(self.tmp, "out%d" % self.count, os.path.basename(args[i + 1].rstrip("/")))
                os.makedirs(os.path.dirname(dest), exist_ok=True)
                argv += [a, dest]
                outputs.append((a, dest))
                i += 2
                continue
            if a == "--size" and i + 1 < len(args):
                argv += [a, SIZE]
                sized = True
                i += 2
                continue
            if a == "--frames" and i + 1 < len(args):
                argv += [a, str(min(int(args[i + 1]), MAX_FRAMES))]
                i += 2
                continue
            if not a.startswith("-") and "/" in a and os.path.exists(os.path.join(SRC, a)):
                a = os.path.join(SRC, a)
            argv.append(a)
            i += 1
        if sub in ("render", "walk") and not sized and "--help" not in args:
            argv += ["--size", SIZE]
        # In a sanitizer tree (MIRAGE_QUICK=1) without shadows unless the line
        # asks for them: the shadow and window tests sanitize the
        # classification; here it is seconds a gallery line, four times.
        if QUICK and sub in ("render", "walk") and "--shadows" not in args and "--help" not in args:
            argv += ["--shadows", "off"]
        self.count += 1
        env = self.env
        cwd = os.path.join(self.tmp, "cwd%d" % self.count)
        os.makedirs(cwd)
        if sub == "walk":
            env = {k: v for k, v in env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
        rc, out, err = run(argv, cwd, env)
        want = 0 if status is None else status
        check(rc == want, "expected exit %d\n%s" % (want, describe(argv, rc, out, err)))
        if want == 0:
            bad = [l for l in err.splitlines() if l.startswith("error")]
            check(not bad, "error line(s) on stderr\n" + describe(argv, rc, out, err))
            pngs = []
            for opt, dest in outputs:
                if opt == "--screenshot-dir":
                    continue
                found = sorted(glob.glob(re.sub(r"%0?\d*d", "*", dest)))
                check(found, "%s %s was not written\n%s" % (opt, os.path.basename(dest),
                                                          describe(argv, rc, out, err)))
                pngs += [f for f in found if f.endswith(".png")]
            if sub == "walk":
                pngs.append(os.path.join(cwd, "mirage-spawn.png"))
            for f in pngs:
                check(os.path.isfile(f), "%s was not written\n%s" % (os.path.basename(f),
                                                                describe(argv, rc, out, err)))
                try:
                    h = mirage_png.header(f)
                except mirage_png.PngError as e:
                    raise Fail("%s: %s" % (os.path.basename(f), e))
                check("%dx%d" % (h["width"], h["height"]) == SIZE, "%s is %dx%d, not %s" % (
                    os.path.basename(f), h["width"], h["height"], SIZE))
        return "ran: %s -> exit %d" % (" ".join(os.path.relpath(a, self.tmp) if a.startswith(self.tmp)
                                                else os.path.basename(a) if a == binary else a
                                                for a in argv), rc)

    def line(self, cmd, status):
        w = words(cmd)
        check(w, "no command")
        head = w[0]
        if head == "./dev.sh":
            verb = w[1] if len(w) > 1 else "walk"  # no verb is walk
            check(verb in self.verbs, "`%s`: dev.sh takes %s" % (cmd, ", ".join(sorted(self.verbs))))
            return "dev.sh verb %s" % verb
        if head.startswith("bin/"):
            name = head[4:]
            check(name in self.progs, "`%s`: meson builds no program %s (it builds %s)" % (
                cmd, name, ", ".join(sorted(self.progs))))
            if name == "mirage":
                return self.mirage(w, status)
            self.check_options([self.progs[name]], options(w[1:]), cmd)
            return "options in --help"
        if head == ".venv/bin/python3":
            head, w = w[1], w[1:]
        check(os.path.isfile(os.path.join(SRC, head)), "`%s`: no %s in the source tree" % (cmd, head))
        venv = os.path.join(SRC, ".venv", "bin", "python3")
        if head.endswith(".py") and os.path.exists(venv) and options(w[1:]):
            self.check_options([venv, os.path.join(SRC, head)], options(w[1:]), cmd)
            return "options in --help"
        return "exists"


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(SRC, "build")
    binary = os.environ.get("MIRAGE_BIN") or os.path.join(SRC, "build", "engine", "app", "mirage")
    if not os.access(binary, os.X_OK):
        print("Bail out! no mirage binary at %s (set MIRAGE_BIN)" % binary)
        return 1
    env = dict(os.environ)
    env.setdefault("VK_ICD_FILENAMES", LVP_ICD)
    cmds = commands(os.path.join(SRC, "README.md"))
    seen, cases = set(), []
    for n, cmd, status in cmds:
        if (cmd, status) not in seen:
            seen.add((cmd, status))
            cases.append((n, cmd, status))
    with tempfile.TemporaryDirectory(prefix="mirage-readme-") as tmp:
        r = Readme(build, os.path.abspath(binary), tmp, env)
        # The README must keep examples that run: a check, a render, a walk.
        runnable = [c for _, c, _ in cases if c.startswith("bin/mirage ") and not is_synopsis(words(c))]
        print("1..%d" % (len(cases) + 1), flush=True)
        failed = 0
        for i, (n, cmd, status) in enumerate(cases, 1):
            name = "README.md:%d: %s" % (n, cmd)
            try:
                what = r.line(cmd, status)
                print("ok %d - %s (%s)" % (i, name, what), flush=True)
            except Exception as e:  # a Fail, or a bug in the test itself
                failed += 1
                not_ok(i, name, e)
        missing = [s for s in ("render", "check", "walk")
                   if not any(words(c)[1:2] == [s] for c in runnable)]
        if missing:
            failed += 1
            print("not ok %d - the README has runnable bin/mirage examples of render, check and walk" % (
                len(cases) + 1))
            print("# none of: " + ", ".join(missing))
        else:
            print("ok %d - the README has runnable bin/mirage examples of render, check and walk (%d)" % (
                len(cases) + 1, len(runnable)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
