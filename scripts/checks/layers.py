#!/usr/bin/env python3
"""The workspace's crates depend on each other only along the data flow
(ARCHITECTURE.md, Layers): no arrow against it. Reads `cargo metadata`."""
import json
import subprocess
import sys

# Each crate's allowed normal dependencies among ours; dev-only crates apart.
ALLOWED = {
    "datcos-core": set(),
    "datcos-sim": {"datcos-core"},
    "datcos-net": set(),
    "datcos-lab": {"datcos-core", "datcos-sim"},
    "datcos-testkit": {"datcos-net"},
    "datcos-agent": {"datcos-core", "datcos-sim", "datcos-net", "datcos-lab"},
    "datcos-server": {"datcos-core", "datcos-sim", "datcos-net"},
}
# Allowed only as optional, behind a feature.
OPTIONAL = {"datcos-server": {"datcos-agent"}}
DEV_ONLY = {"datcos-testkit"}

meta = json.loads(subprocess.run(
    ["cargo", "metadata", "--format-version", "1", "--no-deps", "--locked"],
    check=True, capture_output=True, text=True).stdout)
problems = []
for package in meta["packages"]:
    name = package["name"]
    if name not in ALLOWED:
        problems.append(f"{name}: not in the layer table")
        continue
    for dep in package["dependencies"]:
        ours = dep["name"]
        if not ours.startswith("datcos-"):
            continue
        if dep["kind"] == "dev":
            if ours not in DEV_ONLY and ours not in ALLOWED[name]:
                problems.append(f"{name} -> {ours} (dev): against the flow")
            continue
        if ours in DEV_ONLY:
            problems.append(f"{name} -> {ours}: a dev-only crate as a dependency")
        elif ours in OPTIONAL.get(name, set()):
            if not dep["optional"]:
                problems.append(f"{name} -> {ours}: must be optional")
        elif ours not in ALLOWED[name]:
            problems.append(f"{name} -> {ours}: against the flow")
if problems:
    print("\n".join(problems))
    sys.exit(1)
print(f"{len(meta['packages'])} crates: every dependency along the flow")
