#!/bin/sh
# test-adversarial.sh: the findings of the adversarial run of issue 7, each
# reproduced as it was reported and checked fixed: nothing lost (outputs
# over the store, name collisions, concurrent builds, refusals that changed
# the file, queries during a rebuild), nothing crashed (damaged rows,
# hostile options and coordinates), nothing hung (FIFOs, devices, link
# loops), memory bounded on hostile sizes, and no quietly wrong output
# (names in JSON and CSV, damaged stores, read-only stores, numbers,
# stores of other versions).  The library-level halves are in test-index.c,
# test-image.c, test-contour.c, test-desc.c and test-match.c.
# Usage: test-adversarial.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
M="$B/cli/gsc-match"
G="$B/cli/gsc-gen"
SQL="$B/tests/sqlrun"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-adv-XXXXXX")
trap 'chmod -R u+w "$T" 2>/dev/null; rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"

# unchanged FILE COPY WHAT: FILE has the bytes of COPY.
unchanged() { if cmp -s "$1" "$2"; then ok; else bad "$3: $1 was changed"; fi; }
# never_crashed WHAT: the last expect_* did not end by a signal.
never_crashed() { if [ "$got" -lt 128 ]; then ok; else bad "$1: exit $got (a signal)"; fi; }

"$G" --dataset "$T/set" --count 2 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
S="$T/s.db"
"$I" build --db "$S" --labels "$T/set/labels.tsv" "$T/set" 2>/dev/null
cp "$S" "$T/s.orig"

# --- 1. an output over the store, its sidecars or an input
for args in "matrix --db $S --out $S" "matrix --db $S --png $S" \
	"matrix --db $S --out $S-wal" "matrix --db $S --out $S-shm" \
	"matrix --db $S --png $S.flann" "matrix --db $S --out $S.flann.stamp"; do
	# shellcheck disable=SC2086
	expect_error 1 "not overwritten" "$I" $args
done
expect_error 1 "is the store" "$Q" --db "$S" --sheet "$S" gen:L
expect_error 1 "is an input" "$M" --png "$T/set/L-1.png" "$T/set/L-1.png" "$T/set/L-2.png"
expect_error 1 "is an input" "$M" --svg "$T/set/L-2.png" "$T/set/L-1.png" "$T/set/L-2.png"
expect_error 1 "SQLite database" "$M" --png "$S" gen:L gen:L
expect_error 1 "SQLite database" "$G" L -o "$S"
expect_error 1 "SQLite database" "$G" L --contour "$S"
expect_error 2 "named as two outputs" "$G" L -o "$T/x.png" --contour "$T/x.png"
expect_error 2 "named as two outputs" "$I" matrix --db "$S" --out "$T/m.csv" --png "$T/../$(basename "$T")/m.csv"
# Through a symbolic link to the store, its sidecars are those of the file
# the link names (SQLite's): still refused.
ln -s "$S" "$T/link.db"
expect_error 1 "not overwritten" "$Q" --db "$T/link.db" --sheet "$S-shm" gen:L
expect_error 1 "not overwritten" "$I" matrix --db "$T/link.db" --out "$S-wal"
# A picture on standard output takes the place of the results; two
# pictures cannot share it.
expect_error 2 "two outputs to standard output" "$M" --png - --svg - gen:L gen:L
expect_exit 0 "$M" --png - gen:L gen:L
if [ "$(head -c 4 "$T/out" | od -An -c | tr -d ' ')" = "211PNG" ]; then ok; else
	bad "gsc-match --png - does not write a PNG alone"; fi
expect_exit 0 "$Q" --db "$S" --sheet - gen:L
if [ "$(head -c 4 "$T/out" | od -An -c | tr -d ' ')" = "211PNG" ]; then ok; else
	bad "gsc-query --sheet - does not write a PNG alone"; fi
