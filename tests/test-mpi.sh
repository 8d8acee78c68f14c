#!/bin/sh
# test-mpi.sh: the batch jobs of gsc-index over MPI ranks (index/dist.c):
# matrix --out under mpirun -n 1, 2 and 3 gives the plain run's CSV byte
# for byte, graph --full the plain run's rows, eval its figures; a rank
# killed in the middle of a graph update (the test hook
# GSC_TEST_MPI_DIE_AFTER) fails the job with a message, leaves only
# complete batches of rows (never a graph marked complete), and a rerun
# takes up from them and gives the plain run's graph.  gsc-query under
# mpirun -n 3 over three shards, one a rank, prints what one process
# prints over the same files, and the graph across the shards as a job of
# three ranks is the one process's.  Skipped (77)
# without mpirun or in a build without MPI.
# Usage: test-mpi.sh BUILD_DIR SOURCE_DIR mpi|none
set -u
B=${1:?build dir}
I="$B/cli/gsc-index"
G="$B/cli/gsc-gen"
SQL="$B/tests/sqlrun"
if [ "${3:-none}" != mpi ] || ! command -v mpirun >/dev/null 2>&1; then
	echo "no MPI in this build, or no mpirun: skipped"
	exit 77
fi
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-mpi-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"

# rank_died FILE: mpirun reported rank 1's _exit(9) (the test hook) and
# stopped the job.  Open MPI words it one of two ways, by which it saw
# first: "mpirun has exited due to process rank 1 ... mpirun is stopping
# the job", or "Primary job terminated normally, but 1 process returned a
# non-zero exit code ... the job has been aborted"; both name exit code 9.
rank_died() {
	if grep -qF "mpirun is stopping the job" "$1" || grep -qF "the job has been aborted" "$1"
	then ok; else bad "$1 lacks mpirun's report of a stopped job"; cat "$1" >&2; fi
	has "Exit code:    9" "$1"
}
# As root Open MPI wants to be told; --oversubscribe: more ranks than cores.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
MPI="mpirun --oversubscribe"

"$G" --dataset "$T/set" --count 4 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
DB="$T/s.db"
expect_exit 0 "$I" build --quiet --no-graph --db "$DB" --labels "$T/set/labels.tsv" "$T/set"

# --- matrix: the same bytes whatever the ranks (the triangle mirrored on
# rank 0 as gsc_matrix does); with a non-symmetric matcher too
expect_exit 0 "$I" matrix --db "$DB" --rerank none --out "$T/m.csv"
expect_exit 0 "$I" matrix --db "$DB" --rerank none --match best --out "$T/mb.csv"
for np in 1 2 3; do
	expect_exit 0 $MPI -n $np "$I" matrix --db "$DB" --rerank none --out "$T/m$np.csv"
	if cmp -s "$T/m.csv" "$T/m$np.csv"; then ok; else bad "matrix under mpirun -n $np differs"; fi
	lacks "gsc-index" "$T/err"
done
expect_exit 0 $MPI -n 2 "$I" matrix --db "$DB" --rerank none --match best --jobs 1 --out "$T/mb2.csv"
if cmp -s "$T/mb.csv" "$T/mb2.csv"; then ok; else bad "best-match matrix under mpirun -n 2 differs"; fi
# Re-ranked (diffusion on rank 0) and the .npy export.
expect_exit 0 "$I" matrix --db "$DB" --out "$T/r.csv" --npy "$T/r.npy"
expect_exit 0 $MPI -n 2 "$I" matrix --db "$DB" --out "$T/r2.csv" --npy "$T/r2.npy"
if cmp -s "$T/r.csv" "$T/r2.csv" && cmp -s "$T/r.npy" "$T/r2.npy"; then ok; else bad "re-ranked matrix under mpirun differs"; fi

