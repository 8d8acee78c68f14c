#!/bin/sh
# test-cli.sh: the commands end to end: outputs, pictures and every error
# path (one line on stderr naming the file, a non-zero exit, no crash).
# Usage: test-cli.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
S=${2:?source dir}
M="$B/cli/gsc-match"
G="$B/cli/gsc-gen"
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-cli-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "$S/tests/cli-lib.sh"

# --- help and usage
expect_exit 0 "$M" --help
for o in --json --png --svg --invert --descriptor --preset --points --w \
	--threshold --cprime --tau --bins --nbins --form --matching --anchors \
	--c1 --c2 --penalty --symmetric --mirror --sc-distance --sc-nodes \
	--thickness --thickness-weight --spectrum-weight --pooling; do
	if grep -q -- "$o" "$T/out"; then ok; else bad "--help does not list $o"; fi
done
expect_error 2 "expected two shapes" "$M" gen:L
expect_error 2 "unknown or incomplete option" "$M" --frobnicate gen:L gen:L
expect_error 2 "points" "$M" --points 5 gen:L gen:L
expect_error 2 "--w '9': expected an integer in 3..5" "$M" --w 9 gen:L gen:L
expect_error 2 "--points 'abc'" "$M" --points abc gen:L gen:L
expect_error 2 "--descriptor 'foo'" "$M" --descriptor foo gen:L gen:L
expect_error 2 "--sc-distance 'geodesic': expected euclid, inner or both" "$M" --sc-distance geodesic gen:L gen:L
expect_error 2 "--sc-nodes '300': expected an integer in 8..256" "$M" --sc-nodes 300 gen:L gen:L
expect_error 2 "--thickness 'thin': expected on or off" "$M" --thickness thin gen:L gen:L
expect_error 2 "--thickness-weight" "$M" --thickness-weight -1 gen:L gen:L
expect_error 2 "--spectrum-weight" "$M" --spectrum-weight -1 gen:L gen:L
expect_error 2 "--pooling 'mean': expected spectral or quantiles" "$M" --pooling mean gen:L gen:L
expect_exit 0 "$G" --help

# --- generated shapes, images and the outputs
expect_exit 0 "$G" L -o "$T/L.png"
expect_exit 0 "$G" L-bent --rotate 30 --scale 1.2 -o "$T/Lb.png"
expect_exit 0 "$M" "$T/L.png" "$T/Lb.png"
if grep -Eq '^[0-9.e+-]+$' "$T/out"; then ok; else bad "cost is not a number: $(cat "$T/out")"; fi
expect_exit 0 "$M" "$T/L.png" "$T/L.png"
if [ "$(cat "$T/out")" = "0" ]; then ok; else bad "self cost $(cat "$T/out"), expected 0"; fi
expect_exit 0 "$M" --json --png "$T/m.png" --svg "$T/m.svg" "$T/L.png" gen:L-bent,rot=30
for k in '"a": ' '"b": "gen:L-bent,rot=30"' '"descriptor": "gsc+sc"' '"cost": ' '"pairs": [[' '"unmatched": '; do
	if grep -qF -- "$k" "$T/out"; then ok; else bad "json lacks $k"; fi
