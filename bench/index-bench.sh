#!/bin/sh
# index-bench.sh: the retrieval engine at scale.  Makes N deformed copies of
# a shared Kimia folder (rotation, scale, noise, bending, stretch), builds a
# store with 1 and 2 jobs (shapes per second), then measures query latency,
# recall@5 of the prefiltered query against the exact rerank, the
# recall-versus-K curve, the latency of a re-ranked query against a plain
# one and peak memory (query-bench).  The neighbour graph is timed apart
# (gsc-index graph after a build without it).
# Usage: index-bench.sh BUILD_DIR SRC_DIR N [WORK_DIR] [QUERIES]
set -eu
B=${1:?build dir}
SRC=${2:?source folder with labels.tsv}
N=${3:?shape count}
W=${4:-${TMPDIR:-/tmp}/gsc-index-bench}
NQ=${5:-50}
mkdir -p "$W"
set="$W/set-$N"
if [ ! -f "$set/labels.tsv" ]; then
	"$B/bench/make-dataset" --out "$set" --count "$N" --seed 7 "$SRC" 2>/dev/null
fi
echo "== $N shapes from $SRC"
for jobs in 1 2; do
	db="$W/s-$N-j$jobs.db"
	rm -f "$db" "$db-wal" "$db-shm" "$db.flann" "$db.flann.stamp"
	t0=$(date +%s.%N)
	"$B/cli/gsc-index" build --no-graph --jobs "$jobs" --db "$db" --labels "$set/labels.tsv" "$set" 2>/dev/null
	t1=$(date +%s.%N)
	awk -v n="$N" -v a="$t0" -v b="$t1" -v j="$jobs" \
		'BEGIN { printf "build, %d job(s): %.0f shapes/s (wall, hashing and prefilter included)\n", j, n / (b - a) }'
done
db="$W/s-$N-j2.db"
"$B/cli/gsc-index" graph --db "$db" 2>&1 | sed 's/^gsc-index: //'
"$B/cli/gsc-index" info --db "$db" | sed -n 's/^on disk *//p'
"$B/bench/query-bench" "$db" "$NQ" 20,40,80,160,200,320,640
rm -f "$W/s-$N-j1.db"*
