#!/bin/sh
# Every public header compiles alone as C11 (sokol tests/compile): it
# includes what it uses. Prints TAP.
cd "${MIRAGE_SOURCE:-$(dirname "$0")/..}" || exit 1
CC=${CC:-cc}
inc="-Iengine/core -Iengine/scene -Iengine/level -Iengine/ray -Iengine/trace -Iengine/vobj -Iengine/shadow -Iengine/gpu -Iengine/render"
inc="$inc -Iengine/app -Ishaders"
inc="$inc $(pkg-config --cflags cglm vulkan libcjson 2>/dev/null)"
set -- engine/core/core.h engine/core/core_math.h engine/core/core_json.h engine/scene/scn.h engine/level/lvl.h engine/ray/ray.h \
       engine/trace/trc.h engine/vobj/vob.h engine/shadow/shd.h \
       engine/gpu/gpu.h engine/render/rdr.h engine/render/rdr_portal.h engine/app/app.h engine/app/app_move.h
echo "1..$#"
n=0 failed=0
tmp=$(mktemp -d)
for h in "$@"; do
    n=$((n + 1))
    printf '#include "%s"\n' "$PWD/$h" > "$tmp/t.c"
    if out=$($CC -std=c11 -D_POSIX_C_SOURCE=200809L -Wall -Wextra -Werror $inc -fsyntax-only "$tmp/t.c" 2>&1); then
        echo "ok $n - $h"
    else
        echo "not ok $n - $h"
        echo "$out" | sed 's/^/# /'
        failed=1
    fi
done
rm -rf "$tmp"
exit $failed