done
# Every point of A has a pair; the ones the order-preserving default found
# occluded are counted.
n=$(grep -o '\], \[' "$T/out" | wc -l)
u=$(sed 's/.*"unmatched": \([0-9]*\)}/\1/' "$T/out")
if [ "$n" -eq 99 ] && [ "$u" -lt 20 ]; then ok; else bad "json has $((n + 1)) pairs and $u unmatched"; fi
# Best match and the anchors of section 3.2 match every point.
expect_exit 0 "$M" --json --matching anchor "$T/L.png" "$T/Lb.png"
n=$(grep -o '\], \[' "$T/out" | wc -l)
if [ "$n" -eq 99 ] && grep -qF '"unmatched": 0}' "$T/out"; then ok; else bad "anchor json has $((n + 1)) pairs, expected 100"; fi
if [ "$(head -c 8 "$T/m.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; then ok; else bad "m.png is not a PNG"; fi
if grep -q '<svg' "$T/m.svg"; then ok; else bad "m.svg is not an SVG"; fi
# The pictures against the JSON (tests/check-picture.py): the SVG parses,
# one <line> per pair, the cost to 3 digits and both names as <text>, the
# PNG the same size and side by side; also for names that XML must escape
# or that are not UTF-8, and for the anchor matching (no occluded point).
if command -v python3 >/dev/null; then
	pic() {
		expect_exit 0 "$M" --json --png "$T/p.png" --svg "$T/p.svg" "$@"
		if python3 "$S/tests/check-picture.py" "$T/out" "$T/p.svg" "$T/p.png" >"$T/pic"; then ok; else
			bad "picture of $*:"; cat "$T/pic" >&2; fi
	}
	pic "$T/L.png" gen:L-bent,rot=30
	u=$(sed 's/.*"unmatched": \([0-9]*\)}/\1/' "$T/out")
	n=$(grep -c 'class="pair occluded"' "$T/p.svg")
	if [ "$u" -gt 0 ] && [ "$n" -eq "$u" ]; then ok; else bad "$n occluded lines for $u unmatched (expected some)"; fi
	has 'stroke-dasharray' "$T/p.svg"
	pic --matching anchor "$T/L.png" "$T/Lb.png"
	odd="$T/a&b <\"c\"> $(printf '\377').png"
	cp "$T/L.png" "$odd"
	pic "$odd" "$T/Lb.png"
	has '&amp;b &lt;&quot;c&quot;&gt;' "$T/p.svg"
	# B's mirror image matched: B is drawn as matched, and says so.
	"$G" hand-bent --rotate 20 -o "$T/hb.png" --contour "$T/hb.txt" >/dev/null
	grep -v '^#' "$T/hb.txt" | awk '{ print 600 - $1, $2 }' >"$T/hbm.txt"
	pic --mirror gen:hand "$T/hbm.txt"
	has 'hbm.txt (mirrored, as matched)' "$T/p.svg"
else
	echo "SKIP: no python3, the picture checks did not run" >&2
fi
for d in sc cmap; do
	expect_exit 0 "$M" --descriptor $d --json "$T/L.png" "$T/Lb.png"
	if grep -qF "\"descriptor\": \"$d\"" "$T/out"; then ok; else bad "json descriptor $d"; fi
done
expect_exit 0 "$M" --preset paper "$T/L.png" "$T/Lb.png"
# The shape-context distance: the default is both; --descriptor sc is
# Belongie's (Euclidean) unless --sc-distance says otherwise, in either
# order.
cost() { "$M" "$@" "$T/L.png" "$T/Lb.png" 2>/dev/null; }
same() { if [ "$1" = "$2" ]; then ok; else bad "$3: $1 vs $2"; fi; }
differ() { if [ "$1" != "$2" ]; then ok; else bad "$3: both $1"; fi; }
same "$(cost)" "$(cost --sc-distance both)" "default vs both"
differ "$(cost)" "$(cost --sc-distance euclid)" "default vs euclid"
same "$(cost --descriptor sc)" "$(cost --descriptor sc --sc-distance euclid)" "sc vs sc euclid"
same "$(cost --sc-distance inner --descriptor sc)" "$(cost --descriptor sc --sc-distance inner)" "option order"
differ "$(cost --descriptor sc)" "$(cost --descriptor sc --sc-distance inner)" "sc vs inner sc"
same "$(cost --descriptor gsc)" "$(cost --descriptor gsc --sc-distance inner)" "gsc has no shape context"
same "$(cost)" "$(cost --sc-nodes 64)" "default nodes"
differ "$(cost)" "$(cost --sc-nodes 256)" "nodes change the inner distances"
same "$(cost --sc-distance euclid)" "$(cost --sc-distance euclid --sc-nodes 8)" "no nodes without inner distances"
# The thickness channels: on by default; at weight 0 the cost is that of
# descriptors without them; gsc alone has none.
same "$(cost)" "$(cost --thickness on --thickness-weight 0.25)" "default thickness"
differ "$(cost)" "$(cost --thickness off)" "thickness changes the cost"
same "$(cost --thickness off)" "$(cost --thickness-weight 0)" "weight 0 is off"
same "$(cost --descriptor gsc)" "$(cost --descriptor gsc --thickness off)" "gsc has no thickness"
# The spectrum's factor: on by default (weight 0.25), a factor above one on
# two different shapes; gsc alone has no shape context, hence no spectrum.
same "$(cost)" "$(cost --spectrum-weight 0.25)" "default spectrum weight"
sw0=$(cost --spectrum-weight 0)
if awk -v a="$(cost)" -v b="$sw0" 'BEGIN { exit !(a > b && b > 0) }'; then ok; else
	bad "spectrum factor: $(cost) not above $sw0"; fi
same "$(cost --descriptor gsc)" "$(cost --descriptor gsc --spectrum-weight 0)" "gsc has no spectrum"
expect_exit 0 "$M" --points 0 "$T/L.png" "$T/Lb.png"
# Pairs are in each image's own pixel coordinates: a shape drawn at the
# right of a wide canvas has large x.
expect_exit 0 "$G" circle --size 400x200 --center 300,100 --scale 0.5 -o "$T/c.png"
expect_exit 0 "$M" --json "$T/c.png" "$T/c.png"
x=$(sed 's/.*"pairs": \[\[\([0-9.]*\),.*/\1/' "$T/out")
if awk -v x="$x" 'BEGIN { exit !(x > 260 && x < 340) }'; then ok; else bad "first pair x = $x, expected about 300"; fi
# A text contour.
printf '0 0\n0 40\n40 40\n40 20\n20 20\n20 0\n' >"$T/l.txt"
expect_exit 0 "$M" "$T/l.txt" "$T/L.png"

# --- bad input
expect_error 1 "$T/missing.png" "$M" "$T/missing.png" "$T/L.png"
printf 'hello, not an image\n' >"$T/text.png"
expect_error 1 "$T/text.png" "$M" "$T/text.png" "$T/L.png"
: >"$T/empty.png"
expect_error 1 "$T/empty.png" "$M" "$T/L.png" "$T/empty.png"
head -c 300 "$T/L.png" >"$T/trunc.png"
expect_error 1 "$T/trunc.png" "$M" "$T/trunc.png" "$T/L.png"
mkdir "$T/dir.png"
expect_error 1 "$T/dir.png" "$M" "$T/dir.png" "$T/L.png"
# A uniform image: no shape.
{ printf 'P5\n16 16\n255\n'; head -c 256 /dev/zero; } >"$T/black.pgm"
expect_error 1 "empty" "$M" "$T/black.pgm" "$T/L.png"
# Inverted, the same image is all foreground.
expect_error 1 "all foreground" "$M" --invert "$T/black.pgm" "$T/black.pgm"
# A dark gray scan (a square at 40 on 100): all dark at 128, found by Otsu.
awk 'BEGIN { printf "P5\n24 24\n255\n"; for (y = 0; y < 24; y++) for (x = 0; x < 24; x++)
	printf "%c", (x >= 6 && x < 18 && y >= 6 && y < 18) ? 40 : 100 }' >"$T/scan.pgm"