# A name as long as names go is still written (the temporary's is short).
long=$(printf 'o%.0s' $(seq 1 250))
expect_exit 0 "$G" L -o "$T/$long.png"
unchanged "$S" "$T/s.orig" "outputs over the store"
expect_exit 0 "$I" info --db "$S"
# The output folder is checked before the work, not after.
expect_error 1 "cannot create" "$I" matrix --db "$S" --out "$T/no/such/dir/m.csv"
# An output is replaced whole: the old bytes or the new, and a failed
# write leaves the old file.
printf 'old\n' >"$T/keep.png"
expect_exit 1 "$M" --png "$T/keep.png" gen:L "$T/missing.png"
if [ "$(cat "$T/keep.png")" = "old" ]; then ok; else bad "a failed command changed its output"; fi
expect_exit 0 "$M" --png "$T/keep.png" gen:L gen:L
if [ "$(head -c 4 "$T/keep.png" | od -An -c | tr -d ' ')" = "211PNG" ]; then ok; else bad "keep.png was not replaced"; fi
if ls -A "$T" | grep -q 'tmp'; then bad "a temporary was left: $(ls -A "$T")"; else ok; fi

# --- 2. two inputs of one name
mkdir -p "$T/dup/a" "$T/dup/b"
"$G" L -o "$T/dup/a/x.png" && "$G" star -o "$T/dup/b/x.png"
D="$T/dup.db"
expect_error 1 "both named 'x.png'" "$I" build --db "$D" "$T/dup/a/x.png" "$T/dup/b/x.png"
has "$T/dup/a/x.png and $T/dup/b/x.png" "$T/err"
expect_error 1 "both named 'x.png'" "$I" build --db "$D" "$T/dup/a" "$T/dup/b"
if [ -e "$D" ]; then bad "a refused build created $D"; else ok; fi
# The same file twice is one shape.
expect_exit 0 "$I" build --db "$D" "$T/dup/a/x.png" "$T/dup/a/../a/x.png"
has "1 new, 0 changed, 0 unchanged" "$T/err"

# --- 3. concurrent first builds, and counts that are the rows written
"$G" --dataset "$T/c1" --count 8 >/dev/null 2>&1
mkdir "$T/c2"
for f in "$T"/c1/*.png; do cp "$f" "$T/c2/b-$(basename "$f")"; done
tries=0
for t in 1 2 3 4 5; do
	rm -f "$T"/cc.db*
	"$I" build --db "$T/cc.db" "$T/c1" 2>"$T/e1" & p1=$!
	"$I" build --db "$T/cc.db" "$T/c2" 2>"$T/e2" & p2=$!
	wait $p1; r1=$?
	wait $p2; r2=$?
	"$I" info --db "$T/cc.db" >"$T/info" 2>&1
	n=$(sed -n 's/^shapes *\([0-9]*\).*/\1/p' "$T/info")
	if [ "$r1" -eq 0 ] && [ "$r2" -eq 0 ] && [ "${n:-0}" -eq 160 ]; then tries=$((tries + 1)); else
		bad "concurrent first builds, try $t: exits $r1 $r2, $n shapes"; cat "$T/e1" "$T/e2" >&2; fi
done
[ "$tries" -eq 5 ] && ok
echo "concurrent first builds: $tries of 5 stored both inputs"
rm -f "$T"/cs.db*
"$I" build --db "$T/cs.db" "$T/c1" 2>"$T/e1" & p1=$!
"$I" build --db "$T/cs.db" "$T/c1" 2>"$T/e2" & p2=$!
wait $p1
wait $p2
n1=$(sed -n 's/.*: \([0-9]*\) new.*/\1/p' "$T/e1")
n2=$(sed -n 's/.*: \([0-9]*\) new.*/\1/p' "$T/e2")
if [ $((n1 + n2)) -eq 80 ]; then ok; else bad "two builds of the same 80 files report $n1 + $n2 new"; fi

# --- 4. refusals leave every byte as it was
"$SQL" --live-wal "$T/f.db" "PRAGMA journal_mode = WAL; PRAGMA wal_autocheckpoint = 0;
	CREATE TABLE photo(file TEXT); INSERT INTO photo VALUES ('a.jpg');" >/dev/null
