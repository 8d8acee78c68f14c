#!/bin/sh
# test-habits.sh: the command-line habits of issue 10: the default store
# ($GSC_DB, else gsc.db here), --version, - for standard input and output,
# --quiet, several queries with JSON Lines, --list, and the matrix for
# NumPy (.npy beside its names, in the order of list).
# Usage: test-habits.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
M="$B/cli/gsc-match"
G="$B/cli/gsc-gen"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-habits-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"
"$G" --dataset "$T/set" --count 3 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
unset GSC_DB
cd "$T" || exit 1

# --- --version on every command, the same version
for cmd in "$I" "$Q" "$M" "$G" "$B/cli/gsc-serve"; do
	expect_exit 0 "$cmd" --version
	has "(gsc) " "$T/out"
done
v=$(sed 's/.* //' "$T/out")
for cmd in "$I" "$Q" "$M"; do
	"$cmd" --version | grep -qF " $v" && ok || bad "$cmd --version is not $v"
done

# --- the help states the real defaults
expect_exit 0 "$M" --help
has "gsc and sc together (gsc+sc)" "$T/out"
lacks "(default gsc)" "$T/out"
expect_exit 0 "$Q" --help
has "else gsc.db in the current folder" "$T/out"

# --- the default store: gsc.db here, else $GSC_DB; missing names both
expect_error 1 "\$GSC_DB is not set and there is no gsc.db" "$Q" "$T/set/hand-1.png"
has "gsc-index build FOLDER" "$T/err"
expect_error 1 "\$GSC_DB is not set and there is no gsc.db" "$I" list
expect_error 1 "\$GSC_DB is not set and there is no gsc.db" "$B/cli/gsc-serve" --port 0
GSC_DB="$T/env.db" expect_error 1 "env.db (from \$GSC_DB): no such store" "$Q" "$T/set/hand-1.png"
[ ! -e gsc.db ] && ok || bad "a failed query created gsc.db"
expect_exit 0 "$I" build set
[ -s gsc.db ] && ok || bad "gsc-index build without --db did not write ./gsc.db"
has "gsc.db: 30 new" "$T/err"
expect_exit 0 "$Q" --top 1 "$T/set/hand-1.png"
has "hand-1.png" "$T/out"
# $GSC_DB is used when set, and --db wins over it.
GSC_DB="$T/env.db" expect_exit 0 "$I" build --quiet set
[ -s env.db ] && ok || bad "\$GSC_DB was not used by build"
mv gsc.db moved.db
GSC_DB="$T/env.db" expect_exit 0 "$Q" --top 1 "$T/set/L-1.png"
has "L-1.png" "$T/out"
GSC_DB="$T/nothere.db" expect_exit 0 "$Q" --db "$T/env.db" --top 1 "$T/set/L-1.png"
mv moved.db gsc.db

# --- --quiet: nothing on standard error when all goes well
"$G" --dataset "$T/more" --count 1 >/dev/null 2>&1
expect_exit 0 "$I" add --quiet more
[ ! -s "$T/err" ] && ok || { bad "add --quiet printed on stderr"; cat "$T/err" >&2; }
expect_exit 0 "$I" remove --quiet L-1.png
[ ! -s "$T/err" ] && ok || bad "remove --quiet printed on stderr"
# Errors still speak.
expect_error 1 "no shape named 'nope'" "$I" remove --quiet nope

# --- standard input: an image and a text contour
"$Q" --top 1 "$T/set/star-2.png" >"$T/file.tsv" 2>/dev/null
expect_exit 0 "$Q" --top 1 - <"$T/set/star-2.png"
cmp -s "$T/out" "$T/file.tsv" && ok || bad "query from standard input differs from the file's"
"$G" hand --contour "$T/h.txt" -o "$T/h.png"
"$M" "$T/h.txt" gen:hand >"$T/c1" 2>/dev/null
expect_exit 0 "$M" - gen:hand <"$T/h.txt"
cmp -s "$T/out" "$T/c1" && ok || bad "a text contour from standard input costs differently"
printf 'not an image' >"$T/junk"
expect_error 1 "standard input:" "$M" - gen:hand <"$T/junk"
expect_error 1 "standard input: no data" "$M" - gen:hand </dev/null
expect_error 2 "only one of the shapes" "$M" - - <"$T/h.txt"
head -c 300 "$T/h.png" >"$T/trunc.png"
expect_error 1 "standard input: damaged PNG" "$M" - gen:hand <"$T/trunc.png"

