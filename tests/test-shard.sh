#!/bin/sh
# test-shard.sh: sharded stores (issue 11): gsc-index shard splits a store
# by shape name (gsc_index_shard_of) into N stores whose union is the
# store, with the descriptors copied bit for bit, the same query costs, a
# prefilter each and the neighbour graph across them (a query over the
# shards re-ranks as the store's does); build --shard I/N builds the same
# shard from the folder; the refusals leave every file as it was.
# Usage: test-shard.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
G="$B/cli/gsc-gen"
SQL="$B/tests/sqlrun"
SOF="$B/tests/shard-of"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-shard-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"

"$G" --dataset "$T/set" --count 3 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
DB="$T/s.db"
expect_exit 0 "$I" build --db "$DB" --labels "$T/set/labels.tsv" "$T/set"
"$I" list --db "$DB" >"$T/all.list"
cut -f1 "$T/all.list" >"$T/all.names"
total=$(wc -l <"$T/all.names")

# --- the split
expect_exit 0 "$I" --help
has "shard-I-of-N.db" "$T/out"
has "every shard's --db: the graph across them" "$T/out"
mkdir "$T/sh"
cp "$DB" "$T/before.db"
expect_exit 0 "$I" shard --db "$DB" --shards 3 --out "$T/sh"
has "$T/sh/shard-0-of-3.db: " "$T/err"
has "$total shapes in 3 shards" "$T/err"
has "with the neighbour graph across them" "$T/err"
cmp -s "$DB" "$T/before.db" && ok || bad "the split wrote to the store it split"
# Only the three shards, no temporaries left.
ls "$T/sh" >"$T/files"
[ "$(cat "$T/files")" = "$(printf 'shard-0-of-3.db\nshard-1-of-3.db\nshard-2-of-3.db')" ] && ok ||
	bad "the output folder holds: $(cat "$T/files")"
"$SOF" 3 <"$T/all.names" >"$T/rule"
: >"$T/union"
for i in 0 1 2; do
	S="$T/sh/shard-$i-of-3.db"
	expect_exit 0 "$I" list --db "$S"
	cp "$T/out" "$T/list.$i"
	cat "$T/out" >>"$T/union"
	# The shapes are exactly those the rule puts in shard i, labels and
	# paths as stored.
	awk -F'\t' -v i="$i" '$2 == i { print $1 }' "$T/rule" >"$T/want.$i"
	cut -f1 "$T/list.$i" >"$T/got.$i"
	cmp -s "$T/want.$i" "$T/got.$i" && ok || bad "shard $i holds other names than gsc_index_shard_of's"
	[ -s "$T/got.$i" ] && ok || bad "shard $i is empty (the set is meant to fill each)"
	# Same parameters.
	expect_exit 0 "$I" info --db "$S"
	grep '^parameters' "$T/out" >"$T/p.$i"
	"$I" info --db "$DB" | grep '^parameters' >"$T/p.full"
	cmp -s "$T/p.$i" "$T/p.full" && ok || bad "shard $i has other parameters"
	# The BLOBs, hashes and times byte for byte.
	"$SQL" "$S" "SELECT name, path, label, hex(hash), hex(contour), hex(desc), hex(pooled), added FROM shape ORDER BY name" >"$T/rows.$i"
	"$SQL" "$DB" "SELECT name, path, label, hex(hash), hex(contour), hex(desc), hex(pooled), added FROM shape ORDER BY name" |
		awk -F'\t' 'NR == FNR { keep[$1] = 1; next } keep[$1]' "$T/got.$i" - >"$T/want-rows.$i"
	cmp -s "$T/rows.$i" "$T/want-rows.$i" && ok || bad "shard $i rows differ from the store's"
done
sort "$T/union" >"$T/union.sorted"
sort "$T/all.list" >"$T/all.sorted"
cmp -s "$T/union.sorted" "$T/all.sorted" && ok || bad "the shards' lists are not the store's"
[ "$(cut -f1 "$T/union" | sort | uniq -d | wc -l)" -eq 0 ] && ok || bad "a name in two shards"
# The graph across the shards came with the split: a query over them
# re-ranks, with the store's own re-ranked answer (names, costs, scores).
SH="--db $T/sh/shard-0-of-3.db --db $T/sh/shard-1-of-3.db --db $T/sh/shard-2-of-3.db"
for q in "$(head -n 1 "$T/all.names")" "$(tail -n 1 "$T/all.names")"; do
	"$Q" --db "$DB" --rerank diffusion --top 6 --name "$q" >"$T/want" 2>"$T/err" || bad "store: re-ranked $q"
	# shellcheck disable=SC2086
	expect_exit 0 "$Q" $SH --rerank diffusion --top 6 --name "$q"
	cut -f1-5 "$T/out" >"$T/got"
	if [ -s "$T/want" ] && cmp -s "$T/want" "$T/got"; then ok; else bad "the split's shards re-rank otherwise than the store for $q"; diff "$T/want" "$T/got" >&2; fi
