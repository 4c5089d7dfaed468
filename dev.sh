#!/bin/sh
# Mirage's one entry point on a Debian 12 machine.
#
#   ./dev.sh walk [LEVEL] [options]   install what is missing, build, walk LEVEL
#                                     (no display: the spawn view goes to mirage-spawn.png)
#   ./dev.sh test [ARGS]              install, build (plain and ASan/UBSan), run every test
#                                     in both builds (ARGS go to both `meson test` runs), print
#                                     "N passed, N failed, N skipped"; with CI=true a skip fails
#   ./dev.sh bench                    build, run the benchmarks, write bench/*.json (and charts)
#   ./dev.sh charts                   bench/*.json (accuracy.json too) -> bench/*.png
#   ./dev.sh truth [LEVEL,...]        Mitsuba 3's unlit references of the levels' cameras
#                                     -> tests/data/mitsuba (after a level changes; commit them)
#   ./dev.sh build                    install and build only
#
# Packages come from Debian 12 with apt-get (through sudo when not root).
set -eu
cd "$(dirname "$0")"

PACKAGES="gcc g++ pkg-config python3 python3-venv meson ninja-build glslang-tools spirv-tools
libvulkan-dev mesa-vulkan-drivers vulkan-tools vulkan-validationlayers
libembree-dev libuv1-dev libcglm-dev libtinyobjloader-dev libsdl2-dev libstb-dev libcjson-dev
libsodium-dev xvfb xauth systemd"

log() { printf '%s\n' "dev.sh: $*" >&2; }

install_packages() {
    missing=""
    for p in $PACKAGES; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
    done
    [ -z "$missing" ] && return 0
    log "installing:$missing"
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends $missing >/dev/null
}

# The accuracy tests measure FLIP with flip-evaluator, and tools/chart.py draws with matplotlib,
# in a virtualenv of our own.
VENV_PIP="flip-evaluator==1.7 numpy==2.4.6 matplotlib==3.11.2"
make_venv() {
    if [ -x .venv/bin/python3 ] && .venv/bin/python3 -c "import flip_evaluator, numpy, matplotlib" 2>/dev/null; then
        return 0
    fi
    # Into the venv that is there, if any: what else it holds (mitsuba for
    # tools/mitsuba_truth.py) stays.
    [ -x .venv/bin/python3 ] || { log "making .venv"; python3 -m venv .venv; }
    log "installing into .venv: $VENV_PIP"
    # shellcheck disable=SC2086
    .venv/bin/pip install -q --disable-pip-version-check $VENV_PIP
}

# What each tree is configured with; every option named, so that a tree
# configured otherwise (a build-asan/ without sanitizers) is told apart.
PLAIN_OPTS="-Dbuildtype=debugoptimized -Db_sanitize=none -Db_lundef=true"
ASAN_OPTS="-Dbuildtype=debugoptimized -Db_sanitize=address,undefined -Db_lundef=false"

in_ci() { case "${CI:-}" in "" | 0) return 1 ;; *) return 0 ;; esac }