for s in "" -wal -shm; do cp "$T/f.db$s" "$T/f.orig$s"; done
expect_error 1 "not a gsc store" "$I" build --db "$T/f.db" "$T/set"
expect_error 1 "not a gsc store" "$Q" --db "$T/f.db" gen:L
for s in "" -wal -shm; do unchanged "$T/f.db$s" "$T/f.orig$s" "a foreign database with a live WAL"; done
cp "$S" "$T/g.db"
"$SQL" "$T/g.db" "DELETE FROM meta WHERE key = 'generation';"
cp "$T/g.db" "$T/g.orig"
expect_error 1 "generation" "$I" remove --db "$T/g.db" L-1.png
unchanged "$T/g.db" "$T/g.orig" "remove on a store without a generation"
cp "$S" "$T/i.db"
"$SQL" "$T/i.db" "PRAGMA writable_schema = ON; UPDATE sqlite_schema SET rootpage =
	(SELECT rootpage FROM sqlite_schema WHERE name = 'meta') WHERE name = 'sqlite_autoindex_shape_1';"
cp "$T/i.db" "$T/i.orig"
"$G" star --rotate 7 -o "$T/new.png"
expect_error 1 "integrity" "$I" add --db "$T/i.db" "$T/new.png"
unchanged "$T/i.db" "$T/i.orig" "add to a store that fails its integrity check"
cp "$S" "$T/p.db"
"$SQL" "$T/p.db" "UPDATE shape SET pooled = substr(pooled, 1, 8) || x'0000C07F' ||
	substr(pooled, 13) WHERE name = 'L-2.png';"
cp "$T/p.db" "$T/p.orig"
for cmd in build add; do
	expect_error 1 "L-2.png': damaged pooled descriptor" "$I" $cmd --db "$T/p.db" "$T/new.png"
	unchanged "$T/p.db" "$T/p.orig" "$cmd onto a damaged pooled vector"
done
# rebuild is the remedy it names.
expect_exit 0 "$I" rebuild --db "$T/p.db"
expect_exit 0 "$Q" --db "$T/p.db" --top 1 gen:L

# A generation at its limit, a trigger: refused, unchanged.
cp "$S" "$T/gen.db"
"$SQL" "$T/gen.db" "UPDATE meta SET value = '9223372036854775807' WHERE key = 'generation';"
cp "$T/gen.db" "$T/gen.orig"
expect_error 1 "generation" "$I" add --db "$T/gen.db" "$T/new.png"
unchanged "$T/gen.db" "$T/gen.orig" "add to a store at the generation's end"
cp "$S" "$T/trig.db"
"$SQL" "$T/trig.db" "CREATE TRIGGER t AFTER INSERT ON shape BEGIN DELETE FROM shape WHERE name = 'L-1.png'; END;"
cp "$T/trig.db" "$T/trig.orig"
expect_error 1 "schema objects gsc did not make" "$I" add --db "$T/trig.db" "$T/new.png"
unchanged "$T/trig.db" "$T/trig.orig" "add to a store with a trigger"
# A store created through a symbolic link is created where it points; a
# link to nowhere is named as such.
: >"$T/target.db"
ln -s "$T/target.db" "$T/tl.db"
expect_exit 0 "$I" build --db "$T/tl.db" "$T/dup/a"
if [ -L "$T/tl.db" ] && [ -s "$T/target.db" ]; then ok; else bad "a build through a link replaced the link"; fi
ln -s "$T/nowhere.db" "$T/dangling.db"
expect_error 1 "a symbolic link to a missing file" "$I" build --db "$T/dangling.db" "$T/dup/a"

# --- 5. queries during rebuilds
cp "$S" "$T/r.db"
(for k in 1 2 3 4 5 6 7 8 9 10; do
	"$I" rebuild --db "$T/r.db" --nbins 6 2>>"$T/rerr"
	"$I" rebuild --db "$T/r.db" 2>>"$T/rerr"
done) & rp=$!
n=0
qf=0
while kill -0 "$rp" 2>/dev/null || [ "$n" -lt 4 ]; do
	"$Q" --db "$T/r.db" --top 3 gen:L >/dev/null 2>>"$T/qerr" || qf=$((qf + 1))
	"$Q" --db "$T/r.db" --top 2 --name L-1.png >/dev/null 2>>"$T/qerr" || qf=$((qf + 1))
	n=$((n + 2))
done
wait "$rp"
if [ "$qf" -eq 0 ]; then ok; else bad "$qf of $n queries during rebuilds failed: $(sort "$T/qerr" | uniq -c | head -3)"; fi
echo "queries during rebuilds: $qf of $n failed"

