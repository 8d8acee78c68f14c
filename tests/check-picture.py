#!/usr/bin/env python3
"""check-picture.py: checks the correspondence picture of gsc-match against
its --json output.  The SVG must be a standalone XML document with one
<line> per pair of the JSON (the occluded ones marked as such), <text>
elements holding the cost to three significant digits and both names, and
the PNG (the same layout rendered by cairo) the SVG's size, wider than tall.
Usage: check-picture.py JSON SVG PNG [--names-text]
Prints one line per failed check; exit 1 if any failed."""
import json
import struct
import sys
import xml.etree.ElementTree as ET

NS = "{http://www.w3.org/2000/svg}"


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(path + ": not a PNG")
    return struct.unpack(">II", head[16:24])


def main(argv):
    js, svg, png = argv[1:4]
    fails = []
    try:
        with open(js, encoding="utf-8", errors="surrogateescape") as f:
            d = json.load(f)
    except ValueError as e:
        print("%s: not the JSON of gsc-match: %s" % (js, e))
        return 1
    try:
        root = ET.parse(svg).getroot()
    except ET.ParseError as e:
        print("%s: not XML: %s" % (svg, e))
        return 1
    if root.tag != NS + "svg":
        fails.append("root element is %s, not svg" % root.tag)
    lines = list(root.iter(NS + "line"))
    if len(lines) != len(d["pairs"]):
        fails.append("%d <line> elements for %d pairs" % (len(lines), len(d["pairs"])))
    occ = [l for l in lines if "occluded" in l.get("class", "").split()]
    if len(occ) != d["unmatched"]:
        fails.append("%d occluded lines, the JSON says %d unmatched" % (len(occ), d["unmatched"]))
    for l in lines:
        if "pair" not in l.get("class", "").split() or l.get("data-a") is None:
            fails.append("a <line> without class pair and data-a: %s" % l.attrib)
            break
    texts = ["".join(t.itertext()) for t in root.iter(NS + "text")]
    if not any(("cost %s" % format(d["cost"], ".3g")) in t for t in texts):
        fails.append("no <text> with 'cost %s': %s" % (format(d["cost"], ".3g"), texts))
    # A name too long for its line is wrapped over several <text>s (at a
    # break, nothing left out), so look in their concatenation.
    joined = "".join(texts)
    for k in ("a", "b"):
        name = d[k].encode("utf-8", "surrogateescape").decode("utf-8", "replace")
        if name not in joined:
            fails.append("the name %r is in no <text>: %s" % (name, texts))
    w, h = png_size(png)
    sw, sh = float(root.get("width")), float(root.get("height"))
    if (w, h) != (round(sw), round(sh)):
        fails.append("PNG %dx%d, SVG %sx%s: not one layout" % (w, h, sw, sh))
    if not w > 1.3 * h:
        fails.append("PNG %dx%d: side by side should be wider than tall" % (w, h))
    for f in fails:
        print("%s: %s" % (svg, f))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
