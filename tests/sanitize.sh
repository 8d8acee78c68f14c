#!/bin/sh
# tests/sanitize.sh: the unit suite under AddressSanitizer and
# UndefinedBehaviorSanitizer, in a build of its own (BUILD/asan-build, made
# or refreshed here), with the 'asan' test setup of meson.build (every
# error fatal).  Ends with the inner run's "N passed, N failed".
# Usage: tests/sanitize.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
S=${2:?source dir}
A="$B/asan-build"
if [ ! -f "$A/build.ninja" ]; then
	meson setup "$A" "$S" -Db_sanitize=address,undefined -Db_lundef=false \
		-Dc_args=-fno-sanitize-recover=all --buildtype=debugoptimized >"$A.log" 2>&1 ||
		{ cat "$A.log"; echo "sanitize: cannot configure a sanitizer build: skipped"; exit 77; }
fi
ninja -C "$A" >"$A.log" 2>&1 || { cat "$A.log"; exit 1; }
meson test -C "$A" --setup asan --suite unit --print-errorlogs >"$A.log" 2>&1
rc=$?
grep -E '^ *[0-9]+/[0-9]+ ' "$A.log"
[ "$rc" -eq 0 ] || cat "$A.log"
ok=$(sed -n 's/^Ok: *\([0-9]*\).*/\1/p' "$A.log")
bad=$(sed -n 's/^Fail: *\([0-9]*\).*/\1/p' "$A.log")
echo "${ok:-0} passed, ${bad:-1} failed"
exit "$rc"
