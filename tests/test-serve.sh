#!/bin/sh
# test-serve.sh: gsc-serve end to end against a server on 127.0.0.1: the
# answers of POST /query are gsc-query --json's, byte for byte (an image and
# a text contour), pairs=1 adds each hit's correspondence, GET /shape/NAME
# is a PNG, every bad request gets a 4xx with a one-line JSON error and the
# server goes on, parallel clients get the right answers, SIGTERM and
# SIGINT stop it cleanly (exit 0, its temporary folder removed).
# Usage: test-serve.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
S="$B/cli/gsc-serve"
I="$B/cli/gsc-index"
Q="$B/cli/gsc-query"
G="$B/cli/gsc-gen"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-serve-test-XXXXXX")
PID=""
trap '[ -n "$PID" ] && kill "$PID" 2>/dev/null; rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"
command -v curl >/dev/null || { echo "curl is missing (tools/setup installs it): skipped"; exit 77; }
PY=/usr/bin/python3
[ -x "$PY" ] || PY=python3

"$G" --dataset "$T/set" --count 3 >/dev/null 2>&1 || { echo "0 passed, 1 failed"; exit 1; }
DB="$T/s.db"
"$I" build --db "$DB" --labels "$T/set/labels.tsv" "$T/set" >/dev/null 2>&1 ||
	{ echo "0 passed, 1 failed"; exit 1; }
"$G" star --rotate 20 --contour "$T/q.txt" -o "$T/q.png" >/dev/null 2>&1 ||
	{ echo "0 passed, 1 failed"; exit 1; }
mkdir "$T/tmp"

# --- usage and start-up errors
expect_exit 0 "$S" --help
has "POST /query?top=K" "$T/out"
has "--max-body BYTES" "$T/out"
has "64 MiB" "$T/out"
expect_error 1 "there is no gsc.db in the current folder" env -C "$T" GSC_DB= "$S"
expect_error 2 "--port 'x'" "$S" --db "$DB" --port x
expect_error 2 "--port '70000'" "$S" --db "$DB" --port 70000
expect_error 2 "descriptor options come from the store" "$S" --db "$DB" --points 64
expect_error 2 "unexpected argument" "$S" --db "$DB" extra
expect_error 1 "no neighbour graph of these options" "$S" --db "$DB" --port 0 --rerank diffusion --rerank-k 5
printf 'not a store' >"$T/foreign.db"
expect_exit 1 "$S" --db "$T/foreign.db" --port 0
has "foreign.db" "$T/err"

# start [ARGS...]: starts a server on a free port (--port 0) with ARGS,
# sets PID and URL; 0 once it listens.
start() {
	rm -f "$T/srv.out"
	TMPDIR="$T/tmp" "$S" --db "$DB" --port 0 "$@" >"$T/srv.out" 2>"$T/srv.err" &
	PID=$!
	i=0
	while [ $i -lt 100 ]; do
		port=$(sed -n 's|.*http://127\.0\.0\.1:\([0-9]*\)/.*|\1|p' "$T/srv.out" 2>/dev/null)
		if [ -n "$port" ]; then URL="http://127.0.0.1:$port"; return 0; fi
		kill -0 "$PID" 2>/dev/null || break
		sleep 0.1
		i=$((i + 1))
	done
	cat "$T/srv.err" >&2
	return 1
}

# stop SIGNAL: signals the server and waits for it; 0 if it exited 0.
stop() {
	kill -"$1" "$PID"
	wait "$PID"
	st=$?
	PID=""
	return $st
}

# req CODE CURL_ARGS...: the answer in $T/body; its status must be CODE.
req() {
	want=$1
	shift
	code=$(curl -s -o "$T/body" -w '%{http_code}' "$@")
	if [ "$code" = "$want" ]; then ok; else bad "status $code, expected $want: curl $*"; cat "$T/body" >&2; fi
}

# jerr CODE NEEDLE CURL_ARGS...: a one-line JSON error with NEEDLE.
jerr() {
	want=$1
	needle=$2
	shift 2
	req "$want" "$@"
	if [ "$(wc -l <"$T/body")" -eq 1 ] && $PY -c '
import json, sys
e = json.load(open(sys.argv[1]))["error"]
sys.exit(0 if sys.argv[2] in e else 1)' "$T/body" "$needle"; then ok; else
		bad "the answer to curl $* is not a one-line JSON error with '$needle':"; cat "$T/body" >&2; fi
}

if ! start; then bad "the server did not start"; finish; exit; fi
has "30 shapes of $DB on http://127.0.0.1:" "$T/srv.out"

# --- the answers are gsc-query's
for f in "$T/set/star-1.png" "$T/q.txt" "$T/q.png"; do
	"$Q" --db "$DB" --json --top 4 "$f" >"$T/want"
	req 200 -X POST --data-binary "@$f" "$URL/query?top=4&file=$f"
	if cmp -s "$T/want" "$T/body"; then ok; else bad "POST /query of $f differs from gsc-query --json:"; diff "$T/want" "$T/body" >&2; fi
