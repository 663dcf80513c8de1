"""What one coach machine holds: datcos-server (embedded router, Foxglove
endpoint on) with N robots' traffic at default rates (`datcos-agent load`,
one Zenoh session per robot), a dashboard's live stream and a Foxglove
client connected, both reading all they are sent. For each N the server's
CPU (share of one core, from /proc over the window) and resident memory
are read after a warm-up; the table gives them, per robot, and what the
two clients received.

    python3 scripts/bench/league.py --bin $CARGO_TARGET_DIR/release [--robots 5,20,50] [--seconds 60] [--runs 1]

With `--runs N` every count is measured N times, the counts taking turns,
and the table gives each figure's median with the CPU's range.

Needs the `websockets` package (the test command's venv has it).
"""

import argparse
import asyncio
import json
import statistics
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import websockets

from processes import cpu_s, free_port, rss_mib, stop, wait_http


def received_total(http):
    text = urllib.request.urlopen(f"http://{http}/metrics", timeout=5).read().decode()
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines()
               if line.startswith("datcos_messages_received_total{"))


async def dashboard(http, counts, done):
    """The dashboard's stream: every type, wheel state at its default rate."""
    async with websockets.connect(f"ws://{http}/api/v1/live", max_size=None) as ws:
        while not done.is_set():
            try:
                await asyncio.wait_for(ws.recv(), 0.5)
                counts["dashboard"] += 1
            except asyncio.TimeoutError:
                pass


async def foxglove(address, counts, done):
    """A Foxglove client subscribed to every channel as it is advertised."""
    async with websockets.connect(f"ws://{address}", subprotocols=["foxglove.sdk.v1"],
                                  max_size=None) as ws:
        next_id = 0
        while not done.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.5)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, bytes):
                counts["foxglove"] += 1
                continue
            message = json.loads(frame)
            if message.get("op") == "advertise":
                subscriptions = []
                for channel in message["channels"]:
                    next_id += 1
                    subscriptions.append({"id": next_id, "channelId": channel["id"]})
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))


async def measure(args, robots, work):
    http, zenoh, fox = (f"127.0.0.1:{free_port()}" for _ in range(3))
    run = Path(tempfile.mkdtemp(prefix=f"n{robots}-", dir=work))
    server = subprocess.Popen(
        [f"{args.bin}/datcos-server", "--http", http, "--zenoh-listen", f"tcp/{zenoh}",
         "--foxglove", fox, "--record-dir", str(run / "recordings"),
         "--state-dir", str(run / "state")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    load = None
    try:
        wait_http(http)
        load = subprocess.Popen(
            [f"{args.bin}/datcos-agent", "load", "--robots", str(robots), "--team", "datcos",
             "--seconds", str(args.warmup + args.seconds + 30), "--connect", f"tcp/{zenoh}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        counts = {"dashboard": 0, "foxglove": 0}
        done = asyncio.Event()
        clients = [asyncio.create_task(dashboard(http, counts, done)),
                   asyncio.create_task(foxglove(fox, counts, done))]
        await asyncio.sleep(args.warmup)
        start = (time.monotonic(), cpu_s(server.pid), dict(counts), received_total(http))
        await asyncio.sleep(args.seconds)
        end = (time.monotonic(), cpu_s(server.pid), dict(counts), received_total(http))
        rss = rss_mib(server.pid)
        done.set()
        await asyncio.gather(*clients, return_exceptions=True)
        wall = end[0] - start[0]
        return {
            "robots": robots,
            "cpu": (end[1] - start[1]) / wall,
            "rss": rss,
            "received": (end[3] - start[3]) / wall,
            "dashboard": (end[2]["dashboard"] - start[2]["dashboard"]) / wall,
            "foxglove": (end[2]["foxglove"] - start[2]["foxglove"]) / wall,
        }
    finally:
        stop(load)
        stop(server)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True)
    parser.add_argument("--robots", default="5,20,50")
    parser.add_argument("--seconds", type=float, default=60)
    parser.add_argument("--warmup", type=float, default=15)
    parser.add_argument("--runs", type=int, default=1, help="measurements of each count, taking turns")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="datcos-league-"))
    counts = [int(n) for n in args.robots.split(",")]
    runs = {n: [] for n in counts}
    for _ in range(args.runs):
        for n in counts:
            runs[n].append(asyncio.run(measure(args, n, work)))
    rows = [{**{key: statistics.median(r[key] for r in runs[n]) for key in runs[n][0]}, "robots": n}
            for n in counts]
    print("| robots | server CPU, % of one core | per robot | RSS MiB | msg/s received "
          "| dashboard msg/s | Foxglove msg/s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        cpus = sorted(100 * m["cpu"] for m in runs[r["robots"]])
        spread = f" ({cpus[0]:.1f}-{cpus[-1]:.1f})" if len(cpus) > 1 else ""
        print(f"| {r['robots']} | {100 * r['cpu']:.1f}{spread} | {100 * r['cpu'] / r['robots']:.2f} "
              f"| {r['rss']:.0f} | {r['received']:.0f} | {r['dashboard']:.0f} | {r['foxglove']:.0f} |")
    if len(rows) > 1:
        first, last = rows[0], rows[-1]
        per = (last["rss"] - first["rss"]) / max(1, last["robots"] - first["robots"])
        print(f"\nmemory per robot beyond the first {first['robots']}: {per:.2f} MiB")


if __name__ == "__main__":
    main()