# --- 6. a non-finite float in a stored descriptor
cp "$S" "$T/n.db"
"$SQL" "$T/n.db" "UPDATE shape SET desc = substr(desc, 1, 1224) || x'0000807F' ||
	substr(desc, 1229) WHERE name = 'L-2.png';"
expect_error 1 "L-2.png': descriptor BLOB" "$Q" --db "$T/n.db" --exact gen:L
has "rebuild" "$T/err"
expect_error 1 "L-2.png'" "$Q" --db "$T/n.db" --name L-2.png
expect_error 1 "L-2.png'" "$I" matrix --db "$T/n.db" --out "$T/n.csv"
never_crashed "matrix of a damaged store"
expect_error 1 "L-2.png'" "$I" eval --db "$T/n.db"
never_crashed "eval of a damaged store"
expect_exit 0 "$I" rebuild --db "$T/n.db"
expect_exit 0 "$Q" --db "$T/n.db" --exact --top 1 gen:L
# A huge finite value (its square overflows): the same, by name.
"$SQL" "$T/n.db" "UPDATE shape SET desc = substr(desc, 1, 1224) || x'FFFF7F7F' ||
	substr(desc, 1229) WHERE name = 'L-2.png';"
expect_error 1 "L-2.png': descriptor BLOB: a value out of range" "$Q" --db "$T/n.db" --name star-1.png
expect_error 1 "L-2.png'" "$I" matrix --db "$T/n.db" --out "$T/n.csv"

# --- 7. options out of range, on every command, with the range
for o in "--occlusion 1e308" "--sc-weight 1e38" "--symmetric --sc-weight 1e38" \
	"--c1 -1" "--penalty 1e9" "--unit 1e308" "--points 100000000" "--tau -2"; do
	# shellcheck disable=SC2086
	expect_error 2 "expected" "$M" $o gen:L gen:L
	# shellcheck disable=SC2086
	expect_error 2 "expected" "$I" eval --db "$S" $o
	case "$o" in --unit* | --points* | --tau*) continue ;; esac
	# shellcheck disable=SC2086
	expect_error 2 "expected a number in [0," "$Q" --db "$S" $o gen:L
	# shellcheck disable=SC2086
	expect_error 2 "expected a number in [0," "$I" matrix --db "$S" --out "$T/o.csv" $o
done

# --- 8. coordinates an adversary writes
awk 'BEGIN { print "50 1e22"; for (i = 0; i < 63; i++) printf "%.4f %.4f\n", 50 + 20 * cos(6.2831853 * i / 63), 50 + 20 * sin(6.2831853 * i / 63) }' >"$T/spike.txt"
for v in 1e22 1e200 1e308 nan inf; do
	sed "1s/.*/50 $v/" "$T/spike.txt" >"$T/sp.txt"
	expect_error 1 "sp.txt:1: coordinate out of range" "$M" "$T/sp.txt" "$T/sp.txt"
	expect_error 1 "out of range" "$M" --matching anchor "$T/sp.txt" "$T/sp.txt"
done
sed "1s/.*/50 999999/" "$T/spike.txt" >"$T/sp.txt"
for m in dp anchor best hungarian; do
	expect_exit 0 "$M" --matching $m "$T/sp.txt" gen:circle
	if grep -Eq '^[0-9][0-9.e+]*$' "$T/out"; then ok; else bad "$m cost of a far spike: $(cat "$T/out")"; fi
done

# --- 9. nothing hangs: FIFOs, devices, link loops
mkdir -p "$T/h/set"
cp "$T/set/L-1.png" "$T/h/set/"
mkfifo "$T/h/fifo.png" "$T/h/set/pipe.png" "$T/h/lab.tsv" "$T/h/out.txt"
ln -s /dev/zero "$T/h/zero.png"
ln -s /dev/zero "$T/h/set/zero.png"
ln -s .. "$T/h/set/up"
ln -s loop "$T/h/set/loop"
within() { timeout 20 "$@"; }
expect_error 1 "is a FIFO, not a regular file" within "$M" "$T/h/fifo.png" gen:L
expect_error 1 "is a character device, not a regular file" within "$M" /dev/zero gen:L
expect_error 1 "is a character device" within "$M" "$T/h/zero.png" gen:L
expect_error 1 "is a FIFO" within "$I" build --db "$T/h.db" --labels "$T/h/lab.tsv" "$T/h/set"
expect_error 1 "is a FIFO; an output must be a regular file" within "$G" L --contour "$T/h/out.txt"
expect_error 1 "is a character device, not a gsc store" within "$Q" --db /dev/zero gen:L
expect_exit 3 within "$I" build --db "$T/h.db" "$T/h/fifo.png" "$T/h/set"
for why in "fifo.png: is a FIFO (skipped)" "set/pipe.png: is a FIFO (skipped)" \
	"set/zero.png: is a character device (skipped)" "set/loop: a symbolic link loop (skipped)" \
	"a symbolic link back to a folder above it (skipped)"; do
	has "$why" "$T/err"