done
"$Q" --db "$DB" --json "$T/q.png" >"$T/want"
req 200 -X POST --data-binary "@$T/q.png" "$URL/query"
sed "s|\"query\": \"$T/q.png\"|\"query\": \"body\"|" "$T/want" >"$T/want2"
if cmp -s "$T/want2" "$T/body"; then ok; else bad "POST /query without top differs"; diff "$T/want2" "$T/body" >&2; fi
# The request's Content-Type does not matter; a name with escapes is kept.
req 200 -X POST -H 'Content-Type: image/png' --data-binary "@$T/q.png" "$URL/query?top=2&file=a%20b%22c"
has '{"query": "a b\"c", "rerank": ' "$T/body"

# pairs=1: each hit with its correspondence, as gsc-match writes it.
req 200 -X POST --data-binary "@$T/q.png" "$URL/query?top=3&pairs=1"
if $PY - "$T/body" "$T/want" <<'EOF'; then ok; else bad "pairs=1 answer"; fi
import json, sys
a = json.load(open(sys.argv[1]))
w = json.load(open(sys.argv[2]))
assert [h["name"] for h in a["results"]] == [h["name"] for h in w["results"]][:3]
for h, hw in zip(a["results"], w["results"]):
    assert h["cost"] == hw["cost"]
    assert len(h["points"]) == 100, len(h["points"])
    assert 90 <= len(h["pairs"]) <= 100 and h["unmatched"] >= 0
    for p in h["pairs"]:
        assert len(p) == 4
        # the B end of a pair is one of the hit's points
        assert [p[2], p[3]] in h["points"], p
EOF

# --- the store changes under the server: a new shape is found at once;
# names with spaces, escapes and folders, percent-encoded in the path
mkdir -p "$T/new/sub"
"$G" hand --rotate 33 -o "$T/new/a b%.png" >/dev/null 2>&1
"$G" heart --rotate 12 -o "$T/new/sub/h?#.png" >/dev/null 2>&1
expect_exit 0 "$I" add --db "$DB" "$T/new"
req 200 -X POST --data-binary "@$T/new/a b%.png" "$URL/query?top=1"
has '"rank": 1, "name": "a b%.png"' "$T/body"
req 200 "$URL/shape/a%20b%25.png"
req 200 "$URL/shape/sub%2Fh%3F%23.png"
req 200 "$URL/shape/sub/h%3F%23.png"
jerr 404 "no stored shape named 'sub/h'" "$URL/shape/sub/h"
curl -s -o /dev/null "$URL/x%0Ay"
has "GET /x?y 404" "$T/srv.err"

# --- GET /shape/NAME and the page
req 200 "$URL/shape/star-2.png"
if head -c 8 "$T/body" | od -An -c | grep -q 'P   N   G'; then ok; else bad "/shape/star-2.png is not a PNG"; fi
ct=$(curl -s -o /dev/null -w '%{content_type}' "$URL/shape/star-2.png")
[ "$ct" = "image/png" ] && ok || bad "content type $ct"
req 200 "$URL/"
has '<input type="file"' "$T/body"
has '/query?top=' "$T/body"

# --- bad requests: a 4xx with a one-line JSON message, never a crash
jerr 404 "no stored shape named 'nothing.png'" "$URL/shape/nothing.png"
jerr 404 "no name" "$URL/shape/"
jerr 404 "no such path" "$URL/nope"
jerr 404 "no such path" -X POST --data-binary "@$T/q.png" "$URL/queries"
jerr 405 "only POST" "$URL/query"
jerr 405 "only POST" -X PUT --data-binary "@$T/q.png" "$URL/query"
jerr 405 "only GET" -X POST --data-binary "@$T/q.png" "$URL/"
jerr 405 "only GET" -X DELETE "$URL/shape/star-2.png"
jerr 400 "empty body" -X POST "$URL/query"
jerr 400 "top 'abc': expected an integer in 1..1000" -X POST --data-binary "@$T/q.png" "$URL/query?top=abc"
jerr 400 "top '0'" -X POST --data-binary "@$T/q.png" "$URL/query?top=0"
jerr 400 "top '1001'" -X POST --data-binary "@$T/q.png" "$URL/query?top=1001"
jerr 400 "top '-1'" -X POST --data-binary "@$T/q.png" "$URL/query?top=-1"
jerr 400 "pairs '2'" -X POST --data-binary "@$T/q.png" "$URL/query?pairs=2"
jerr 400 "unknown parameter 'k'" -X POST --data-binary "@$T/q.png" "$URL/query?k=3"
head -c 3000 /dev/urandom >"$T/noise.bin"
jerr 400 "neither an image (PNG, GIF, PGM, PBM) nor a text contour" -X POST --data-binary "@$T/noise.bin" "$URL/query"
printf 'hello\nworld\n' >"$T/words.txt"
jerr 400 "text contour (line 1: " -X POST --data-binary "@$T/words.txt" "$URL/query"
head -c 200 "$T/q.png" >"$T/cut.png"
jerr 400 "the request body: " -X POST --data-binary "@$T/cut.png" "$URL/query"
lacks "$T/tmp" "$T/body"
printf 'P1\n3 3\n0 0 0\n0 0 0\n0 0 0\n' >"$T/blank.pbm"
jerr 400 "the request body" -X POST --data-binary "@$T/blank.pbm" "$URL/query"
printf '0 0\n1 0\n' >"$T/two.txt"
jerr 400 "text contour" -X POST --data-binary "@$T/two.txt" "$URL/query"
if kill -0 "$PID" 2>/dev/null; then ok; else bad "the server died on bad requests"; fi
# Every request body was removed once answered.
n=$(find "$T/tmp" -type f | wc -l)
[ "$n" -eq 0 ] && ok || { bad "$n request files left in the temporary folder"; find "$T/tmp" >&2; }
stop TERM && ok || bad "SIGTERM: exit $st"