done
# With --no-graph, none: the shards' query is not re-ranked.
mkdir "$T/ng"
expect_exit 0 "$I" shard --quiet --no-graph --db "$DB" --shards 2 --out "$T/ng"
expect_error 1 "no neighbour graph" "$Q" --db "$T/ng/shard-0-of-2.db" --db "$T/ng/shard-1-of-2.db" --rerank diffusion gen:L

# The matrix of a shard is the sub-matrix of the store's, and the exact
# query costs agree for the hits the shard holds.
S1="$T/sh/shard-1-of-3.db"
expect_exit 0 "$I" matrix --rerank none --db "$DB" --out "$T/full.csv"
expect_exit 0 "$I" matrix --rerank none --db "$S1" --out "$T/s1.csv"
python3 - "$T/full.csv" "$T/s1.csv" <<'PY' && ok || bad "shard 1's matrix is not the store's sub-matrix"
import csv, sys
full = list(csv.reader(open(sys.argv[1], newline="")))
part = list(csv.reader(open(sys.argv[2], newline="")))
col = {n: j for j, n in enumerate(full[0])}
row = {r[0]: r for r in full[1:]}
names = part[0][1:]
assert len(names) > 1
for r in part[1:]:
    for n, v in zip(names, r[1:]):
        assert row[r[0]][col[n]] == v, (r[0], n, v, row[r[0]][col[n]])
PY
q="$T/set/$(head -n 1 "$T/got.1")"
expect_exit 0 "$Q" --db "$DB" --exact --rerank none --top "$total" "$q"
cut -f2,4 "$T/out" | sort >"$T/qfull"
expect_exit 0 "$Q" --db "$S1" --exact --rerank none --top "$total" "$q"
cut -f2,4 "$T/out" | sort >"$T/qs1"
[ -s "$T/qs1" ] && ok || bad "no hits in shard 1"
join -t "$(printf '\t')" "$T/qs1" "$T/qfull" | awk -F'\t' '$2 != $3 { bad = 1 } END { exit bad }' && ok ||
	bad "query costs in shard 1 differ from the store's"
[ "$(join -t "$(printf '\t')" "$T/qs1" "$T/qfull" | wc -l)" -eq "$(wc -l <"$T/qs1")" ] && ok ||
	bad "a hit of shard 1 is not a hit of the store"

# --- build --shard: the same names as the split's shard
expect_exit 0 "$I" build --db "$T/b1.db" --shard 1/3 --labels "$T/set/labels.tsv" "$T/set"
has "$(wc -l <"$T/got.1" | tr -d ' ') new, 0 changed, 0 unchanged, 0 skipped, $((total - $(wc -l <"$T/got.1"))) in other shards" "$T/err"
lacks "(skipped)" "$T/err"
"$I" list --db "$T/b1.db" >"$T/b1.list"
cmp -s "$T/b1.list" "$T/list.1" && ok || bad "build --shard 1/3 lists other shapes than shard 1 of the split"
expect_exit 0 "$I" add --db "$T/b1.db" --shard 1/3 "$T/set"
has "0 new, 0 changed, $(wc -l <"$T/got.1" | tr -d ' ') unchanged" "$T/err"