# --- graph --full: row for row
graph_rows() { "$SQL" "$1" "SELECT id, hex(hash), hex(nbrs) FROM graph ORDER BY id;"; }
cp "$DB" "$T/g1.db"
expect_exit 0 "$I" graph --full --db "$T/g1.db"
has "neighbour graph of 40 shapes: 40 rows computed" "$T/err"
graph_rows "$T/g1.db" >"$T/g1.txt"
n=$(wc -l <"$T/g1.txt")
if [ "$n" -eq 40 ]; then ok; else bad "the plain graph has $n rows"; fi
for np in 2 3; do
	cp "$DB" "$T/g$np.db"
	expect_exit 0 $MPI -n $np "$I" graph --full --db "$T/g$np.db"
	has "neighbour graph of 40 shapes: 40 rows computed" "$T/err"
	graph_rows "$T/g$np.db" >"$T/g$np.txt"
	if cmp -s "$T/g1.txt" "$T/g$np.txt"; then ok; else bad "graph under mpirun -n $np differs"; fi
	# Rank 0 closes the store last: its WAL is checkpointed away, the
	# file alone is the store (a copy of it is whole).
	if [ ! -s "$T/g$np.db-wal" ]; then ok; else bad "mpirun -n $np left a WAL with data"; fi
	"$SQL" "$T/g$np.db" "SELECT value FROM meta WHERE key = 'graph_generation';" >"$T/gg"
	"$SQL" "$T/g1.db" "SELECT value FROM meta WHERE key = 'graph_generation';" >"$T/gg1"
	if cmp -s "$T/gg" "$T/gg1"; then ok; else bad "graph_generation under mpirun -n $np"; fi
done

# --- eval: the figures (not the seconds column)
figures() { awk '{ if ($0 ~ /^(exact|K=|  \+)/) $NF = ""; print }' "$1"; }
expect_exit 0 "$I" eval --db "$DB" --candidates 8
figures "$T/out" >"$T/e1.txt"
expect_exit 0 $MPI -n 3 "$I" eval --db "$DB" --candidates 8
figures "$T/out" >"$T/e3.txt"
if cmp -s "$T/e1.txt" "$T/e3.txt"; then ok; else bad "eval under mpirun -n 3 differs:"; diff "$T/e1.txt" "$T/e3.txt" >&2; fi
has "prefilter loss" "$T/e3.txt"

# --- the other commands are refused under mpirun, nothing written
cp "$DB" "$T/u.db"
expect_exit 2 $MPI -n 2 "$I" remove --db "$T/u.db" L-1.png
has "runs as one process" "$T/err"
if cmp -s "$DB" "$T/u.db"; then ok; else bad "a refused command wrote the store"; fi

# --- a rank killed mid-job: a store of 160 shapes, batches of 16 rows; rank
# 1 dies once it has computed 17 rows, so that it has worked in two batches
# at least and the first is committed.
mkdir "$T/big"
"$G" --dataset "$T/big/b" --count 16 >/dev/null 2>&1
expect_exit 0 "$I" build --quiet --no-graph --db "$T/k.db" "$T/big"
cp "$T/k.db" "$T/kp.db"
expect_exit 0 "$I" graph --full --quiet --db "$T/kp.db"
graph_rows "$T/kp.db" >"$T/kp.txt"
GSC_TEST_MPI_DIE_AFTER=17 $MPI -n 2 -x GSC_TEST_MPI_DIE_AFTER "$I" graph --full --jobs 1 \
	--db "$T/k.db" >"$T/out" 2>"$T/err"
