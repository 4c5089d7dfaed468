#!/bin/sh
# Mirage's one entry point on a Debian 12 machine.
#
#   ./dev.sh walk [LEVEL] [options]   install what is missing, build, walk LEVEL
#                                     (no display: the spawn view goes to mirage-spawn.png)
#   ./dev.sh test                     install, build (plain and ASan/UBSan), run every test
#                                     in both builds, print "N passed, N failed"
#   ./dev.sh bench                    build, run the benchmarks, write bench/*.json (and charts)
#   ./dev.sh charts                   bench/*.json (accuracy.json too) -> bench/*.png
#   ./dev.sh build                    install and build only
#
# Packages come from Debian 12 with apt-get (through sudo when not root).
set -eu
cd "$(dirname "$0")"

PACKAGES="gcc g++ pkg-config python3 python3-venv meson ninja-build glslang-tools spirv-tools
libvulkan-dev mesa-vulkan-drivers vulkan-tools vulkan-validationlayers
libembree-dev libuv1-dev libcglm-dev libtinyobjloader-dev libsdl2-dev libstb-dev libcjson-dev
libsodium-dev xvfb xauth"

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

build() { # dir [meson options]
    dir=$1
    shift
    if [ ! -f "$dir/build.ninja" ]; then
        meson setup "$dir" "$@" >/dev/null
    fi
    ninja -C "$dir" >/dev/null
}

# Totals of one `meson test` run, from its machine-readable log.
count_results() { # log file
    python3 - "$1" <<'PY'
import json, os, sys
ok = bad = 0
if not os.path.exists(sys.argv[1]):
    print(0, 1)  # no log: the run itself failed
    sys.exit(0)
for line in open(sys.argv[1]):
    r = json.loads(line).get("result")
    if r in ("OK", "EXPECTEDFAIL", "SKIP"):
        ok += 1
    else:
        bad += 1
print(ok, bad)
PY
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
    build build
    exec build/engine/app/mirage walk "$@"
    ;;
build)
    install_packages
    build build
    build build-asan -Db_sanitize=address,undefined -Db_lundef=false
    ;;
test)
    install_packages
    make_venv
    build build
    build build-asan -Db_sanitize=address,undefined -Db_lundef=false
    status=0
    log "tests (debugoptimized build)"
    meson test -C build --print-errorlogs "$@" || status=1
    set -- $(count_results build/meson-logs/testlog.json)
    passed=$1 failed=$2
    log "tests (ASan/UBSan build)"
    meson test -C build-asan --setup sanitize --print-errorlogs || status=1
    set -- $(count_results build-asan/meson-logs/testlog-sanitize.json)
    passed=$((passed + $1)) failed=$((failed + $2))
    echo "$passed passed, $failed failed"
    [ "$failed" -eq 0 ] || status=1
    exit $status
    ;;
bench)
    install_packages
    build build
    mkdir -p bench
    export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
    build/tools/mirage-bench-frames gallery --json bench/frames.json
    build/tools/mirage-bench-frames gallery --shading unlit --json bench/frames_unlit.json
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
    tools/bench_regen.sh bench/regen.json
    charts
    ;;
charts)
    charts
    ;;
*)
    echo "usage: ./dev.sh walk [LEVEL] | test | bench | charts | build" >&2
    exit 2
    ;;
esac
