#!/usr/bin/env python3
"""Where a wheel sample's instructions go: callgrind over 21 and 1 seconds
of the benchmark trace, the difference per sample (set-up and start cancel
out), each instruction charged to the source line it came from. Prints the
total by source file, then the costliest lines.

    scripts/bench/callgrind_lines.py PER_SAMPLE_BINARY [LINES]

Inlined code is charged to its own file: a stage's share is its files',
the standard library's float helpers and `math.rs` are counted apart.
"""

import collections
import re
import subprocess
import sys
import tempfile

LONG, SHORT = 21, 1


def per_line(binary: str, seconds: int) -> collections.Counter:
    with tempfile.NamedTemporaryFile(suffix=".callgrind") as out:
        subprocess.run(["valgrind", "--tool=callgrind", "--dump-instr=yes",
                        f"--callgrind-out-file={out.name}", binary, "pipeline", str(seconds)],
                       check=True, capture_output=True)
        annotated = subprocess.run(["callgrind_annotate", "--auto=yes", "--show-percs=no",
                                    "--context=0", out.name],
                                   check=True, capture_output=True, text=True).stdout
    counts: collections.Counter = collections.Counter()
    source = None
    for line in annotated.splitlines():
        header = re.match(r"-- Auto-annotated source: (.*)", line)
        if header:
            source = "/".join(header.group(1).split("/")[-2:])
            continue
        row = re.match(r"^\s*([0-9][0-9,]*)\s+(.*)$", line)
        # "=>" rows are a call's inclusive cost, counted where it is spent;
        # the closing summary is no source line.
        if source and row and "=>" not in line and "events annotated" not in line:
            counts[(source, row.group(2).strip()[:100])] += int(row.group(1).replace(",", ""))
    return counts


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    binary = sys.argv[1]
    shown = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    long, short = per_line(binary, LONG), per_line(binary, SHORT)
    samples = (LONG - SHORT) * 1000
    lines = {key: (long[key] - short.get(key, 0)) / samples for key in long}
    by_file: collections.Counter = collections.Counter()
    for (source, _), cost in lines.items():
        by_file[source] += cost
    print(f"per sample: {sum(lines.values()):.0f} instructions")
    print("\n| file | instructions per sample |\n|---|---|")
    for source, cost in by_file.most_common():
        if cost >= 1.0:
            print(f"| {source} | {cost:.0f} |")
    print("\n| instructions | file | line |\n|---|---|---|")
    for (source, text), cost in sorted(lines.items(), key=lambda item: -item[1])[:shown]:
        print(f"| {cost:.1f} | {source} | `{text}` |")


if __name__ == "__main__":
    main()
