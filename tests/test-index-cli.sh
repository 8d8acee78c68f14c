#!/bin/sh
# test-index-cli.sh: gsc-index and gsc-query end to end: build, resume,
# changes, list/info/remove, queries, matrix and eval outputs, and the bad
# inputs (foreign, damaged, newer stores left byte-for-byte untouched;
# unreadable images skipped; a killed build resumed).
# Usage: test-index-cli.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
G="$B/cli/gsc-gen"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-icli-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"

"$G" --dataset "$T/set" --count 4 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
DB="$T/s.db"

# --- build, resume, changes
expect_exit 0 "$I" --help
has "rebuild" "$T/out"
expect_exit 0 "$I" build --db "$DB" --labels "$T/set/labels.tsv" "$T/set"
has "40 new, 0 changed, 0 unchanged, 0 skipped" "$T/err"
has "neighbour graph of 40 shapes: 40 rows computed" "$T/err"
expect_exit 0 "$I" build --db "$DB" --labels "$T/set/labels.tsv" "$T/set"
has "0 new, 0 changed, 40 unchanged" "$T/err"
cp "$T/set/star-1.png" "$T/keep.png"
"$G" star --rotate 77 -o "$T/set/star-1.png"
expect_exit 0 "$I" add --db "$DB" "$T/set"
has "0 new, 1 changed, 39 unchanged" "$T/err"
# An unreadable image in a folder is reported, skipped and counted (exit 3).
printf 'not an image' >"$T/set/junk.png"
expect_exit 3 "$I" add --db "$DB" "$T/set"
has "junk.png" "$T/err"
has "1 skipped" "$T/err"
rm "$T/set/junk.png"
expect_exit 0 "$I" info --db "$DB"
has "shapes      40 (40 labelled, 10 classes)" "$T/out"
has "kind=gsc+sc points=100" "$T/out"
expect_exit 0 "$I" list --db "$DB"
n=$(wc -l <"$T/out")
if [ "$n" -eq 40 ]; then ok; else bad "list has $n lines, expected 40"; fi
has "$(printf 'L-1.png\tL\t')" "$T/out"
expect_exit 0 "$I" list --json --db "$DB"
has '{"name": "L-1.png", "label": "L", "path": ' "$T/out"

# --- parameters: a store refuses other descriptor options; rebuild changes them
expect_exit 1 "$I" add --db "$DB" --points 64 "$T/set"
has "points: 100 vs 64" "$T/err"
cp "$DB" "$T/r.db"
expect_exit 0 "$I" rebuild --db "$T/r.db" --nbins 6
expect_exit 0 "$I" info --db "$T/r.db"
has "nbins=6" "$T/out"
has "134 floats" "$T/out"
has " scdist=both" "$T/out"
has " scnodes=64" "$T/out"
has " thickness=1" "$T/out"
# A store of the Euclidean shape context only, without the thickness
# channels (the first version's parameters, whose text has no scdist and
# no thickness): opened, added to and queried with its own parameters
# whatever today's defaults are.
cp "$DB" "$T/e.db"
expect_exit 0 "$I" rebuild --db "$T/e.db" --sc-distance euclid --thickness off
expect_exit 0 "$I" info --db "$T/e.db"
has "76 floats" "$T/out"
lacks "scdist" "$T/out"
lacks "scnodes" "$T/out"
lacks "thickness" "$T/out"
expect_exit 0 "$I" add --db "$T/e.db" "$T/set"
expect_exit 0 "$Q" --db "$T/e.db" --top 3 gen:hand-bent,rot=33
n=$(wc -l <"$T/out")
if [ "$n" -eq 3 ]; then ok; else bad "query of the euclid store printed $n lines"; fi
# A store of the first pooling (the quantiles: the text has no pooling):
# added to and queried with its own pooled vectors; a writer asking for
# today's is sent to rebuild, which moves the store to it.
cp "$DB" "$T/p.db"
expect_exit 0 "$I" rebuild --db "$T/p.db" --pooling quantiles
expect_exit 0 "$I" info --db "$T/p.db"
has "pooled 200 floats" "$T/out"
lacks "pooling" "$T/out"
expect_exit 0 "$I" add --db "$T/p.db" "$T/set"
expect_exit 0 "$Q" --db "$T/p.db" --top 1 --name L-1.png --candidates 5 --rerank none
if head -n 1 "$T/out" | grep -q "$(printf '^1\tL-')"; then ok; else bad "the quantiles store's nearest to L-1 is not an L: $(head -n 1 "$T/out")"; fi
expect_exit 1 "$I" add --db "$T/p.db" --pooling spectral "$T/set"
has "pooling: quantiles vs spectral" "$T/err"
has "use gsc-index rebuild" "$T/err"
expect_exit 0 "$I" rebuild --db "$T/p.db"
expect_exit 0 "$I" info --db "$T/p.db"
has "pooled 248 floats" "$T/out"
has " pooling=spectral" "$T/out"