# The options of a configured tree that differ from -Dname=value..., as
# "name is HAVE, not WANT" joined by "; " (nothing when they all agree).
options_differ() { # dir -Dname=value...
    dir=$1
    shift
    meson introspect --buildoptions "$dir" | python3 -c '
import json, sys
have = {o["name"]: o["value"] for o in json.load(sys.stdin)}
def text(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return ",".join(v) if isinstance(v, list) else str(v)
out = []
for a in sys.argv[1:]:
    name, _, want = a[2:].partition("=")
    if name not in have or text(have[name]) != want:
        out.append("%s is %s, not %s" % (name, text(have[name]) if name in have else "unset", want))
print("; ".join(out))
' "$@"
}

build() { # dir -Dname=value...
    dir=$1
    shift
    if [ -f "$dir/build.ninja" ]; then
        stale=$(options_differ "$dir" "$@") || stale="its options cannot be read"
        if [ -n "$stale" ]; then
            log "$dir: configured otherwise ($stale): configuring it again"
            # meson configure, not setup --reconfigure: meson 1.0's reconfigure
            # leaves b_* options as they were.
            meson configure "$dir" "$@" >/dev/null ||
                { log "$dir: meson configure failed: wiping it"; meson setup --wipe "$dir" "$@" >/dev/null; }
            stale=$(options_differ "$dir" "$@")
            if [ -n "$stale" ]; then
                log "$dir: still configured otherwise after configuring it again ($stale)"
                exit 1
            fi
        fi
    else
        meson setup "$dir" "$@" >/dev/null
    fi
    ninja -C "$dir" >/dev/null
    [ "$dir" != build ] || link_programs "$dir"
}

# bin/ (gitignored): a symlink to each program the plain tree builds, every
# executable meson defines outside tests/ (bin/mirage -> ../build/engine/app/mirage,
# bin/mirage-bench-* -> ../build/tools/), so that the README's commands run as
# written from the repository root. Links to programs no longer built go.
link_programs() { # dir
    targets=$(meson introspect --targets "$1")
    links=$(printf '%s' "$targets" | python3 -c '
import json, os, sys
root = os.path.realpath(".")
for t in json.load(sys.stdin):
    where = os.path.relpath(os.path.realpath(t["defined_in"]), root)
    if t["type"] == "executable" and not where.startswith("tests" + os.sep):
        for f in t["filename"]:
            print(os.path.relpath(os.path.realpath(f), os.path.join(root, "bin")))
')
    mkdir -p bin
    for f in bin/*; do
        [ ! -L "$f" ] || rm -f "$f"
    done
    for rel in $links; do
        ln -s "$rel" "bin/${rel##*/}"
    done
}

# Totals of one `meson test` run, from its machine-readable log: "PASSED FAILED
# SKIPPED", a tab, and the skipped tests named, comma-separated. A test counts
# as skipped when meson says so or when any of its TAP cases says "# SKIP":
# it did not run whole, so it did not pass.
count_results() { # log file, the tree's name in the names
    python3 - "$1" "$2" <<'PY'
import json, os, re, sys
log, tree = sys.argv[1], sys.argv[2]
passed = failed = 0
skipped = []
if not os.path.exists(log):
    print("0 1 0\t")  # no log: the run itself failed
    sys.exit(0)
for line in open(log):
    t = json.loads(line)
    name, r, out = t["name"].split(" / ", 1)[-1], t.get("result"), t.get("stdout") or ""
    cases = re.findall(r"^ok \d+ - (.*?) # SKIP\b ?(.*)$", out, re.M)
    whole = re.search(r"^1\.\.0 # SKIP\b ?(.*)$", out, re.M)
    why = whole.group(1) if whole else "; ".join("%s: %s" % c if c[1] else c[0] for c in cases)
    if r == "SKIP" or (r in ("OK", "EXPECTEDFAIL") and cases):
        skipped.append("%s: %s%s" % (tree, name, " (%s)" % why if why else ""))
    elif r in ("OK", "EXPECTEDFAIL"):
        passed += 1
    else:
        failed += 1
print("%d %d %d\t%s" % (passed, failed, len(skipped), ", ".join(skipped)))
PY
}

# Adds one run's totals to passed, failed, skipped and skipped_names.
add_results() { # log file, the tree's name
    line=$(count_results "$1" "$2")
    tab=$(printf '\t')
    names=${line#*"$tab"}
    set -- ${line%%"$tab"*}
    passed=$((passed + $1)) failed=$((failed + $2)) skipped=$((skipped + $3))
    [ -z "$names" ] || skipped_names="${skipped_names:+$skipped_names, }$names"
}

# Charts (PNG) from the benchmarks' and the accuracy suite's JSON in bench/, drawn by
# tools/chart.py with the venv's matplotlib.
charts() {
    make_venv
    .venv/bin/python3 tools/chart.py --out bench
}

cmd=${1:-walk}
[ $# -gt 0 ] && shift
case "$cmd" in
walk)
    install_packages
    # shellcheck disable=SC2086
    build build $PLAIN_OPTS
    exec build/engine/app/mirage walk "$@"
    ;;
build)
    install_packages
    # shellcheck disable=SC2086
    build build $PLAIN_OPTS
    # shellcheck disable=SC2086
    build build-asan $ASAN_OPTS
    ;;
test)
    install_packages
    make_venv
    # shellcheck disable=SC2086
    build build $PLAIN_OPTS
    # shellcheck disable=SC2086
    build build-asan $ASAN_OPTS
    status=0 passed=0 failed=0 skipped=0 skipped_names=""
    # Stale logs must not be counted as this run's.
    rm -f build/meson-logs/testlog.json build-asan/meson-logs/testlog-sanitize.json
    log "tests (debugoptimized build)"
    meson test -C build --print-errorlogs "$@" || status=1
    add_results build/meson-logs/testlog.json build
    log "tests (ASan/UBSan build)"
    meson test -C build-asan --setup sanitize --print-errorlogs "$@" || status=1
    add_results build-asan/meson-logs/testlog-sanitize.json build-asan
    [ -z "$skipped_names" ] || log "skipped: $skipped_names"
    echo "$passed passed, $failed failed, $skipped skipped"
    [ "$failed" -eq 0 ] || status=1
    if in_ci && [ "$skipped" -gt 0 ]; then
        log "CI: $skipped skipped test(s), which CI counts as failures: $skipped_names"
        status=1
    fi
    exit $status
    ;;
