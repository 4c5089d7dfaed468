#!/usr/bin/env python3
"""The README's test suites are meson's (tests/meson.build), both ways.

The README's *Tests* section lists one top-level bullet per suite,
`- **NAME**`. A bullet whose parenthesis ends in "SUITE suite", as
`- **minified** (`tests/test_minified.py`, accuracy suite)`, is a test NAME
of suite SUITE instead. Meson's side comes from the build tree's
meson-info/intro-tests.json (argv[1]: the build root). Prints TAP.
"""
import json
import os
import re
import sys

SRC = os.environ.get("MIRAGE_SOURCE", os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def readme_entries(path):
    """[(name, suite or None, line number)] of the Tests section's top-level bullets."""
    out, inside = [], False
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if line.startswith("## "):
                inside = line.strip() == "## Tests"
                continue
            m = inside and re.match(r"- \*\*([\w-]+)\*\*(.*)", line)
            if m:
                s = re.match(r"\s*\([^)]*?\b([\w-]+) suite\)", m.group(2))
                out.append((m.group(1), s.group(1) if s else None, n))
    return out


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(SRC, "build")
    with open(os.path.join(build, "meson-info", "intro-tests.json")) as f:
        tests = json.load(f)
    suites = {}  # suite -> its test names
    for t in tests:
        for s in t["suite"]:
            suites.setdefault(s.split(":", 1)[-1], set()).add(t["name"])
    readme = os.path.join(SRC, "README.md")
    entries = readme_entries(readme)
    named = {s if s else name for name, s, _ in entries}

    checks = []
    bad = ["README.md:%d: %s" % (n, s or name) for name, s, n in entries if (s or name) not in suites]
    checks.append(("every suite the README names is one of meson's (%s)" % ", ".join(sorted(suites)), bad))
    bad = ["%s (%d tests)" % (s, len(suites[s])) for s in sorted(suites) if s not in named]
    checks.append(("every meson suite has its bullet in the README's Tests section", bad))
    bad = ["README.md:%d: %s is not a test of suite %s" % (n, name, s)
           for name, s, n in entries if s and s in suites and name not in suites[s]]
    checks.append(("the tests the README places in a suite are in that suite", bad))

    print("1..%d" % len(checks))
    failed = 0
    for i, (what, bad) in enumerate(checks, 1):
        if bad:
            failed += 1
            print("not ok %d - %s" % (i, what))
            for b in bad:
                print("# " + b)
        else:
            print("ok %d - %s" % (i, what))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