rc=$?
if [ "$rc" -ne 0 ]; then ok; else bad "a killed rank: exit 0"; fi
rank_died "$T/err"
# No graph claimed complete; the rows kept are rows of the job, each the
# plain run's row.
"$SQL" "$T/k.db" "SELECT count(*) FROM meta WHERE key = 'graph_generation';" >"$T/gg"
if [ "$(cat "$T/gg")" = 0 ]; then ok; else bad "a killed job left a graph marked complete"; fi
"$SQL" "$T/k.db" "SELECT id, hex(substr(hash, 1, 16)), hex(nbrs) FROM graph WHERE length(hash) = 17 ORDER BY id;" >"$T/kk.txt"
kept=$(wc -l <"$T/kk.txt")
if [ "$kept" -ge 16 ] && [ "$kept" -lt 160 ]; then ok; else bad "$kept rows kept after the kill"; fi
if [ "$(sort "$T/kk.txt" "$T/kp.txt" | uniq -d | wc -l)" -eq "$kept" ]; then ok; else
	bad "rows kept after the kill are not the plain run's"; fi
"$SQL" "$T/k.db" "SELECT count(*) FROM graph WHERE length(hash) != 17;" >"$T/gg"
if [ "$(cat "$T/gg")" = 0 ]; then ok; else bad "rows other than the job's after the kill"; fi
# A rerun takes them up: only the rest is computed, and the graph is the
# plain run's.
expect_exit 0 $MPI -n 2 "$I" graph --full --db "$T/k.db"
has "$((160 - kept)) rows computed" "$T/err"
has "$kept taken from an interrupted update" "$T/err"
graph_rows "$T/k.db" >"$T/k.txt"
if cmp -s "$T/kp.txt" "$T/k.txt"; then ok; else bad "the resumed graph differs from the plain run's"; fi
# A plain update now has nothing to do.
expect_exit 0 "$I" graph --db "$T/k.db"
has "0 rows computed" "$T/err"

# The same resume in one process: a job's rows are taken up whoever
# computes the rest.
cp "$T/kp.db" "$T/k2.db"
"$SQL" "$T/k2.db" "DELETE FROM meta WHERE key = 'graph_generation';" >/dev/null
GSC_TEST_MPI_DIE_AFTER=20 $MPI -n 2 -x GSC_TEST_MPI_DIE_AFTER "$I" graph --full --jobs 1 \
	--db "$T/k2.db" >/dev/null 2>&1
expect_exit 0 "$I" graph --full --db "$T/k2.db"
graph_rows "$T/k2.db" >"$T/k2.txt"
if cmp -s "$T/kp.txt" "$T/k2.txt"; then ok; else bad "a plain rerun of a killed job differs"; fi

# An incremental update killed and resumed gives what it would have given
# whole, new shapes offered to the lists of the rows kept included: the
# 40-shape store with its graph, plus the 160 shapes (names b/...).
cp "$T/g1.db" "$T/i1.db"
expect_exit 0 "$I" add --quiet --no-graph --db "$T/i1.db" "$T/big"
cp "$T/i1.db" "$T/i2.db"
expect_exit 0 "$I" graph --db "$T/i1.db"
has "160 rows computed" "$T/err"
GSC_TEST_MPI_DIE_AFTER=17 $MPI -n 2 -x GSC_TEST_MPI_DIE_AFTER "$I" graph --jobs 1 \
	--db "$T/i2.db" >/dev/null 2>&1
rc=$?
if [ "$rc" -ne 0 ]; then ok; else bad "a killed incremental update: exit 0"; fi
expect_exit 0 $MPI -n 3 "$I" graph --db "$T/i2.db"
lacks " 0 taken from an interrupted update" "$T/err"
graph_rows "$T/i1.db" >"$T/i1.txt"
graph_rows "$T/i2.db" >"$T/i2.txt"
if cmp -s "$T/i1.txt" "$T/i2.txt"; then ok; else bad "a resumed incremental update differs"; fi

