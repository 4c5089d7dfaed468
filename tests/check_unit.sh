#!/bin/sh
# The worker daemon's systemd unit (tools/mirage-worker.service), checked
# without running it: a copy whose ExecStart names MIRAGE_WORKER (the built
# daemon; /bin/true while no build gives one) passes `systemd-analyze
# verify` with no output at all, its `systemd-analyze security --offline=yes`
# exposure is at most THRESHOLD (printed), and it keeps the settings the
# daemon and the operators rely on. Prints TAP. Without systemd-analyze:
# one skip locally, a failure in CI (tests/missing_tool.sh).
#   check_unit.sh [MIRAGE_WORKER]
# meson passes the daemon relative to the build directory, the test's working
# directory; systemd wants ExecStart's program absolute.
case ${1-} in
"" | /*) exe=${1-} ;;
*) exe=$(pwd)/$1 ;;
esac
cd "${MIRAGE_SOURCE:-$(dirname "$0")/..}" || exit 1
unit=tools/mirage-worker.service
prog=/usr/local/bin/mirage-worker # ExecStart's program in the unit as shipped
threshold=15                      # exposure x 10: 1.5 (measured 1.0, systemd 252)

command -v systemd-analyze >/dev/null 2>&1 || exec sh tests/missing_tool.sh systemd-analyze systemd

tmp=$(mktemp -d) || exit 1
trap 'rm -rf "$tmp"' EXIT
echo "1..3"
failed=0
# result N WHAT OUTPUT: ok when OUTPUT is empty, else not ok with OUTPUT as diagnostics.
result() {
    if [ -z "$3" ]; then
        echo "ok $1 - $2"
    else
        echo "not ok $1 - $2"
        printf '%s\n' "$3" | sed 's/^/# /'
        failed=1
    fi
}

if [ -n "$exe" ]; then
    [ -f "$exe" ] && [ -x "$exe" ] || { result 1 "systemd-analyze verify" "$exe: not an executable file"; exit 1; }
else
    exe=/bin/true
    echo "# no mirage-worker given: ExecStart checked with $exe in its place"
fi
copy=$tmp/mirage-worker.service
sed "s|^ExecStart=$prog |ExecStart=$exe |" "$unit" >"$copy" || exit 1

# 1: systemd-analyze verify says nothing (any warning fails), and the copy
# really runs $exe.
if grep -q "^ExecStart=$exe " "$copy"; then
    out=$(SYSTEMD_COLORS=0 systemd-analyze verify "$copy" 2>&1) || out="${out:-exit status $?}"
else
    out="$unit: no line starting 'ExecStart=$prog ' to point at $exe"
fi
result 1 "systemd-analyze verify $unit (ExecStart=$exe)" "$out"

# 2: the sandbox's exposure, as systemd-analyze scores it (0 to 10, lower is better).
out=$(SYSTEMD_COLORS=0 systemd-analyze security --offline=yes --threshold=$threshold --no-pager "$copy" 2>&1)
rc=$?
score=$(printf '%s\n' "$out" | sed -n 's/.*Overall exposure level for [^:]*: \([0-9][0-9.]*\).*/\1/p')
limit=$(echo "$threshold" | sed 's/\(.\)$/.\1/; s/^\./0./')
if [ $rc -eq 0 ] && [ -n "$score" ]; then
    result 2 "systemd-analyze security --offline=yes: exposure $score (at most $limit)" ""
else
    result 2 "systemd-analyze security --offline=yes: exposure ${score:-unknown} (at most $limit)" \
        "$(printf '%s\n' "$out" | grep -E '^✗|Overall|rror' || printf '%s\n' "$out")"
fi

# 3: what no score checks: the key comes from systemd's credentials, the
# cache directory is the daemon's --cache-dir, the daemon listens beyond
# loopback, yields the CPU, stops on SIGTERM and restarts after a failure.
missing=""
for want in \
    'DynamicUser=yes' \
    'LoadCredential=mirage.key:/etc/mirage/worker.key' \
    'CacheDirectory=mirage-worker' \
    'ProtectSystem=strict' \
    'NoNewPrivileges=yes' \
    'PrivateTmp=yes' \
    'Nice=10' \
    'KillSignal=SIGTERM' \
    'Restart=on-failure'; do
    grep -qxF "$want" "$unit" || missing="$missing$want
"
done
for arg in '--listen 0.0.0.0:7878' '--key-file ${CREDENTIALS_DIRECTORY}/mirage.key' '--cache-dir ${CACHE_DIRECTORY}'; do
    grep "^ExecStart=" "$unit" | grep -qF -- " $arg" || missing="${missing}ExecStart= $arg
"
done
result 3 "$unit keeps the daemon's credential, cache, listen, nice, stop and restart settings" \
    "$(printf '%s' "$missing" | sed 's/^/missing: /')"
exit $failed
