#!/bin/sh
# Dependencies stay in their rooms (DESIGN §3, STYLE §1): Vulkan only in
# engine/gpu and engine/render, Embree only in engine/ray, uv.h only in net/,
# SDL only in engine/app, C++ only in the tinyobjloader shim, and the scene
# module on core alone. The gpu module's own tests (tests/test_gpu_*.c) may
# include gpu.h and Vulkan; every other test reaches the GPU through rdr.h.
# Prints TAP; any include out of place fails.
cd "${MIRAGE_SOURCE:-$(dirname "$0")/..}" || exit 1
n=0 failed=0
rule() { # name, pattern, allowed-path regex
    n=$((n + 1))
    bad=$(grep -rlE "$2" engine net tools tests --include='*.c' --include='*.h' --include='*.cpp' 2>/dev/null |
          grep -vE "$3" | grep -v '^tests/check_layers.sh$')
    if [ -n "$bad" ]; then
        echo "not ok $n - $1"
        for f in $bad; do echo "# $f"; done
        failed=1
    else
        echo "ok $n - $1"
    fi
}
echo "1..9"
rule "vulkan_only_in_gpu_and_render" '#include <vulkan/' '^(engine/(gpu|render)/|tests/test_gpu_[a-z_]*\.c$)'
rule "embree_only_in_ray" '#include <embree3/' '^engine/ray/'
rule "libuv_only_in_net" '#include <uv\.h>' '^net/'
rule "sdl_only_in_app" '#include <SDL2?/' '^engine/app/'
rule "tinyobjloader_only_in_the_shim" 'tiny_obj_loader\.h' '^engine/level/obj_shim\.cpp$'
rule "gpu_header_only_in_gpu_and_render" '#include "gpu\.h"' '^(engine/(gpu|render)/|tests/test_gpu_[a-z_]*\.c$)'
rule "scene_depends_on_core_alone" '#include "(lvl|rdr|ray|trc|gpu|app|net|vob|shd)[a-z_]*\.h"' '^(engine/(level|render|ray|trace|vobj|shadow|gpu|app)|tools|tests|net)/'
rule "optics_know_no_gpu" '#include "(rdr|gpu)[a-z_]*\.h"' '^(engine/(render|gpu|app)|tools|tests)/'
n=$((n + 1))
cpp=$(find engine net tools tests -name '*.cpp' -o -name '*.cc' -o -name '*.cxx' | grep -v '^engine/level/obj_shim\.cpp$')
if [ -z "$cpp" ]; then
    echo "ok $n - cpp_only_in_the_shim"
else
    echo "not ok $n - cpp_only_in_the_shim"
    echo "# $cpp"
    failed=1
fi
exit $failed
