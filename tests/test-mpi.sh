#!/bin/sh
# test-mpi.sh: the batch jobs of gsc-index over MPI ranks (index/dist.c):
# matrix --out under mpirun -n 1, 2 and 3 gives the plain run's CSV byte
# for byte, graph --full the plain run's rows, eval its figures; a rank
# killed in the middle of a graph update (the test hook
# GSC_TEST_MPI_DIE_AFTER) fails the job with a message, leaves only
# complete batches of rows (never a graph marked complete), and a rerun
# takes up from them and gives the plain run's graph.  Skipped (77)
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
has "mpirun is stopping the job" "$T/err"
has "Exit code:    9" "$T/err"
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

finish
