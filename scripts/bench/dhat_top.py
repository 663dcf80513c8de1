"""The allocation sites of a dhat heap profile (dhat-heap.json, written by a
build with the `dhat-heap` feature) that held the most at the heap's peak,
each named by its innermost frame in datcos code (else the innermost frame
outside the allocator and the standard library).

    python3 scripts/bench/dhat_top.py dhat-heap.json [--sites 12]
"""

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

# Frames of the allocator and the containers, not the code that asked.
PLUMBING = re.compile(r"^(<)?(alloc|core|std|dhat|hashbrown|bytes|smallvec|serde_json::ser|serde::)|\[root\]")
FRAME = re.compile(r"^0x[0-9a-f]+: (?P<fn>.+?)(?: \((?P<file>[^)]*)\))?$")


def frame_name(text):
    found = FRAME.match(text)
    if not found:
        return text
    fn = re.sub(r"::h[0-9a-f]{16}$", "", found["fn"])
    where = found["file"] or ""
    where = re.sub(r"^.*/(src|benches|tests)/", r"\1/", where)
    return f"{fn} ({where})" if where else fn


def owner(frames, table):
    names = [table[i] for i in frames]
    for text in names:
        if "datcos_" in text:
            return frame_name(text)
    for text in names:
        body = FRAME.match(text)
        if body and not PLUMBING.match(body["fn"]):
            return frame_name(text)
    return frame_name(names[-1]) if names else "?"


def top_sites(path, sites=12):
    profile = json.loads(Path(path).read_text())
    table = profile["ftbl"]
    at_peak = defaultdict(lambda: [0, 0, 0])  # owner -> [bytes, blocks, bytes ever allocated]
    for point in profile["pps"]:
        entry = at_peak[owner(point["fs"], table)]
        entry[0] += point["gb"]
        entry[1] += point["gbk"]
        entry[2] += point["tb"]
    total = sum(e[0] for e in at_peak.values())
    lines = [f"heap at its peak: {total / 2**20:.1f} MiB in {sum(e[1] for e in at_peak.values()):,} blocks",
             "", "| allocated by | MiB at the peak | blocks | MiB ever allocated |", "|---|---|---|---|"]
    for name, (size, blocks, ever) in sorted(at_peak.items(), key=lambda kv: -kv[1][0])[:sites]:
        lines.append(f"| `{name}` | {size / 2**20:.2f} | {blocks:,} | {ever / 2**20:.0f} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("profile")
    parser.add_argument("--sites", type=int, default=12)
    args = parser.parse_args()
    print(top_sites(args.profile, args.sites))


if __name__ == "__main__":
    main()
