"""Memory of each process over a match: datcos-server (embedded router,
recording rotated by age) and N datcos-agent processes in the match scenario
on loopback, in real time. Each process's resident memory (VmRSS) is read
every 10 s; the table gives it after the first minute, after the first
rotation, at the end, its peak, and the growth per hour after the first
rotation (a least-squares slope, so one sample's noise does not count).

    python3 scripts/bench/memory.py --bin target/release [--robots 5] [--minutes 60]
        [--rotate-minutes 10] [--event-buffer N]

Binaries built with the `dhat-heap` feature leave a heap profile in each
process's working directory at exit; the script then lists, per process,
the allocation sites that held the most at the heap's peak (`dhat_top.py`).
"""

import argparse
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from dhat_top import top_sites
from processes import free_port, rss_mib


def slope_per_hour(series):
    """Least-squares slope of (seconds, MiB) points, MiB per hour."""
    n = len(series)
    if n < 2:
        return 0.0
    mean_t = sum(t for t, _ in series) / n
    mean_m = sum(m for _, m in series) / n
    var = sum((t - mean_t) ** 2 for t, _ in series)
    cov = sum((t - mean_t) * (m - mean_m) for t, m in series)
    return cov / var * 3600 if var else 0.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True)
    parser.add_argument("--robots", type=int, default=5)
    parser.add_argument("--minutes", type=float, default=60)
    parser.add_argument("--rotate-minutes", type=float, default=10)
    parser.add_argument("--event-buffer", type=int, help="events each agent keeps (its default if absent)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="datcos-memory-"))
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    dirs = {}

    def start(name, argv):
        dirs[name] = work / name.replace(" ", "-")
        dirs[name].mkdir()
        return subprocess.Popen(argv, cwd=dirs[name], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    procs = {"datcos-server": start("datcos-server", [
        f"{args.bin}/datcos-server", "--http", "127.0.0.1:0", "--zenoh-listen", endpoint,
        "--record-dir", str(work / "recordings"), "--state-dir", str(work / "state"),
        "--record-max-minutes", str(args.rotate_minutes)])}
    time.sleep(1)
    buffer = ["--event-buffer", str(args.event_buffer)] if args.event_buffer else []
    for i in range(1, args.robots + 1):
        procs[f"datcos-agent r{i}"] = start(f"datcos-agent r{i}", [
            f"{args.bin}/datcos-agent", "--robot", f"r{i}", "--connect", endpoint,
            "--state-dir", str(work / f"agent-r{i}-state"), "--seed", str(i), *buffer])
    samples = {name: [] for name in procs}
    start_t = time.monotonic()
    try:
        while (elapsed := time.monotonic() - start_t) < args.minutes * 60:
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise SystemExit(f"{name} exited with {proc.returncode}")
                samples[name].append((elapsed, rss_mib(proc.pid)))
            time.sleep(10)
    finally:
        for proc in procs.values():
            proc.send_signal(signal.SIGTERM)
        for proc in procs.values():
            # A heap-profiled process writes its profile at exit: give it time.
            proc.wait(timeout=300)
    files = sorted((work / "recordings").glob("*.mcap"))
    recorded = sum(f.stat().st_size for f in files)
    print(f"{args.robots} robots, {args.minutes:g} min, a new recording every {args.rotate_minutes:g} min"
          f" ({len(files)} files, {recorded / 2**20:.0f} MiB)"
          + (f", {args.event_buffer} events kept by each agent" if args.event_buffer else "") + "\n")
    rotated = (args.rotate_minutes + 1) * 60
    # The kept events and an agent's buffer fill over the first half of a
    # long enough run: the second half is where memory should be flat.
    half = args.minutes * 30
    print("| process | RSS after 1 min, MiB | after the first rotation | at the end | peak"
          " | growth after the first rotation, MiB per hour | growth over the second half |")
    print("|---|---|---|---|---|---|---|")
    for name, series in samples.items():
        at = lambda t0: next((m for t, m in series if t >= t0), series[-1][1])  # noqa: E731
        peak = max(m for _, m in series)
        after = [(t, m) for t, m in series if t >= rotated] or series
        second_half = [(t, m) for t, m in series if t >= half] or series
        print(f"| {name} | {at(60):.1f} | {at(rotated):.1f} | {series[-1][1]:.1f} | {peak:.1f}"
              f" | {slope_per_hour(after):+.1f} | {slope_per_hour(second_half):+.2f} |")
    with open(work / "rss.csv", "w") as f:
        f.write("process,seconds,rss_mib\n")
        for name, series in samples.items():
            f.writelines(f"{name},{t:.0f},{m:.2f}\n" for t, m in series)
    print(f"\nevery sample: {work / 'rss.csv'}")
    for name, folder in dirs.items():
        profile = folder / "dhat-heap.json"
        if profile.exists():
            print(f"\n### {name}: the heap at its peak, by allocation site (dhat)\n")
            print(top_sites(profile))


if __name__ == "__main__":
    main()
