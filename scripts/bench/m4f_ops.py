#!/usr/bin/env python3
"""The per-sample code as the Cortex-M4F runs it: builds datcos-core no_std
for thumbv7em-none-eabihf to assembly and counts, per step function, its
instructions, its single-precision FPU instructions (one cycle each but
VDIV and VSQRT, 14) and its calls into the soft-float routines that f64
arithmetic becomes on a single-precision FPU (__aeabi_dadd and the like,
tens to hundreds of cycles each). Static counts, from the code; what a
sample executes is in BENCHMARKS.md.

    scripts/bench/m4f_ops.py
"""

import collections
import glob
import json
import os
import re
import subprocess
import sys

TARGET = "thumbv7em-none-eabihf"
# What the pipeline's sample runs: its stages' finite-input steps where
# they have one (the checked `step` only wraps them). Mangled with each
# name's length, so `9EventBank` is not `14RobotEventBank`.
STEPS = ["13WheelPipeline9step_into", "12SlipObserver11step_finite",
         "9EventBank4step", "18TractionController4step", "13FixedTraceRls11step_finite",
         "20OptimalSlipEstimator11step_finite", "19DisturbanceObserver11step_finite"]
FPU = re.compile(r"v(add|sub|mul|div|sqrt|fma|fms|mla|mls|neg|abs|cmp|cmpe|cvt|sel|maxnm|minnm)\.")


def main() -> None:
    env = dict(os.environ, CARGO_PROFILE_RELEASE_LTO="off")
    # Wherever cargo builds (CARGO_TARGET_DIR, scripts/target-dir.sh, or ./target).
    metadata = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"],
                              check=True, capture_output=True, text=True, env=env).stdout
    target_dir = json.loads(metadata)["target_directory"]
    subprocess.run(["cargo", "rustc", "-q", "--locked", "-p", "datcos-core", "--no-default-features",
                    "--target", TARGET, "--release", "--lib", "--", "--emit=asm",
                    "-C", "codegen-units=1"], check=True, env=env)
    paths = sorted(glob.glob(f"{target_dir}/{TARGET}/release/deps/datcos_core-*.s"),
                   key=os.path.getmtime)
    if not paths:
        sys.exit("no assembly was written")
    functions: dict[str, list[str]] = collections.OrderedDict()
    current = None
    for line in open(paths[-1], encoding="utf-8"):
        label = re.match(r"^(_\S+):\s*$", line)
        if label:
            current = label.group(1)
            functions[current] = []
        elif current and line.startswith("\t") and not line.strip().startswith((".", "@")):
            functions[current].append(line.strip())
    print("| function | instructions | FPU (f32) | of them VDIV/VSQRT | soft-float (f64) calls |")
    print("|---|---|---|---|---|")
    for step in STEPS:
        shown = re.sub(r"^\d+(\w+?)\d+(step\w*)$", r"\1::\2", step)
        name = next((k for k in functions if step in k), None)
        if name is None:
            print(f"| {shown} | inlined into WheelPipeline::step_into | | | |")
            continue
        body = functions[name]
        fpu = [i for i in body if FPU.match(i)]
        slow = [i for i in fpu if i.startswith(("vdiv", "vsqrt"))]
        soft = collections.Counter(i.split()[1] for i in body
                                   if i.startswith("bl") and "__aeabi_" in i and ("d" in i.split("_")[-1] or "2d" in i))
        soft_text = ", ".join(f"{k.replace('__aeabi_', '')} {v}" for k, v in sorted(soft.items())) or "none"
        print(f"| {shown} | {len(body)} | {len(fpu)} | {len(slow)} | {soft_text} |")


if __name__ == "__main__":
    main()