done
has "1 new, 0 changed, 0 unchanged" "$T/err"

# --- 10. memory on hostile sizes: bounded by ulimit -v (virtual memory),
# which the old code (11 bytes a pixel: 0.66 GB here) exceeded.
row() { head -c "$1" /dev/zero | tr '\0' "$2"; }
{ printf 'P4\n8192 8192\n'; row 1024 '\0'; } >"$T/sq.pbm"
{ printf '\177'; row 1022 '\377'; printf '\376'; } >"$T/r1"
for k in 1 2 3 4 5 6 7 8 9 10 11 12 13; do cat "$T/r1" "$T/r1" >"$T/r2" && mv "$T/r2" "$T/r1"; done
head -c $((8190 * 1024)) "$T/r1" >>"$T/sq.pbm"
row 1024 '\0' >>"$T/sq.pbm"
{ row 1024 '\125'; row 1024 '\252'; } >"$T/r1"
for k in 1 2 3 4 5 6 7 8 9 10 11 12; do cat "$T/r1" "$T/r1" >"$T/r2" && mv "$T/r2" "$T/r1"; done
{ printf 'P4\n8192 8192\n'; cat "$T/r1"; } >"$T/cb.pbm"
rm -f "$T/r1"
for f in sq cb; do
	(ulimit -v 300000; "$M" "$T/$f.pbm" gen:L) >"$T/out" 2>"$T/err"
	st=$?
	if [ "$st" -eq 0 ]; then ok; else bad "8192x8192 $f.pbm under 300 MB of address space: exit $st: $(cat "$T/err")"; fi
done
rm -f "$T/sq.pbm" "$T/cb.pbm"
printf 'P5\n16384 16384\n255\n' >"$T/huge.pgm"
expect_error 1 "over the limit of 67108864; --max-pixels raises it" "$M" "$T/huge.pgm" gen:L
expect_error 2 "--max-pixels" "$M" --max-pixels 0 gen:L gen:L
printf 'GIF89a\000\100\000\063\000\000\000\054\000\000\000\000\001\000\001\000\200\000\000\377\377\377\002\002\104\001\000\073' >"$T/screen.gif"
expect_error 1 "16384x13056" "$M" "$T/screen.gif" gen:L
expect_error 1 "over the limit" "$M" gen:circle,size=32767x32767 gen:L
expect_error 2 "8..1000000" "$G" L --points 100000000 -o "$T/x.png"
expect_error 2 "16..4096" "$M" --points 100000000 gen:L gen:L
# Text contours: line and point limits.
{ printf '0 0\n'; row 600 ' '; printf '1 1\n2 0\n'; } >"$T/long.txt"
expect_error 1 "long.txt:2: line longer than 511 bytes" "$M" "$T/long.txt" gen:L

# --- 11. names that are not UTF-8, or hold CSV's separators
mkdir "$T/nm"
for n in "$(printf 'a\377b.png')" 'c,d.png' "$(printf 'e\nf.png')" 'g"h.png' 'k.png'; do
	cp "$T/set/L-1.png" "$T/nm/$n"