# --- queries
expect_exit 0 "$Q" --db "$DB" --top 3 gen:hand-bent,rot=33
n=$(wc -l <"$T/out")
if [ "$n" -eq 3 ]; then ok; else bad "query printed $n lines, expected 3"; fi
if head -n 1 "$T/out" | grep -q "$(printf '^1\thand-')"; then ok; else bad "rank 1 is not a hand: $(head -n 1 "$T/out")"; fi
expect_exit 0 "$Q" --db "$DB" --json gen:L
has '{"query": "gen:L", "rerank": "diffusion", "results": [{"rank": 1, "name": "L-' "$T/out"
has '"label": "L", "cost": ' "$T/out"
has '"score": ' "$T/out"
expect_exit 0 "$Q" --db "$DB" --json --rerank none gen:L
has '{"query": "gen:L", "rerank": "none", "results": [{"rank": 1, "name": "L-' "$T/out"
"$Q" --db "$DB" --top 5 gen:fish,rot=10 >"$T/pf" 2>&1
"$Q" --db "$DB" --top 5 --exact gen:fish,rot=10 >"$T/ex" 2>&1
if cmp -s "$T/pf" "$T/ex"; then ok; else bad "prefiltered and exact top 5 differ"; fi
expect_exit 0 "$Q" --db "$DB" --name cross-2.png --sheet "$T/sheet.png"
if grep -q "cross-2.png" "$T/out"; then bad "--name lists the query itself"; else ok; fi
if [ "$(head -c 8 "$T/sheet.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; then ok; else bad "sheet is not a PNG"; fi
# A caption too long for its cell is wrapped, never cut: the band grows
# (the PNG's height, bytes 20..23 of its header, grows; its width does not).
png_wh() { od -An -tu1 -j16 -N8 "$1" | awk '{ print $1*16777216+$2*65536+$3*256+$4, $5*16777216+$6*65536+$7*256+$8 }'; }
expect_exit 0 "$Q" --db "$DB" --top 3 --sheet "$T/s1.png" gen:hand
expect_exit 0 "$Q" --db "$DB" --top 3 --sheet "$T/s2.png" gen:hand,rot=0,scale=1,noise=0,seed=1,size=512x512
set -- $(png_wh "$T/s1.png") $(png_wh "$T/s2.png")
if [ "$1" -eq "$3" ] && [ "$4" -gt "$2" ]; then ok; else bad "sheets $1x$2 and $3x$4: the long caption did not wrap"; fi
expect_exit 1 "$Q" --db "$DB" --name nosuch.png
has "no shape named 'nosuch.png'" "$T/err"
expect_exit 2 "$Q" --db "$DB" --points 50 gen:L
expect_exit 2 "$Q" --db "$DB"

# --- the neighbour graph: made by build, kept by add and remove, used by
# queries (a score column), dropped by writes until updated
expect_exit 0 "$I" graph --db "$DB"
has "neighbour graph of 40 shapes: 0 rows computed" "$T/err"
expect_exit 0 "$I" graph --db "$DB" --full
has "40 rows computed" "$T/err"
expect_exit 0 "$Q" --db "$DB" --top 3 gen:hand
if awk -F'\t' 'NF != 5 { exit 1 }' "$T/out"; then ok; else bad "re-ranked results lack the score column: $(cat "$T/out")"; fi
expect_exit 0 "$Q" --db "$DB" --top 3 --rerank none gen:hand
if awk -F'\t' 'NF != 4 { exit 1 }' "$T/out"; then ok; else bad "plain results: $(cat "$T/out")"; fi
cp "$DB" "$T/ng.db"
"$G" star --rotate 5 -o "$T/star5.png"
expect_exit 0 "$I" add --no-graph --db "$T/ng.db" "$T/star5.png"
expect_error 1 "gsc-index graph computes it" "$Q" --db "$T/ng.db" --rerank diffusion gen:L
expect_exit 0 "$Q" --db "$T/ng.db" --top 2 gen:L
if awk -F'\t' 'NF != 4 { exit 1 }' "$T/out"; then ok; else bad "a stale graph re-ranked: $(cat "$T/out")"; fi
# ... and the plain order of a stale graph is said, once, unless --quiet
has "not re-ranked until gsc-index graph brings it up to date" "$T/err"
if [ "$(wc -l <"$T/err")" -eq 1 ]; then ok; else bad "stale-graph note: $(cat "$T/err")"; fi
expect_exit 0 "$Q" --db "$T/ng.db" --top 2 --quiet gen:L
if [ -s "$T/err" ]; then bad "--quiet printed: $(cat "$T/err")"; else ok; fi
expect_exit 0 "$Q" --db "$T/ng.db" --top 2 --rerank none gen:L
lacks "not re-ranked" "$T/err"
expect_exit 0 "$Q" --db "$DB" --top 2 gen:L
lacks "not re-ranked" "$T/err"
expect_exit 0 "$I" add --db "$T/ng.db" "$T/star5.png" "$T/set"
has "neighbour graph of 41 shapes: 1 rows computed" "$T/err"

# --- matrix and eval
expect_exit 0 "$I" matrix --db "$DB" --out "$T/m.csv" --png "$T/m.png"
head -n 1 "$T/m.csv" | grep -q '^name,L-1.png,L-2.png,' && ok || bad "matrix header: $(head -c 80 "$T/m.csv")"
rows=$(wc -l <"$T/m.csv")
cols=$(head -n 2 "$T/m.csv" | tail -n 1 | awk -F, '{ print NF }')
if [ "$rows" -eq 41 ] && [ "$cols" -eq 41 ]; then ok; else bad "matrix is $rows x $cols lines x fields"; fi
if sed -n 2p "$T/m.csv" | grep -q '^L-1.png,0,'; then ok; else bad "diagonal not 0: $(sed -n 2p "$T/m.csv" | cut -c1-40)"; fi
expect_exit 0 "$I" eval --db "$DB"
has "exact" "$T/out"
has "K=" "$T/out"
has "  +diffusion" "$T/out"
has "  +query" "$T/out"
has "prefilter loss" "$T/out"
expect_exit 0 "$I" eval --db "$DB" --rerank none
if grep -q diffusion "$T/out"; then bad "eval --rerank none re-ranked"; else ok; fi
expect_exit 0 "$I" matrix --db "$DB" --rerank none --out "$T/plain.csv"
if cmp -s "$T/plain.csv" "$T/m.csv"; then bad "the default matrix is not re-ranked"; else ok; fi
expect_error 2 "--rerank-k '1'" "$I" eval --db "$DB" --rerank-k 1

# --- remove
expect_exit 0 "$I" remove --db "$DB" L-1.png
expect_exit 1 "$I" remove --db "$DB" L-1.png
has "no shape named 'L-1.png'" "$T/err"

# --- bad stores are refused and left untouched
printf 'hello, not a database at all\n' >"$T/text.db"
head -c 8192 /dev/urandom >"$T/rand.db"
"$B/tests/sqlrun" "$T/foreign.db" "CREATE TABLE t(x); INSERT INTO t VALUES (1);" && ok || bad "sqlrun foreign"
cp "$DB" "$T/newer.db"
"$B/tests/sqlrun" "$T/newer.db" "PRAGMA journal_mode = DELETE; PRAGMA user_version = 99;" && ok || bad "sqlrun newer"
head -c 2000 "$DB" >"$T/trunc.db"
for f in text rand foreign newer trunc; do
	cp "$T/$f.db" "$T/$f.orig"
	expect_exit 1 "$I" build --db "$T/$f.db" "$T/set"
	if [ "$(wc -l <"$T/err")" -eq 1 ] && grep -qF "$T/$f.db" "$T/err"; then ok; else bad "$f.db: $(cat "$T/err")"; fi
	expect_exit 1 "$Q" --db "$T/$f.db" gen:L
	if cmp -s "$T/$f.db" "$T/$f.orig"; then ok; else bad "$f.db was modified"; fi
	if [ -e "$T/$f.db-wal" ] || [ -e "$T/$f.db.flann" ]; then bad "$f.db got sidecar files"; else ok; fi
done
expect_exit 1 "$I" info --db "$T/newer.db"
has "newer than this gsc" "$T/err"
expect_exit 1 "$I" info --db "$T/missing.db"
has "no such store" "$T/err"

# --- a killed build resumes.  The kill lands wherever the build is; with
# 1000 shapes on one thread it is usually part-way.
"$G" --dataset "$T/big" --count 100 >/dev/null 2>&1
"$I" build --no-graph --jobs 1 --db "$T/k.db" "$T/big" >/dev/null 2>&1 &
pid=$!
sleep 0.3
kill -KILL "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
expect_exit 0 "$I" info --db "$T/k.db"
stored=$(sed -n 's/^shapes *\([0-9]*\).*/\1/p' "$T/out")
expect_exit 0 "$I" build --no-graph --db "$T/k.db" "$T/big"
has "$((1000 - ${stored:-0})) new, 0 changed, ${stored:-0} unchanged" "$T/err"
expect_exit 0 "$I" info --db "$T/k.db"
has "shapes      1000 " "$T/out"
echo "killed build had stored ${stored:-?} of 1000; the rerun added the rest"
# SIGINT stops after the chunk in flight, says so, and exits 130.
"$I" build --no-graph --jobs 1 --db "$T/i.db" "$T/big" >/dev/null 2>"$T/ierr" &
pid=$!
sleep 0.3
kill -INT "$pid" 2>/dev/null
wait "$pid"
st=$?
if [ "$st" -eq 130 ] && grep -q "interrupted" "$T/ierr"; then ok;
elif [ "$st" -eq 0 ]; then ok; echo "(the interrupted build had finished)";
else bad "interrupted build exited $st: $(cat "$T/ierr")"; fi
expect_exit 0 "$I" build --no-graph --db "$T/i.db" "$T/big"
expect_exit 0 "$I" info --db "$T/i.db"
has "shapes      1000 " "$T/out"
# A query runs while a build is writing (WAL, busy timeout).
"$I" build --no-graph --jobs 1 --db "$T/c.db" "$T/big" >/dev/null 2>&1 &
pid=$!
# Wait for the store to exist (a slow machine may take a while to start).
for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
	[ -s "$T/c.db" ] && break
	sleep 0.1
done
sleep 0.2
expect_exit 0 "$Q" --db "$T/c.db" --top 3 gen:L
wait "$pid"
expect_exit 0 "$Q" --db "$T/c.db" --top 3 gen:L


# --- an incremental graph update offers every new shape to a kept list:
# two copies of a stored shape, added at once, both join its row (the
# second was skipped once the first had changed the row).
mkdir "$T/g" "$T/g2"
"$G" --dataset "$T/g/set" --count 3 >/dev/null 2>&1
expect_exit 0 "$I" build --quiet --db "$T/g.db" "$T/g/set"
cp "$T/g/set/star-1.png" "$T/g2/dup1.png"
cp "$T/g/set/star-1.png" "$T/g2/dup2.png"
expect_exit 0 "$I" add --db "$T/g.db" "$T/g2"
has "2 new" "$T/err"
"$B/tests/sqlrun" "$T/g.db" "SELECT hex(nbrs) FROM graph WHERE id = (SELECT id FROM shape WHERE name = 'star-1.png');" >"$T/row"
"$B/tests/sqlrun" "$T/g.db" "SELECT id FROM shape WHERE name IN ('dup1.png', 'dup2.png') ORDER BY id;" >"$T/dups"
/usr/bin/python3 - "$T/row" "$T/dups" <<'PY' && ok || bad "star-1.png's kept row lacks one of the two copies added at once"
import struct, sys
b = bytes.fromhex(open(sys.argv[1]).read().strip())
ids = [struct.unpack_from("<q", b, 16 * r)[0] for r in range(len(b) // 16)]
dups = [int(x) for x in open(sys.argv[2]).read().split()]
assert len(dups) == 2 and all(d in ids for d in dups), (ids, dups)
PY

finish
