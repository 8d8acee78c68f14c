#!/bin/sh
# index-bench.sh: the retrieval engine at scale.  Makes N deformed copies of
# a shared Kimia folder (rotation, scale, noise, bending, stretch), builds a
# store with 1 and 2 jobs (shapes per second), then measures query latency,
# recall@5 of the prefiltered query against the exact rerank, the
# recall-versus-K curve, the latency of a re-ranked query against a plain
# one and peak memory (query-bench).  The neighbour graph is timed apart
# (gsc-index graph after a build without it).
# Usage: index-bench.sh BUILD_DIR SRC_DIR N [WORK_DIR] [QUERIES]
# Environment: REPS (interleaved build runs, 3), GRAPH=0 (no graph), JOBS
# (threads making the images, 2), EXACT_JOBS (threads computing the exact
# answers, 1: at 1,000,000 shapes an exact query takes minutes), KS (the
# K of the recall curve).
set -eu
B=${1:?build dir}
SRC=${2:?source folder with labels.tsv}
N=${3:?shape count}
W=${4:-${TMPDIR:-/tmp}/gsc-index-bench}
NQ=${5:-50}
mkdir -p "$W"
set="$W/set-$N"
if [ ! -f "$set/labels.tsv" ]; then
	"$B/bench/make-dataset" --out "$set" --count "$N" --seed 7 --size 256 --jobs "${JOBS:-2}" "$SRC" 2>/dev/null
fi
echo "== $N shapes from $SRC"
# Builds with 1 and 2 jobs, interleaved REPS times (the machines are
# shared and noisy): the median rate of each, and their ratio.  The rate is
# of the ingest (hashing, contours, descriptors, encoding, writing and the
# prefilter), as gsc-index reports it; the neighbour graph is timed apart.
REPS=${REPS:-3}
for r in $(seq "$REPS"); do
	for jobs in 1 2; do
		db="$W/s-$N-j$jobs.db"
		rm -f "$db" "$db-wal" "$db-shm" "$db.flann" "$db.flann.stamp"
		"$B/cli/gsc-index" build --no-graph --jobs "$jobs" --db "$db" --labels "$set/labels.tsv" "$set" 2>&1 |
			sed -n "s/.*(\([0-9.]*\) shapes\/s.*/$jobs \1/p"
	done
done | sort -n -k1,1 -k2,2 | awk '
	{ v[$1, ++n[$1]] = $2 }
	END {
		for (j = 1; j <= 2; j++) m[j] = v[j, int((n[j] + 1) / 2)]
		printf "build, 1 job: %.0f shapes/s; 2 jobs: %.0f shapes/s; ratio %.2f (medians of %d)\n", m[1], m[2], m[2] / m[1], n[1]
	}'
db="$W/s-$N-j2.db"
bytes=$(($(stat -c %s "$db") + $(stat -c %s "$db.flann" 2>/dev/null || echo 0)))
awk -v b="$bytes" -v n="$N" 'BEGIN { printf "store: %.0f bytes a shape (database and prefilter)\n", b / n }'
# GRAPH=0 skips the neighbour graph (a query a shape: hours at 100,000).
if [ "${GRAPH:-1}" != 0 ]; then
	"$B/cli/gsc-index" graph --db "$db" 2>&1 | sed 's/^gsc-index: //'
fi
"$B/cli/gsc-index" info --db "$db" | sed -n 's/^on disk *//p'
"$B/bench/query-bench" "$db" "$NQ" "${KS:-20,40,80,160,200,320,640}" "${EXACT_JOBS:-1}"
rm -f "$W/s-$N-j1.db"*
