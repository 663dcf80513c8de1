"""Memory of each process over a match: datcos-server (embedded router) and
N datcos-agent processes in the match scenario on loopback, in real time.
Each process's resident memory (VmRSS) is read every 10 s; the table gives
it after the first minute, at the end, its peak, and the growth between
the two per hour.

    python3 scripts/bench/memory.py --bin target/release [--robots 5] [--minutes 60]
"""

import argparse
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from processes import free_port, rss_mib


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True)
    parser.add_argument("--robots", type=int, default=5)
    parser.add_argument("--minutes", type=float, default=60)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="datcos-memory-"))
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs = {"datcos-server": subprocess.Popen(
        [f"{args.bin}/datcos-server", "--http", "127.0.0.1:0", "--zenoh-listen", endpoint,
         "--record-dir", str(work / "recordings"), "--state-dir", str(work / "state")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)}
    time.sleep(1)
    for i in range(1, args.robots + 1):
        procs[f"datcos-agent r{i}"] = subprocess.Popen(
            [f"{args.bin}/datcos-agent", "--robot", f"r{i}", "--connect", endpoint,
             "--state-dir", str(work / f"agent-r{i}"), "--seed", str(i)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples = {name: [] for name in procs}
    start = time.monotonic()
    try:
        while (elapsed := time.monotonic() - start) < args.minutes * 60:
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise SystemExit(f"{name} exited with {proc.returncode}")
                samples[name].append((elapsed, rss_mib(proc.pid)))
            time.sleep(10)
    finally:
        for proc in procs.values():
            proc.send_signal(signal.SIGTERM)
        for proc in procs.values():
            proc.wait(timeout=30)
    recorded = sum(f.stat().st_size for f in (work / "recordings").glob("*.mcap"))
    print(f"{args.robots} robots, {args.minutes:g} min; {recorded / 2**20:.0f} MiB recorded\n")
    print("| process | RSS after 1 min, MiB | at the end | peak | growth, MiB per hour |")
    print("|---|---|---|---|---|")
    for name, series in samples.items():
        settled = next((m for t, m in series if t >= 60), series[0][1])
        t_end, end = series[-1]
        hours = max(t_end - 60, 1) / 3600
        peak = max(m for _, m in series)
        print(f"| {name} | {settled:.1f} | {end:.1f} | {peak:.1f} | {(end - settled) / hours:+.1f} |")
    with open(work / "rss.csv", "w") as f:
        f.write("process,seconds,rss_mib\n")
        for name, series in samples.items():
            f.writelines(f"{name},{t:.0f},{m:.2f}\n" for t, m in series)
    print(f"\nevery sample: {work / 'rss.csv'}")


if __name__ == "__main__":
    main()