expect_error 1 "$T/scan.pgm: empty mask" "$M" "$T/scan.pgm" "$T/scan.pgm"
expect_exit 0 "$M" --binarise otsu "$T/scan.pgm" "$T/scan.pgm"
if [ "$(cat "$T/out")" = "0" ]; then ok; else bad "otsu self cost $(cat "$T/out"), expected 0"; fi
expect_error 2 "--binarise 'mean': expected border or otsu" "$M" --binarise mean gen:L gen:L
expect_exit 0 "$M" --help
has "--binarise border|otsu" "$T/out"
# The formats of the fuzz seeds, through the command (the same 16 x 12 shape).
C="$S/tests/fuzz/corpus/image"
for f in gray.jpg cmyk-progressive.jpg lzw.tif tiled-be.tif alpha-lossless.webp mono.bmp; do
	expect_exit 0 "$M" "$C/$f" "$C/gray.jpg"
done
# A shape of one pixel is too small to sample.
{ printf 'P5\n5 5\n255\n'; head -c 12 /dev/zero; printf '\377'; head -c 12 /dev/zero; } >"$T/dot.pgm"
expect_error 1 "dot.pgm" "$M" "$T/dot.pgm" "$T/L.png"
printf '0 0\n1 1\n' >"$T/two.txt"
expect_error 1 "two.txt" "$M" "$T/two.txt" "$T/L.png"
expect_error 1 "unknown shape" "$M" gen:nosuchshape gen:L
expect_error 1 "cannot" "$M" --png "$T/nodir/x.png" gen:L gen:L

finish
