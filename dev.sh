#!/bin/sh
# Mirage's one entry point on a Debian 12 machine.
#
#   ./dev.sh walk [LEVEL] [options]   install what is missing, build, walk LEVEL
#                                     (no display: the spawn view goes to mirage-spawn.png)
#   ./dev.sh test [ARGS]              install, build (plain and ASan/UBSan), run every test
#                                     in both builds (ARGS go to both `meson test` runs), then
#                                     the ThreadSanitizer tree (build-tsan/, gcc: the net suite,
#                                     the core unit test and vob_system, TSAN_TESTS; ARGS go
#                                     there too), then the fuzz step (build-fuzz/,
#                                     tests/fuzz/README.md), print "N passed, N failed,
#                                     N skipped"; with CI=true a skip fails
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
libsodium-dev xvfb xauth systemd
clang libclang-rt-14-dev"
# (libclang-rt-14-dev holds libFuzzer, which clang only recommends: named here,
# since packages go in with --no-install-recommends.)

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
# The libFuzzer tree, build-fuzz/, with CC=clang CXX=clang++ (fuzz_step).
FUZZ_OPTS="$ASAN_OPTS -Dfuzz=true"
# The ThreadSanitizer tree, build-tsan/ (gcc; TSan and ASan cannot share a tree).
TSAN_OPTS="-Dbuildtype=debugoptimized -Db_sanitize=thread -Db_lundef=false"
# What it runs (meson test names): the tests with threads of Mirage's own
# that share data (the queues, the worker system's tile protocol, the
# cluster client and the worker daemon), not the GPU, window or accuracy
# suites, whose threads are lavapipe's.
TSAN_TESTS="core vob_system net net_faults net_worker systemd-unit"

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

# Sets a tree up, or configures it again when its options differ; 1 (said
# so) when that fails.
configure() { # dir -Dname=value...
    dir=$1
    shift
    if [ -f "$dir/build.ninja" ]; then
        stale=$(options_differ "$dir" "$@") || stale="its options cannot be read"
        if [ -n "$stale" ]; then
            log "$dir: configured otherwise ($stale): configuring it again"
            # meson configure, not setup --reconfigure: meson 1.0's reconfigure
            # leaves b_* options as they were.
            meson configure "$dir" "$@" >/dev/null ||
                { log "$dir: meson configure failed: wiping it"; meson setup --wipe "$dir" "$@" >/dev/null; } ||
                { log "$dir: meson setup --wipe failed"; return 1; }
            stale=$(options_differ "$dir" "$@") || stale="its options cannot be read"
            if [ -n "$stale" ]; then
                log "$dir: still configured otherwise after configuring it again ($stale)"
                return 1
            fi
        fi
    else
        meson setup "$dir" "$@" >/dev/null || { log "$dir: meson setup failed"; return 1; }
    fi
}

build() { # dir -Dname=value...
    configure "$@" || exit 1
    dir=$1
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

# The fuzz step (tests/fuzz/README.md): the libFuzzer targets built alone in
# build-fuzz/ (clang, ASan/UBSan; not the engine), each target's committed
# corpus checked to still decode (make_seeds) and replayed with its
# regression inputs, then fuzzed for MIRAGE_FUZZ_TIME seconds (30; 0: replay
# only) from a fixed seed. New inputs, crashes and logs go to
# build-fuzz/fuzz/TARGET/, emptied first; the corpus is never written.
# Adds a pass or a failure per target to passed and failed; a failure is one
# line naming the input that crashed. Prints "fuzz: ..." with the executions.
FUZZ_TARGETS="fuzz_frame:frame fuzz_tile:tile fuzz_level:level"
fuzz_step() {
    fuzz_time=${MIRAGE_FUZZ_TIME:-30}
    summary="" fuzz_failed=""
    if ! fuzz_build; then
        for tc in $FUZZ_TARGETS; do
            summary="${summary:+$summary, }${tc%%:*} not built"
            failed=$((failed + 1))
        done
        echo "fuzz: $summary"
        return 0
    fi
    # The targets at once (each is one process of one thread; on two cores
    # three of them take half the time of one after another), each's
    # outcome in build-fuzz/TARGET.result: "ok EXECS" or "failed".
    for tc in $FUZZ_TARGETS; do
        t=${tc%%:*}
        (if fuzz_target "$t" "${tc#*:}" "$fuzz_time"; then echo "ok $execs"; else echo failed; fi) \
            >"build-fuzz/$t.result" &
    done
    wait
    for tc in $FUZZ_TARGETS; do
        t=${tc%%:*}
        result=$(cat "build-fuzz/$t.result" 2>/dev/null || echo failed)
        case "$result" in
        ok*)
            passed=$((passed + 1))
            if [ "$fuzz_time" -gt 0 ]; then
                summary="${summary:+$summary, }$t ${result#ok } execs"
            else
                summary="${summary:+$summary, }$t replayed"
            fi
            ;;
        *)
            failed=$((failed + 1)) fuzz_failed=1
            summary="${summary:+$summary, }$t FAILED"
            ;;
        esac
    done
    [ -n "$fuzz_failed" ] || summary="$summary, no crash"
    echo "fuzz: $summary"
}

