#!/bin/sh
# tests/fuzz/run.sh: the fuzzers.  Makes (or refreshes) a clang build of
# its own with libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer
# (BUILD/fuzz-build), then runs each harness for SECONDS on its seed corpus
# (tests/fuzz/corpus/NAME, read only; what the fuzzer learns goes to a
# scratch folder).  A crash, leak or undefined behaviour fails the run and
# its input is kept as BUILD/fuzz-build/crash-NAME-*: copy it into
# tests/fuzz/corpus/NAME so that the replay tests run it from then on.
# Usage: tests/fuzz/run.sh BUILD_DIR SOURCE_DIR [SECONDS [HARNESS...]]
#   CI: 15 seconds each (a minute in all); for hours:
#   tests/fuzz/run.sh build . 3600
set -u
B=${1:?build dir}
S=${2:?source dir}
secs=${3:-15}
[ $# -ge 3 ] && shift 3 || shift $#
names=${*:-image text blob options}
F="$B/fuzz-build"
if ! command -v clang >/dev/null 2>&1; then
	echo "fuzz: clang is not installed (tools/setup installs it): skipped"
	exit 77
fi
if [ ! -f "$F/build.ninja" ]; then
	CC=clang meson setup "$F" "$S" -Dfuzz=true -Db_sanitize=address,undefined \
		-Db_lundef=false -Dc_args=-fno-sanitize-recover=all \
		--buildtype=debugoptimized >"$F.log" 2>&1 ||
		{ cat "$F.log"; echo "fuzz: cannot configure a clang build: skipped"; exit 77; }
fi
targets=""
for h in $names; do targets="$targets tests/fuzz/fuzz-$h"; done
# shellcheck disable=SC2086
ninja -C "$F" $targets >"$F.log" 2>&1 || { cat "$F.log"; exit 1; }
pass=0
fail=0
for h in $names; do
	work=$(mktemp -d "${TMPDIR:-/tmp}/gsc-fuzz-$h-XXXXXX")
	UBSAN_OPTIONS=print_stacktrace=1 "$F/tests/fuzz/fuzz-$h" -max_total_time="$secs" \
		-timeout=10 -rss_limit_mb=1024 -max_len=65536 \
		-artifact_prefix="$F/crash-$h-" -print_final_stats=1 \
		"$work" "$S/tests/fuzz/corpus/$h" >"$work.log" 2>&1
	st=$?
	runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work.log")
	cov=$(grep -o 'cov: [0-9]*' "$work.log" | tail -n 1)
	if [ "$st" -eq 0 ]; then
		pass=$((pass + 1))
		echo "fuzz-$h: ${runs:-?} runs in ${secs} s, $cov, no failure"
	else
		fail=$((fail + 1))
		tail -n 40 "$work.log"
		mv "$work.log" "$F/fuzz-$h.log"
		echo "fuzz-$h: FAILED (exit $st); input kept as $F/crash-$h-*, log as $F/fuzz-$h.log"
	fi
	rm -rf "$work" "$work.log"
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