done
"$I" build --db "$T/nm.db" "$T/nm" 2>/dev/null
expect_exit 0 "$I" list --json --db "$T/nm.db"
if iconv -f UTF-8 -t UTF-8 "$T/out" >/dev/null 2>&1; then ok; else bad "list --json is not UTF-8"; fi
has '"a\udcffb.png"' "$T/out"
has '"e\nf.png"' "$T/out"
has '"g\"h.png"' "$T/out"
expect_exit 0 "$Q" --json --db "$T/nm.db" --top 5 gen:L
if iconv -f UTF-8 -t UTF-8 "$T/out" >/dev/null 2>&1; then ok; else bad "query --json is not UTF-8"; fi
expect_exit 0 "$M" --json "$T/nm/$(printf 'a\377b.png')" gen:L
if iconv -f UTF-8 -t UTF-8 "$T/out" >/dev/null 2>&1; then ok; else bad "match --json is not UTF-8"; fi
expect_exit 0 "$I" list --db "$T/nm.db"
n=$(wc -l <"$T/out")
if [ "$n" -eq 5 ]; then ok; else bad "list of 5 names printed $n lines"; fi
expect_exit 0 "$I" matrix --db "$T/nm.db" --out "$T/nm.csv"
printf 'name,%s,"c,d.png","e\nf.png","g""h.png",k.png\r\n' "$(printf 'a\377b.png')" >"$T/want"
head -c "$(wc -c <"$T/want")" "$T/nm.csv" >"$T/got"
if cmp -s "$T/got" "$T/want"; then ok; else bad "matrix CSV header: $(od -c "$T/got" | head -3)"; fi
records=$(tr -cd '\r' <"$T/nm.csv" | wc -c)
if [ "$records" -eq 6 ]; then ok; else bad "matrix CSV has $records records, expected 6"; fi

# --- 13. a read-only store in a read-only folder
mkdir "$T/ro"
"$I" build --db "$T/ro/s.db" "$T/set" 2>/dev/null
chmod 444 "$T/ro/s.db"
chmod 555 "$T/ro"
chmod 755 "$T"
as_user=""
if [ "$(id -u)" -eq 0 ]; then
	if command -v setpriv >/dev/null; then as_user="setpriv --reuid=65534 --regid=65534 --clear-groups"; fi
fi
if [ "$(id -u)" -ne 0 ] || [ -n "$as_user" ]; then
	for args in "info --db $T/ro/s.db" "list --db $T/ro/s.db"; do
		# shellcheck disable=SC2086
		expect_exit 0 $as_user "$I" $args
	done
	# shellcheck disable=SC2086
	expect_exit 0 $as_user "$Q" --db "$T/ro/s.db" --top 2 gen:L
	# shellcheck disable=SC2086
	expect_error 1 "read-only" $as_user "$I" add --db "$T/ro/s.db" "$T/new.png"
else
	echo "read-only store: skipped (root without setpriv)"
fi
chmod 755 "$T/ro"
chmod 700 "$T"

# --- 14. numbers parsed as numbers, with their range
expect_error 2 "1..1000000" "$I" eval --db "$S" --candidates 18446744073709551615
expect_error 2 "1..1000000" "$Q" --db "$S" --candidates 0 gen:L
expect_error 2 "1..256" "$I" eval --db "$S" --jobs 0
expect_error 2 "1..100000" "$Q" --db "$S" --top 18446744073709551616 gen:L
expect_error 1 "seed '-1' is not an integer" "$M" gen:circle,seed=-1 gen:L
expect_error 1 "seed '1e300' is not an integer" "$M" gen:circle,seed=1e300 gen:L
expect_error 1 "scale = 1e-308 out of range [0.01, 100]" "$M" gen:circle,scale=1e-308 gen:L
expect_error 2 "expected an integer in 0..18446744073709551615" "$G" L --seed -1 -o "$T/x.png"

# --- 15. stores of older and newer versions
cp "$S" "$T/old.db"
"$SQL" "$T/old.db" "UPDATE meta SET value = replace(value, ' form=two-sided', '') WHERE key = 'params';"
expect_exit 0 "$I" info --db "$T/old.db"
has "form=two-sided" "$T/out"
expect_exit 0 "$Q" --db "$T/old.db" --top 1 gen:L
cp "$S" "$T/new.db"
"$SQL" "$T/new.db" "UPDATE meta SET value = value || ' quant=8' WHERE key = 'params';"
expect_error 1 "written by a newer gsc" "$Q" --db "$T/new.db" gen:L
"$SQL" "$T/new.db" "PRAGMA user_version = 3;"
expect_error 1 "newer than this gsc" "$I" info --db "$T/new.db"

finish
