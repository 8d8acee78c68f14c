#!/bin/sh
# test-query-shards.sh: gsc-query over several stores, the shards of one
# collection: the merged answer is the unsharded store's (names, costs,
# order), with --exact and through the prefilter, by shape and by stored
# name; each hit names its store; a store of other parameters is refused.
# The neighbour graph across the shards (gsc-index graph --db ... --db
# ...) holds the unsharded store's rows, a re-ranked query over the shards
# gives the unsharded store's re-ranked answer, and a change to any shard,
# or the shards in another order, leaves the collection without a graph.
# Usage: test-query-shards.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
G="$B/cli/gsc-gen"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-shards-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"
"$G" --dataset "$T/set" --count 4 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
# Three parts of the set, by the order of the names.
mkdir "$T/p0" "$T/p1" "$T/p2"
k=0
for f in "$T"/set/*.png; do
	cp "$f" "$T/p$((k % 3))/"
	k=$((k + 1))
done
expect_exit 0 "$I" build --quiet --db "$T/all.db" "$T/set"
for p in 0 1 2; do expect_exit 0 "$I" build --quiet --db "$T/s$p.db" "$T/p$p"; done
S="--db $T/s0.db --db $T/s1.db --db $T/s2.db"

# By shape and by stored name: the same hits and costs as the whole store.
for q in "$T/set/hand-1.png" gen:star,rot=20 "--name fish-2.png" "--name L-3.png"; do
	# shellcheck disable=SC2086
	"$Q" --db "$T/all.db" --exact --rerank none --top 8 $q >"$T/want" 2>"$T/err" || bad "whole store: $q"
	# shellcheck disable=SC2086
	expect_exit 0 "$Q" $S --exact --rerank none --top 8 $q
	cut -f1-4 "$T/out" >"$T/got"
	if cmp -s "$T/want" "$T/got"; then ok; else bad "shards differ from the store for $q"; diff "$T/want" "$T/got" >&2; fi
	[ "$(cut -f5 "$T/out" | sort -u | wc -l)" -ge 2 ] && ok || bad "hits of $q from one shard only"
done
# The prefiltered pipeline, stage by stage across the shards (the K
# nearest by the pooled descriptor, then the cascade or the plain rerank):
# the whole store's answer when K is well below the store, so that the
# prefilter decides which shapes are matched.
for opts in "--candidates 12 --refine 6" "--candidates 9 --refine 0" "--candidates 7 --matching anchor"; do
	for q in "$T/set/hand-1.png" gen:star,rot=20 "--name fish-2.png" "--name L-3.png"; do
		# shellcheck disable=SC2086
		"$Q" --db "$T/all.db" --rerank none --top 5 $opts $q >"$T/want" 2>"$T/err" || bad "whole store: $opts $q"
		# shellcheck disable=SC2086
		expect_exit 0 "$Q" $S --rerank none --top 5 $opts $q
		cut -f1-4 "$T/out" >"$T/got"
		if [ -s "$T/want" ] && cmp -s "$T/want" "$T/got"; then ok; else bad "prefiltered shards differ from the store for $opts $q"; diff "$T/want" "$T/got" >&2; fi
	done
done
# The same in JSON, the prefilter distances too (all but each hit's store).
# shellcheck disable=SC2086
"$Q" --db "$T/all.db" --json --rerank none --top 5 --candidates 10 --name hand-2.png >"$T/want" 2>"$T/err" || bad "whole store: JSON"
# shellcheck disable=SC2086
expect_exit 0 "$Q" $S --json --rerank none --top 5 --candidates 10 --name hand-2.png
/usr/bin/python3 - "$T/want" "$T/out" <<'PY' && ok || bad "JSON of the shards differs from the store's"
import json, sys
a, b = (json.loads(open(f).read()) for f in sys.argv[1:3])
for h in b["results"]:
    del h["store"]
assert a["results"] == b["results"], (a["results"], b["results"])
PY
# The default pipeline finds the same best hit.
# shellcheck disable=SC2086
expect_exit 0 "$Q" $S --top 1 "$T/set/star-2.png"
has "star-2.png" "$T/out"
# JSON: every hit names its store, one of those given.
# shellcheck disable=SC2086
expect_exit 0 "$Q" $S --json --top 5 --name hand-2.png
/usr/bin/python3 - "$T/out" "$T" <<'PY' && ok || bad "JSON hits lack their store"
import json, sys
a = json.loads(open(sys.argv[1]).read())
t = sys.argv[2]
assert a["rerank"] == "none" and len(a["results"]) == 5
assert all(h["store"] in (t + "/s0.db", t + "/s1.db", t + "/s2.db") for h in a["results"])
assert all(h["name"] != "hand-2.png" for h in a["results"])
PY
# Refusals: a name in no shard, re-ranking, a store of other parameters.
# shellcheck disable=SC2086
expect_error 1 "no shape named 'nope.png' in any of the 3 stores" "$Q" $S --name nope.png
# shellcheck disable=SC2086
expect_error 1 "no neighbour graph of these options across these 3 shards" "$Q" $S --rerank diffusion gen:L
expect_exit 0 "$I" build --quiet --db "$T/other.db" --nbins 6 "$T/p0"
expect_error 1 "not a shard of" "$Q" --db "$T/s0.db" --db "$T/other.db" gen:L
expect_error 1 "no such store" "$Q" --db "$T/s0.db" --db "$T/missing.db" gen:L
ln -s "$T/s1.db" "$T/link.db"
expect_error 2 "are the same store" "$Q" --db "$T/s1.db" --db "$T/s0.db" --db "$T/link.db" gen:L
# --- the neighbour graph across the shards
# graph_names DB...: every row of the shards' graphs (or of one store's
# own) as "name: neighbour cost, ..." by name.
graph_names() {
	/usr/bin/python3 - "$@" <<'PY'
import sqlite3, struct, sys
dbs = [sqlite3.connect(p) for p in sys.argv[1:]]
names = [dict(d.execute("SELECT id, name FROM shape")) for d in dbs]
out = []
for k, d in enumerate(dbs):
    for i, nb in d.execute("SELECT id, nbrs FROM graph"):
        e = [struct.unpack("<qd", nb[j:j + 16]) for j in range(0, len(nb), 16)]
        row = []
        for ref, c in e:
            s = ref >> 48 if len(dbs) > 1 else 0
            row.append("%s %.9g" % (names[s][ref & ((1 << 48) - 1)], c))
        out.append("%s: %s" % (names[k][i], ", ".join(row)))
print("\n".join(sorted(out)))
PY
}
expect_exit 0 "$I" graph --full --db "$T/all.db"
# shellcheck disable=SC2086
expect_exit 0 "$I" graph $S
has "neighbour graph across 3 shards: 40 shapes, 40 rows computed" "$T/err"
graph_names "$T/all.db" >"$T/gw"
graph_names "$T/s0.db" "$T/s1.db" "$T/s2.db" >"$T/gs"
if [ "$(wc -l <"$T/gw")" -eq 40 ] && cmp -s "$T/gw" "$T/gs"; then ok; else bad "the graph across the shards differs from the store's"; diff "$T/gw" "$T/gs" >&2; fi
# Re-ranked queries over the shards: the whole store's re-ranked answer.
for q in "$T/set/hand-1.png" "--name fish-2.png" "--name L-3.png"; do
	# shellcheck disable=SC2086
	"$Q" --db "$T/all.db" --rerank diffusion --top 8 $q >"$T/want" 2>"$T/err" || bad "whole store: re-ranked $q"
	# shellcheck disable=SC2086
	expect_exit 0 "$Q" $S --top 8 $q
	cut -f1-5 "$T/out" >"$T/got"
	if [ -s "$T/want" ] && cmp -s "$T/want" "$T/got"; then ok; else bad "re-ranked shards differ from the store for $q"; diff "$T/want" "$T/got" >&2; fi
done
# shellcheck disable=SC2086
expect_exit 0 "$Q" $S --json --top 3 --name hand-2.png
/usr/bin/python3 -c 'import json, sys; a = json.load(open(sys.argv[1])); assert a["rerank"] == "diffusion", a' "$T/out" && ok || bad "JSON of a re-ranked sharded query"
# A shard alone does not take the collection's graph for its own.
expect_exit 0 "$Q" --db "$T/s1.db" --top 3 gen:L
if [ "$(awk -F '\t' '{ print NF }' "$T/out" | sort -u)" = 4 ]; then ok; else bad "a shard alone re-ranked with the collection's graph"; fi
# Another order of the shards: no graph.
expect_error 1 "no neighbour graph of these options across these 3 shards" "$Q" --db "$T/s1.db" --db "$T/s0.db" --db "$T/s2.db" --rerank diffusion gen:L
expect_exit 0 "$Q" --db "$T/s1.db" --db "$T/s0.db" --db "$T/s2.db" --top 3 gen:L
if [ "$(awk -F '\t' '{ print NF }' "$T/out" | sort -u)" = 5 ]; then ok; else bad "shards in another order re-ranked"; fi
# A change to one shard takes the graph out of use.
cp "$T/s2.db" "$T/s2-keep.db"
expect_exit 0 "$I" remove --quiet --no-graph --db "$T/s2.db" "$(cd "$T/p2" && ls | head -n 1)"
# shellcheck disable=SC2086
expect_error 1 "no neighbour graph of these options across these 3 shards" "$Q" $S --rerank diffusion gen:L
mv "$T/s2-keep.db" "$T/s2.db"
rm -f "$T/s2.db-wal" "$T/s2.db-shm"
# Refusals: a shard twice, one missing (nothing written), --db repeated
# for another command, and under mpirun.
expect_error 2 "are the same store" "$I" graph --db "$T/s0.db" --db "$T/s1.db" --db "$T/link.db"
cp "$T/s0.db" "$T/s0-keep.db"
expect_error 1 "no such store" "$I" graph --db "$T/s0.db" --db "$T/missing.db"
if cmp -s "$T/s0.db" "$T/s0-keep.db"; then ok; else bad "a refused graph job wrote a shard"; fi
# shellcheck disable=SC2086
expect_error 2 "only graph takes the shards of a collection" "$I" eval $S

finish
