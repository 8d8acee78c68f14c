# cli-lib.sh: what the CLI test scripts share, sourced after T (a fresh
# temporary directory) is set: pass/fail counting and the checks that run a
# command and look at its exit status and output.

pass=0
fail=0
ok() { pass=$((pass + 1)); }
bad() { fail=$((fail + 1)); echo "FAIL: $*" >&2; }

# expect_exit CODE CMD...: runs CMD, stdout to $T/out, stderr to $T/err.
expect_exit() {
	want=$1
	shift
	"$@" >"$T/out" 2>"$T/err"
	got=$?
	if [ "$got" -eq "$want" ]; then ok; else bad "exit $got, expected $want: $*"; cat "$T/err" >&2; fi
}

# expect_error CODE NEEDLE CMD...: fails with CODE and a single stderr line
# containing NEEDLE.
expect_error() {
	want=$1
	needle=$2
	shift 2
	expect_exit "$want" "$@"
	lines=$(wc -l <"$T/err")
	if [ "$lines" -eq 1 ] && grep -qF -- "$needle" "$T/err"; then ok; else
		bad "stderr of '$*' should be one line with '$needle':"; cat "$T/err" >&2; fi
}

# has NEEDLE FILE: FILE contains NEEDLE.
has() { if grep -qF -- "$1" "$2"; then ok; else bad "$2 lacks '$1'"; cat "$2" >&2; fi; }

# lacks NEEDLE FILE: FILE does not contain NEEDLE.
lacks() { if grep -qF -- "$1" "$2"; then bad "$2 has '$1'"; cat "$2" >&2; else ok; fi; }

# The closing line CI reads, and the exit status.
finish() {
	echo "$pass passed, $fail failed"
	[ "$fail" -eq 0 ]
}