# --- gsc-query under mpirun -n 3, one shard a rank: rank 0 runs the
# queries, ranks 1 and 2 answer for their shards; the output is the one
# process's over the same three files byte for byte (text, JSON, the
# prefiltered pipeline and --exact, a name held by another rank, --sheet
# with the hits' contours from the other ranks), and the names, costs and
# order are the unsharded store's.
Q="$B/cli/gsc-query"
expect_exit 0 "$I" shard --quiet --db "$DB" --shards 3 --out "$T"
S="--db $T/shard-0-of-3.db --db $T/shard-1-of-3.db --db $T/shard-2-of-3.db"
printf '%s\n' "$T/set/hand-1.png" gen:star,rot=20 "$T/set/fish-2.png" >"$T/qlist"
for opts in "--candidates 10" "--candidates 12 --refine 6" "--exact" "--json --candidates 9"; do
	# shellcheck disable=SC2086
	"$Q" $S --rerank none $opts --list "$T/qlist" --name L-3.png >"$T/qp" 2>"$T/err" || bad "plain: $opts"
	# shellcheck disable=SC2086
	expect_exit 0 $MPI -n 3 "$Q" $S --rerank none $opts --list "$T/qlist" --name L-3.png
	if [ -s "$T/qp" ] && cmp -s "$T/qp" "$T/out"; then ok; else bad "gsc-query under mpirun -n 3 differs ($opts)"; diff "$T/qp" "$T/out" >&2; fi
	lacks "gsc-query" "$T/err"
done
# shellcheck disable=SC2086
"$Q" --db "$DB" --rerank none --candidates 10 --list "$T/qlist" --name L-3.png | cut -f1-5 >"$T/qw"
# shellcheck disable=SC2086
$MPI -n 3 "$Q" $S --candidates 10 --list "$T/qlist" --name L-3.png 2>/dev/null | cut -f1-5 >"$T/qm"
if [ -s "$T/qw" ] && cmp -s "$T/qw" "$T/qm"; then ok; else bad "sharded queries under MPI differ from the unsharded store"; diff "$T/qw" "$T/qm" >&2; fi
# shellcheck disable=SC2086
"$Q" $S --name hand-2.png --sheet "$T/sp.png" >/dev/null 2>&1
# shellcheck disable=SC2086
expect_exit 0 $MPI -n 3 "$Q" $S --name hand-2.png --sheet "$T/sm.png"
if cmp -s "$T/sp.png" "$T/sm.png"; then ok; else bad "the sheet under mpirun -n 3 differs"; fi
# Re-ranked over the graph across the shards, whose rows come from the
# other ranks: the one process's answer, scores too.
# shellcheck disable=SC2086
expect_exit 0 "$I" graph $S
# shellcheck disable=SC2086
"$Q" $S --rerank diffusion --list "$T/qlist" --name L-3.png >"$T/qp" 2>"$T/err" || bad "plain: re-ranked"
# shellcheck disable=SC2086
expect_exit 0 $MPI -n 3 "$Q" $S --rerank diffusion --list "$T/qlist" --name L-3.png
if [ -s "$T/qp" ] && cmp -s "$T/qp" "$T/out"; then ok; else bad "re-ranked gsc-query under mpirun -n 3 differs"; diff "$T/qp" "$T/out" >&2; fi
# The graph across the shards as an MPI job, one shard a rank, every rank
# querying the others for its rows and answering them meanwhile: the one
# process's graph, row for row, texts too.
shard_graphs() {
	for p in 0 1 2; do
		"$SQL" "$T/shard-$p-of-3.db" "SELECT id, hex(hash), hex(nbrs) FROM graph ORDER BY id;
			SELECT key, value FROM meta WHERE key LIKE 'graph%' ORDER BY key;"
	done
}
shard_graphs >"$T/sg1"
"$SQL" "$T/shard-1-of-3.db" "DELETE FROM graph;" >/dev/null
# shellcheck disable=SC2086
expect_exit 0 $MPI -n 3 "$I" graph $S
has "neighbour graph across 3 shards, one a rank: 40 shapes, 40 rows computed" "$T/err"
shard_graphs >"$T/sg3"
if cmp -s "$T/sg1" "$T/sg3"; then ok; else bad "the graph across shards under mpirun -n 3 differs"; diff "$T/sg1" "$T/sg3" >&2; fi
# Two ranks, 300 shapes: many times both ranks send each other a request
# at once, and answer each other at once with answers past MPI's eager
# size (with blocking sends the two waited for each other for ever: this
# timed out before the answers went without waiting).
mkdir "$T/b300"
"$G" --dataset "$T/b300/s" --count 30 >/dev/null 2>&1
expect_exit 0 "$I" build --quiet --no-graph --db "$T/b300.db" "$T/b300"
expect_exit 0 "$I" shard --quiet --no-graph --db "$T/b300.db" --shards 2 --out "$T/big"
B2="--db $T/big/shard-0-of-2.db --db $T/big/shard-1-of-2.db"
# shellcheck disable=SC2086
expect_exit 0 "$I" graph $B2
for p in 0 1; do "$SQL" "$T/big/shard-$p-of-2.db" "SELECT id, hex(nbrs) FROM graph ORDER BY id;"; done >"$T/b1"
for p in 0 1; do "$SQL" "$T/big/shard-$p-of-2.db" "DELETE FROM graph;" >/dev/null; done
# shellcheck disable=SC2086
expect_exit 0 timeout 120 $MPI -n 2 "$I" graph $B2
for p in 0 1; do "$SQL" "$T/big/shard-$p-of-2.db" "SELECT id, hex(nbrs) FROM graph ORDER BY id;"; done >"$T/b2"
if [ "$(wc -l <"$T/b1")" -eq 300 ] && cmp -s "$T/b1" "$T/b2"; then ok; else bad "the graph across two shards under mpirun -n 2 differs"; fi
# A rank whose store does not open, or killed in the middle of its rows:
# the job fails with a message and no shard is written.
for p in 0 1 2; do cp "$T/shard-$p-of-3.db" "$T/keep-$p.db"; done
expect_exit 1 $MPI -n 3 "$I" graph --db "$T/shard-0-of-3.db" --db "$T/shard-1-of-3.db" --db "$T/none.db"
has "rank 2: $T/none.db: no such store" "$T/err"
# shellcheck disable=SC2086
GSC_TEST_MPI_DIE_AFTER=3 $MPI -n 3 -x GSC_TEST_MPI_DIE_AFTER "$I" graph $S >"$T/out" 2>"$T/err"
if [ $? -ne 0 ]; then ok; else bad "a rank killed in the graph across shards: exit 0"; fi
rank_died "$T/err"
for p in 0 1 2; do
	if cmp -s "$T/shard-$p-of-3.db" "$T/keep-$p.db"; then ok; else bad "a failed graph job wrote shard $p"; fi
