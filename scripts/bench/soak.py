"""A tournament day: datcos-server and five datcos-agent processes (each
playing its simulated match in a loop) for hours of matches, 10-minute
matches with 5-minute breaks: a new recording at each match's start, a
team thresholds change in each break, and the router restarted once an
hour (the stock zenohd with --zenohd, the server joined to it; else the
server itself, whose embedded router it is). At the end: every event seq
of every agent run is in the recordings, the review of every match's file
succeeds, and each process's memory and CPU per hour.

    python3 scripts/bench/soak.py --bin $CARGO_TARGET_DIR/release [--hours 4] [--zenohd PATH]
        [--match-min 10] [--break-min 5] [--restart-min 60]

Needs the `mcap` package (the test command's venv has it).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader

from processes import cpu_s, free_port, rss_mib, stop, wait_http

SAMPLE_S = 30


class Day:
    def __init__(self, args):
        self.args = args
        self.work = Path(tempfile.mkdtemp(prefix="datcos-soak-"))
        self.http = f"127.0.0.1:{free_port()}"
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.procs = {}
        self.samples = defaultdict(list)  # name -> [(t, cpu_s, rss)]
        self.cpu_before = defaultdict(float)  # CPU of earlier lives of a restarted process
        self.restarts = 0

    def start_router(self):
        if self.args.zenohd:
            self.procs["zenohd"] = subprocess.Popen(
                [self.args.zenohd, "--no-multicast-scouting", "-l", self.endpoint],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(1)

    def start_server(self):
        zenoh = ["--zenoh-connect" if self.args.zenohd else "--zenoh-listen", self.endpoint]
        self.procs["datcos-server"] = subprocess.Popen(
            [f"{self.args.bin}/datcos-server", "--http", self.http, *zenoh,
             "--record-dir", str(self.work / "recordings"), "--state-dir", str(self.work / "state")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_http(self.http)

    def start_agents(self):
        (self.work / "logs").mkdir(exist_ok=True)
        for i in range(1, self.args.robots + 1):
            log = open(self.work / "logs" / f"r{i}.log", "a")
            self.procs[f"datcos-agent r{i}"] = subprocess.Popen(
                [f"{self.args.bin}/datcos-agent", "--robot", f"r{i}", "--connect", self.endpoint,
                 "--state-dir", str(self.work / f"agent-r{i}"), "--seed", str(i)],
                stdout=log, stderr=subprocess.STDOUT)

    def restart_router(self):
        name = "zenohd" if self.args.zenohd else "datcos-server"
        proc = self.procs[name]
        self.cpu_before[name] += cpu_s(proc.pid)
        stop(proc)
        if self.args.zenohd:
            self.start_router()
        else:
            self.start_server()

    def call(self, method, path, body):
        token = (self.work / "state" / "token").read_text().strip()
        request = urllib.request.Request(
            f"http://{self.http}{path}", method=method, data=json.dumps(body).encode(),
            headers={"authorization": f"Bearer {token}", "content-type": "application/json"})
        with urllib.request.urlopen(request, timeout=10) as answer:
            return json.load(answer)

    def sample(self, t):
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise SystemExit(f"{name} exited with {proc.returncode} after {t:.0f} s")
            self.samples[name].append((t, self.cpu_before[name] + cpu_s(proc.pid), rss_mib(proc.pid)))

    def run(self):
        a = self.args
        self.start_router()
        self.start_server()
        self.start_agents()
        start = time.monotonic()
        day_s = a.hours * 3600
        period_s = (a.match_min + a.break_min) * 60
        restart_s = a.restart_min * 60
        next_sample, next_restart, match, in_break = 0.0, restart_s, 0, True
        dwell = 5
        try:
            while (t := time.monotonic() - start) < day_s:
                phase_s = t % period_s
                if in_break and phase_s < a.match_min * 60:
                    match += 1
                    in_break = False
                    self.call("POST", "/api/v1/recordings", {"label": f"match-{match}"})
                elif not in_break and phase_s >= a.match_min * 60:
                    in_break = True
                    team = json.load(urllib.request.urlopen(f"http://{self.http}/api/v1/thresholds"))
                    dwell = 6 if dwell == 5 else 5
                    team["observer"]["min_dwell_ms"] = dwell
                    self.call("PUT", "/api/v1/thresholds", team)
                if t >= next_restart:
                    next_restart += restart_s
                    self.restarts += 1
                    self.restart_router()
                if t >= next_sample:
                    next_sample += SAMPLE_S
                    self.sample(t)
                time.sleep(1)
            self.sample(time.monotonic() - start)
        finally:
            for name, proc in self.procs.items():
                if name.startswith("datcos-agent"):
                    stop(proc)
            time.sleep(2)
            for proc in self.procs.values():
                stop(proc)
        return match

    def check_recordings(self):
        """Every agent run's event seqs 1..highest, and each match reviewed."""
        seqs = defaultdict(set)
        files = sorted((self.work / "recordings").glob("*.mcap"))
        for path in files:
            with path.open("rb") as stream:
                for schema, _, message in make_reader(stream).iter_messages():
                    if schema is not None and schema.name == "datcos.Event":
                        event = json.loads(message.data)
                        seqs[(event["robot"], event.get("boot_unix_us"))].add(event["seq"])
        missing = {run: sorted(set(range(1, max(s) + 1)) - s)[:10]
                   for run, s in seqs.items() if len(s) != max(s)}
        reviewed, failed = 0, []
        for path in files:
            if "-match-" not in path.name:
                continue
            out = self.work / "reviews" / path.stem
            done = subprocess.run([f"{self.args.bin}/datcos-server", "review", str(path), "--out", str(out)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            if done.returncode == 0:
                reviewed += 1
            else:
                failed.append(f"{path.name}: {done.stderr.strip()[:200]}")
        return seqs, missing, reviewed, failed

    def report(self, matches):
        seqs, missing, reviewed, failed = self.check_recordings()
        events = sum(len(s) for s in seqs.values())
        print(f"{self.args.hours:g} h, {matches} matches, {self.args.robots} robots"
              f" ({'joined to zenohd' if self.args.zenohd else 'embedded router'}); work dir {self.work}\n")
        print(f"events recorded: {events} of {len(seqs)} agent runs; runs with seqs missing: {len(missing)}")
        for run, first in missing.items():
            print(f"  {run}: missing {first} ...")
        print(f"matches reviewed: {reviewed}; reviews failed: {len(failed)}")
        again = {log.stem: log.read_text().count("declaring the publishers again")
                 for log in sorted((self.work / "logs").glob("*.log"))}
        print(f"router restarts: {self.restarts}; publishers declared again (the coach seen, nobody"
              f" matching for 5 s): " + ", ".join(f"{r} {n}" for r, n in again.items()))
        for line in failed:
            print(f"  {line}")
        print("\n| process | hour | RSS at its end, MiB | CPU, % of one core |")
        print("|---|---|---|---|")
        for name, series in self.samples.items():
            hours = int(series[-1][0] // 3600) + 1
            for h in range(hours):
                inside = [s for s in series if h * 3600 <= s[0] <= (h + 1) * 3600]
                if len(inside) < 2:
                    continue
                (t0, c0, _), (t1, c1, rss) = inside[0], inside[-1]
                print(f"| {name} | {h + 1} | {rss:.1f} | {100 * (c1 - c0) / max(t1 - t0, 1):.1f} |")
        return 0 if not missing and not failed else 1


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True)
    parser.add_argument("--hours", type=float, default=4)
    parser.add_argument("--robots", type=int, default=5)
    parser.add_argument("--match-min", type=float, default=10)
    parser.add_argument("--break-min", type=float, default=5)
    parser.add_argument("--restart-min", type=float, default=60, help="minutes between router restarts")
    parser.add_argument("--zenohd", help="a stock zenohd to join and restart (else the server's own router)")
    day = Day(parser.parse_args())
    matches = day.run()
    sys.exit(day.report(matches))


if __name__ == "__main__":
    main()