# --- standard output: the pictures
expect_exit 0 "$M" --svg - gen:hand gen:hand,rot=40
has "<svg" "$T/out"
lacks "e+" "$T/err"

# --- several queries: one JSON line each, a failing one in its place
expect_exit 1 "$Q" --json --top 2 "$T/set/hand-1.png" "$T/nope.png" --name star-1.png
[ "$(wc -l <"$T/out")" -eq 3 ] && ok || bad "three queries did not give three JSON lines"
/usr/bin/python3 - "$T/out" <<'PY' && ok || bad "JSON Lines of a batch are wrong"
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
assert rows[0]["query"].endswith("hand-1.png") and rows[0]["results"][0]["name"] == "hand-1.png"
assert "error" in rows[1] and "nope.png" in rows[1]["error"]
assert rows[2]["query"] == "star-1.png" and rows[2]["results"][0]["name"] != "star-1.png"
assert all(len(r.get("results", [1, 2])) == 2 for r in rows)
PY
has "nope.png: cannot open" "$T/err"
# --list: the same answers as the shapes given one by one, each line led
# by its query.
printf '# a comment\n%s\n\n%s\n' "$T/set/hand-2.png" "$T/set/star-3.png" >"$T/list.txt"
expect_exit 0 "$Q" --top 2 --list "$T/list.txt"
[ "$(cut -f1 "$T/out" | sort -u | wc -l)" -eq 2 ] && ok || bad "--list did not answer two queries"
"$Q" --top 2 "$T/set/star-3.png" >"$T/one.tsv" 2>/dev/null
grep -F "$T/set/star-3.png	" "$T/out" | cut -f2- | cmp -s - "$T/one.tsv" && ok ||
	bad "a query of --list differs from the same query alone"
expect_exit 0 "$Q" --top 1 --list - <"$T/list.txt"
[ "$(wc -l <"$T/out")" -eq 2 ] && ok || bad "--list - did not read standard input"
expect_error 2 "standard input can be read once" "$Q" --list - - <"$T/list.txt"
expect_error 2 "--sheet draws one query" "$Q" --sheet "$T/s.png" "$T/set/hand-1.png" "$T/set/L-2.png"
expect_error 2 "no query" "$Q"

# --- the matrix for NumPy, rows in the order of list, names beside
expect_exit 0 "$I" matrix --quiet --npy "$T/m.npy" --out "$T/m.csv" --rerank none
[ ! -s "$T/err" ] && ok || bad "matrix --quiet printed on stderr"
"$I" list | cut -f1 >"$T/list.names"
cmp -s "$T/m.names.txt" "$T/list.names" && ok || bad "m.names.txt is not the order of list"
/usr/bin/python3 - "$T" <<'PY' && ok || bad "the .npy does not load as the CSV's matrix"
import csv, sys
import numpy as np
t = sys.argv[1]
D = np.load(t + "/m.npy")
rows = list(csv.reader(open(t + "/m.csv", newline="")))
names = open(t + "/m.names.txt").read().splitlines()
assert D.dtype == np.float64 and D.shape == (len(names), len(names)), D.shape
assert rows[0][1:] == names
C = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
assert np.allclose(C, D, rtol=1e-8, atol=1e-12)
assert np.allclose(np.diag(D), 0, atol=1e-5)
PY
# The header of an .npy, byte for byte (format 1.0, 64-byte aligned).
head -c 10 "$T/m.npy" | od -An -tx1 | tr -d ' \n' >"$T/magic"
[ "$(cat "$T/magic")" = "934e554d505901007600" ] && ok || bad "npy preamble is $(cat "$T/magic")"
expect_error 2 "--npy needs a file name" "$I" matrix --npy -
# The names file is an output too: checked before any work.
mkdir "$T/m2.names.txt"
expect_error 1 "m2.names.txt" "$I" matrix --npy "$T/m2.npy"
[ ! -e "$T/m2.npy" ] && ok || bad "matrix wrote m2.npy though its names file cannot be written"

# --- an emptied store (its graph of no rows) answers with no hits
"$I" remove --quiet $("$I" list | cut -f1) >/dev/null 2>&1
expect_exit 0 "$Q" --json gen:hand
has '"results": []' "$T/out"

finish