done
# shellcheck disable=SC2086
expect_exit 2 $MPI -n 2 "$I" graph $S
has "give 2 --db, one a rank (3 given)" "$T/err"
# Refusals: not one store a rank; a store a rank cannot open (named by its
# rank, on rank 0's standard error); a name in no shard.
# shellcheck disable=SC2086
expect_exit 2 $MPI -n 2 "$Q" $S gen:L
has "under mpirun -n 2 each rank holds one store: give 2 --db (3 given)" "$T/err"
expect_exit 1 $MPI -n 3 "$Q" --db "$T/shard-0-of-3.db" --db "$T/shard-1-of-3.db" --db "$T/none.db" gen:L
has "rank 2: $T/none.db: no such store" "$T/err"
# shellcheck disable=SC2086
expect_exit 1 $MPI -n 3 "$Q" $S --name nope.png
has "no shape named 'nope.png' in any of the 3 stores" "$T/err"
# -n 1 is a plain run over every store given.
# shellcheck disable=SC2086
expect_exit 0 $MPI -n 1 "$Q" $S --rerank none --candidates 10 --list "$T/qlist" --name L-3.png
cut -f1-5 "$T/out" >"$T/q1"
if cmp -s "$T/qw" "$T/q1"; then ok; else bad "gsc-query under mpirun -n 1 differs"; fi

finish