# --- refusals: one line, exit 2 (usage) or 1, nothing written
cp "$DB" "$T/before.db"
for f in "$T"/sh/*.db; do cp "$f" "$f.keep"; done
expect_error 1 "shard-0-of-3.db: exists" "$I" shard --db "$DB" --shards 3 --out "$T/sh"
# One of the files exists (shard 2 of 3): refused before shard 0 is made.
mkdir "$T/one"
: >"$T/one/shard-2-of-3.db"
expect_error 1 "shard-2-of-3.db: exists" "$I" shard --db "$DB" --shards 3 --out "$T/one"
[ "$(ls "$T/one")" = "shard-2-of-3.db" ] && ok || bad "a refused split left: $(ls "$T/one")"
[ ! -s "$T/one/shard-2-of-3.db" ] && ok || bad "a refused split wrote to an existing file"
expect_error 2 "--shards '1'" "$I" shard --db "$DB" --shards 1 --out "$T/one"
expect_error 2 "--shards '1025'" "$I" shard --db "$DB" --shards 1025 --out "$T/one"
expect_error 2 "--shards 'x'" "$I" shard --db "$DB" --shards x --out "$T/one"
expect_error 2 "give --shards N and --out DIR" "$I" shard --db "$DB" --out "$T/one"
expect_error 2 "give --shards N and --out DIR" "$I" shard --db "$DB" --shards 3
expect_error 1 "the output folder must exist" "$I" shard --db "$DB" --shards 3 --out "$T/none"
expect_error 1 "not a folder" "$I" shard --db "$DB" --shards 3 --out "$T/set/labels.tsv"
expect_error 2 "--shard '3/3'" "$I" build --db "$T/x.db" --shard 3/3 "$T/set"
expect_error 2 "--shard '1/1'" "$I" build --db "$T/x.db" --shard 1/1 "$T/set"
expect_error 2 "--shard '1'" "$I" build --db "$T/x.db" --shard 1 "$T/set"
expect_error 2 "--shard 'a/3'" "$I" build --db "$T/x.db" --shard a/3 "$T/set"
expect_error 2 "--shard '1/3x'" "$I" build --db "$T/x.db" --shard 1/3x "$T/set"
expect_error 2 "--shard '-1/3'" "$I" build --db "$T/x.db" --shard -1/3 "$T/set"
expect_error 2 "--shard is an option of build and add" "$I" list --db "$DB" --shard 1/3
expect_error 2 "--shards is an option of shard" "$I" build --db "$T/x.db" --shards 3 "$T/set"
[ ! -e "$T/x.db" ] && ok || bad "a refused build --shard created its store"
cmp -s "$DB" "$T/before.db" && ok || bad "a refused split changed the store"
for f in "$T"/sh/*.keep; do
	cmp -s "$f" "${f%.keep}" && ok || bad "a refused split changed ${f%.keep}"
done

# --- a killed split leaves no file of a shard's name, and the next split
# into the folder removes its temporaries.
"$G" --dataset "$T/big" --count 30 >/dev/null 2>&1
expect_exit 0 "$I" build --quiet --no-graph --db "$T/big.db" "$T/big"
mkdir "$T/k"
"$I" shard --quiet --db "$T/big.db" --shards 3 --out "$T/k" --jobs 1 &
pid=$!
# Until the first temporary shard appears, then a little into its graph.
for _ in $(seq 100); do
	ls "$T/k" | grep -q tmp && break
	sleep 0.05
done
sleep 0.3
kill -9 "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
if ls "$T/k" | grep -q 'tmp'; then
	ok
	ls "$T/k" | grep -v '\.tmp-' >"$T/names"
	[ ! -s "$T/names" ] && ok || bad "a killed split left shard files: $(cat "$T/names")"
	expect_exit 0 "$I" shard --quiet --db "$T/big.db" --shards 3 --out "$T/k"
	ls "$T/k" | grep -v -- '-shm$\|-wal$' >"$T/files"
	[ "$(cat "$T/files")" = "$(printf 'shard-0-of-3.db\nshard-1-of-3.db\nshard-2-of-3.db')" ] && ok ||
		bad "after a killed split and a new one the folder holds: $(cat "$T/files")"
else
	echo "the split finished before the kill: the kill case not checked" >&2
fi
# Interrupted (SIGINT): exit 130, the temporaries removed, nothing left.
mkdir "$T/int"
"$I" shard --db "$T/big.db" --shards 3 --out "$T/int" --jobs 1 2>"$T/int.err" &
pid=$!
for _ in $(seq 100); do
	ls "$T/int" | grep -q tmp && break
	sleep 0.05
done
sleep 0.3
kill -INT "$pid" 2>/dev/null
wait "$pid"
st=$?
if [ "$st" -eq 130 ]; then
	ok
	has "split interrupted; nothing left" "$T/int.err"
	[ -z "$(ls "$T/int")" ] && ok || bad "an interrupted split left: $(ls "$T/int")"
elif [ "$st" -eq 0 ]; then
	echo "the split finished before SIGINT: the interrupt case not checked" >&2
else
	bad "an interrupted split exited $st"; cat "$T/int.err" >&2
fi
n=0
for i in 0 1 2; do
	n=$((n + $("$I" list --db "$T/k/shard-$i-of-3.db" | wc -l)))
done
[ "$n" -eq 300 ] && ok || bad "the shards of the 300-shape store hold $n shapes"

finish