bench)
    install_packages
    # shellcheck disable=SC2086
    build build $PLAIN_OPTS
    mkdir -p bench
    export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
    build/tools/mirage-bench-frames gallery --json bench/frames.json
    build/tools/mirage-bench-frames gallery --shading unlit --json bench/frames_unlit.json
    # The same without anisotropic filtering (trilinear alone): what the README's textures paragraph compares.
    build/tools/mirage-bench-frames gallery --anisotropy 1 --json bench/frames_aniso1.json
    build/tools/mirage-bench-frames gallery --shading unlit --anisotropy 1 --json bench/frames_unlit_aniso1.json
    for run in "lit --shadows on" "lit --shadows off" "unlit --shadows off"; do
        set -- $run
        name=$1_$3
        xvfb-run -a -s "-screen 0 1280x800x24" build/engine/app/mirage walk gallery --frames 600 \
            --script tests/data/walk/tour.script --shading $1 --shadows $3 --no-vsync \
            --stats bench/window_$name.json >/dev/null
        python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print('window %s 1280x720: %.1f fps (median %.1f ms, p99 %.1f ms, %d frames)' % (sys.argv[2], s['fps'], s['median_ms'], s['p99_ms'], s['frames']))" bench/window_$name.json "$1, shadows $3"
    done
    build/tools/mirage-bench-shadows --json bench/shadows.json
    build/tools/mirage-bench-vobj --json bench/vobj_gen.json
    # Cost against accuracy per camera; MIRAGE_BASELINE=DIR also measures an older build beside it.
    make_venv
    .venv/bin/python3 tools/bench_vobj.py --json bench/vobj.json ${MIRAGE_BASELINE:+--baseline "$MIRAGE_BASELINE"}
    .venv/bin/python3 tools/bench_textures.py --json bench/textures.json
    tools/bench_regen.sh bench/regen.json
    python3 tools/bench_net.py --json bench/net.json
    charts
    ;;
truth)
    make_venv
    .venv/bin/python3 -c "import mitsuba" 2>/dev/null ||
        .venv/bin/pip install -q --disable-pip-version-check mitsuba==3.9.1
    .venv/bin/python3 tools/mitsuba_truth.py ${1:+--levels "$1"}
    ;;
charts)
    charts
    ;;
*)
    echo "usage: ./dev.sh walk [LEVEL] | test [MESON TEST ARGS] | bench | charts | truth [LEVEL,...] | build" >&2
    exit 2
    ;;
esac
