#!/bin/sh
# A tool the build did not find (tests/meson.build): the tests it would run
# are one skip locally and one failure in CI (CI=true), never silently gone.
#   missing_tool.sh TOOL DEBIAN_PACKAGE
case "${CI:-}" in
"" | 0)
    echo "1..0 # SKIP $1 not found (apt-get install $2)"
    ;;
*)
    echo "1..1"
    echo "not ok 1 - $1 not found, so its tests cannot run (CI: a failure; apt-get install $2)"
    exit 1
    ;;
esac