fuzz_build() {
    # A tree set up by another compiler cannot be switched to clang: set up anew.
    if [ -f build-fuzz/build.ninja ] &&
        [ "$(awk '/^rule c_COMPILER/ { getline; print $3; exit }' build-fuzz/build.ninja)" != clang ]; then
        log "build-fuzz: not configured with clang: setting it up again"
        rm -rf build-fuzz
    fi
    # shellcheck disable=SC2086
    (CC=clang CXX=clang++ && export CC CXX && configure build-fuzz $FUZZ_OPTS) || return 1
    log "fuzz: building build-fuzz/ (the fuzz targets alone)"
    ninja -C build-fuzz tests/fuzz/fuzz_frame tests/fuzz/fuzz_tile tests/fuzz/fuzz_level tests/fuzz/make_seeds \
        >build-fuzz/fuzz-build.log 2>&1 ||
        { log "build-fuzz: the fuzz targets do not build (build-fuzz/fuzz-build.log)"; return 1; }
}

# One target: 0, and its executions in execs; 1 with one line saying why.
fuzz_target() { # target, corpus name, seconds
    exe=build-fuzz/tests/fuzz/$1
    scratch=build-fuzz/fuzz/$1
    execs=0
    rm -rf "$scratch"
    mkdir -p "$scratch/corpus" "$scratch/artifacts"
    inputs="tests/fuzz/corpus/$2"
    [ ! -d "tests/fuzz/regress/$1" ] || inputs="$inputs tests/fuzz/regress/$1"
    build-fuzz/tests/fuzz/make_seeds "check-$2" "tests/fuzz/corpus/$2" >"$scratch/check.log" 2>&1 ||
        { log "$1: the committed corpus no longer decodes ($scratch/check.log): $(grep -m1 refused "$scratch/check.log")"; return 1; }
    # UBSan stops at its first report, so that libFuzzer keeps the input.
    export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
    log "fuzz: $1: replaying $inputs"
    # shellcheck disable=SC2086
    "$exe" -runs=0 -timeout=10 -artifact_prefix="$scratch/artifacts/" $inputs >"$scratch/replay.log" 2>&1 ||
        { fuzz_crash "$1" "$scratch/replay.log"; return 1; }
    [ "$3" -gt 0 ] || return 0
    log "fuzz: $1: fuzzing for $3 s (seed 1)"
    # shellcheck disable=SC2086
    "$exe" -seed=1 -max_total_time="$3" -timeout=10 -print_final_stats=1 -artifact_prefix="$scratch/artifacts/" \
        "$scratch/corpus" $inputs >"$scratch/fuzz.log" 2>&1 ||
        { fuzz_crash "$1" "$scratch/fuzz.log"; return 1; }
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$scratch/fuzz.log")
}

fuzz_crash() { # target, log
    # The target's own words (a failed round-trip), else the sanitizer's summary.
    what=$(grep -m1 "^$1: " "$2" | cut -c1-200)
    [ -n "$what" ] || what=$(grep -m1 '^SUMMARY: ' "$2" | cut -c10- | cut -c1-200)
    input=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$2" | head -n1)
    log "$1: ${what:-failed}: input ${input:-none written} (log $2; to keep it as a regression input, copy it to tests/fuzz/regress/$1/)"
}

# The ThreadSanitizer tree: built whole (the programs the net tests spawn
# and most of the rest; a minute), then TSAN_TESTS under `meson test --setup
# tsan` (tests/meson.build: the first report fails the test), two at a
# time: their time is mostly their workers' paced tracing and the
# timers' (net and net_faults beside each other took 200 s, one after the
# other 340 s), the engines wait up to 20 s for sanitized workers to load a
# level, and time bounds stretch by mirage_tap.slowdown(). ARGS narrow them
# (--suite net); when they leave none, nothing is counted.
tsan_step() { # meson test ARGS
    # shellcheck disable=SC2086
    build build-tsan $TSAN_OPTS
    log "tests (ThreadSanitizer build: $TSAN_TESTS)"
    rc=0
    # shellcheck disable=SC2086
    meson test -C build-tsan --setup tsan --num-processes 2 --print-errorlogs "$@" $TSAN_TESTS || rc=1
    if [ -f build-tsan/meson-logs/testlog-tsan.json ] || [ "$rc" -ne 0 ]; then
        add_results build-tsan/meson-logs/testlog-tsan.json build-tsan
    fi
    return $rc
}

# Appends "TREE Ns" to times: the seconds since the last lap (t0).
lap() { # tree
    now=$(date +%s)
    times="$times $1 $((now - t0))s"
    t0=$now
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
    tb=$(date +%s)
    # shellcheck disable=SC2086
    build build $PLAIN_OPTS
    # shellcheck disable=SC2086
    build build-asan $ASAN_OPTS
    build_s=$(($(date +%s) - tb))
    status=0 passed=0 failed=0 skipped=0 skipped_names=""
    # Stale logs must not be counted as this run's.
    rm -f build/meson-logs/testlog.json build-asan/meson-logs/testlog-sanitize.json \
        build-tsan/meson-logs/testlog-tsan.json
    times=""
    t0=$(date +%s)
    log "tests (debugoptimized build)"
    meson test -C build --print-errorlogs "$@" || status=1
    add_results build/meson-logs/testlog.json build
    lap build
    log "tests (ASan/UBSan build)"
    meson test -C build-asan --setup sanitize --print-errorlogs "$@" || status=1
    add_results build-asan/meson-logs/testlog-sanitize.json build-asan
    lap build-asan
    tsan_step "$@" || status=1
    lap build-tsan
    fuzz_step
    lap build-fuzz
    [ -z "$skipped_names" ] || log "skipped: $skipped_names"
    echo "wall time: building build and build-asan ${build_s}s, tests:$times (build-tsan and build-fuzz with their builds)"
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
    .venv/bin/python3 tools/bench_net.py --json bench/net.json
    .venv/bin/python3 tools/bench_cluster.py --json bench/cluster.json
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