# --- too large a body: refused before it is read when announced (413),
# the connection closed when it comes chunked; the server goes on
if ! start --max-body 2000 --jobs 2; then bad "the server did not start"; finish; exit; fi
head -c 5000 /dev/zero >"$T/big.bin"
jerr 413 "the body has 5000 bytes, over the limit of 2000 (--max-body)" -X POST --data-binary "@$T/big.bin" "$URL/query"
if curl -s -o /dev/null -X POST -H 'Transfer-Encoding: chunked' --data-binary "@$T/big.bin" "$URL/query"; then
	bad "a chunked body over the limit was answered"; else ok; fi
printf '0 0\n10 0\n10 10\n0 10\n' >"$T/sq.txt"
req 200 -X POST -H 'Transfer-Encoding: chunked' --data-binary "@$T/sq.txt" "$URL/query?top=1"
has '"rank": 1' "$T/body"

# --- parallel clients, more than the handles (--jobs 2): each gets its answer
"$Q" --db "$DB" --json --top 5 "$T/q.png" >"$T/want"
"$Q" --db "$DB" --json --top 5 "$T/set/L-1.png" >"$T/wantL"
pids=""
for c in 1 2 3 4 5 6 7 8; do
	(for k in 1 2 3; do
		curl -s -X POST --data-binary "@$T/q.png" "$URL/query?top=5&file=$T/q.png" >"$T/par-$c-$k-q"
		curl -s -X POST --data-binary "@$T/set/L-1.png" "$URL/query?top=5&file=$T/set/L-1.png" >"$T/par-$c-$k-L"
		curl -s -o "$T/par-$c-$k-s" "$URL/shape/L-1.png"
	done) &
	pids="$pids $!"
done
for p in $pids; do wait "$p"; done
nbad=0
for c in 1 2 3 4 5 6 7 8; do
	for k in 1 2 3; do
		cmp -s "$T/want" "$T/par-$c-$k-q" || nbad=$((nbad + 1))
		cmp -s "$T/wantL" "$T/par-$c-$k-L" || nbad=$((nbad + 1))
		head -c 4 "$T/par-$c-$k-s" | grep -q PNG || nbad=$((nbad + 1))
	done
done
[ "$nbad" -eq 0 ] && ok || bad "$nbad of 72 parallel answers wrong"

# --- the port taken: a second server fails with a message
expect_error 1 "cannot listen on 127.0.0.1:$port" "$S" --db "$DB" --port "$port"
if stop INT; then ok; else bad "SIGINT: exit $st"; fi
has "SIGINT, stopping" "$T/srv.err"
n=$(find "$T/tmp" -mindepth 1 | wc -l)
[ "$n" -eq 0 ] && ok || { bad "the temporary folder is left"; find "$T/tmp" >&2; }

# A request in progress when SIGTERM comes (its body still coming, slowly)
# is answered before the exit; a new connection is refused meanwhile.
if ! start --exact; then bad "the server did not start"; finish; exit; fi
"$Q" --db "$DB" --json --top 30 --exact "$T/q.txt" >"$T/want"
# q.txt has about 68 kB: 1.7 s at 40 kB/s.
curl -s --limit-rate 40000 -X POST --data-binary "@$T/q.txt" \
	"$URL/query?top=30&file=$T/q.txt" >"$T/late" &
cpid=$!
# Its headers are in once the server has made the body's file.
i=0
while [ $i -lt 100 ] && ! ls "$T"/tmp/gsc-serve-*/body-* >/dev/null 2>&1; do
	sleep 0.1
	i=$((i + 1))
done
kill -TERM "$PID"
i=0
while [ $i -lt 10 ] && curl -s -o /dev/null "$URL/"; do
	sleep 0.1
	i=$((i + 1))
done
[ $i -lt 10 ] && ok || bad "new connections were still taken 1 s after SIGTERM"
wait "$PID" && ok || bad "SIGTERM during a request: exit $?"
PID=""
wait "$cpid"
if cmp -s "$T/want" "$T/late"; then ok; else bad "the request in progress at SIGTERM was not answered whole"; cat "$T/late" >&2; fi

finish
