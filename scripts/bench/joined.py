"""The server joined to a stock router beside its embedded one, and beside a
plain Python recorder, one after the other in one run (the machine's cores
are the load's and the recorder's alone each time): `datcos-agent load`
(default 100 robots, two wheels, 1 kHz state: 200k msg/s) sends through
1. the server's embedded router (`datcos-server`, no `--zenoh-connect`);
2. a stock `zenohd` as it comes, with `datcos-server --zenoh-connect`
   joined to it;
3. the same with the data queue of each of the router's links as
   `deploy/zenoh/make-config.py` sets it (16 batches);
4. a stock `zenohd`, with `scripts/bench/python_recorder.py` joined to it.
Each process's CPU time over the run is read from /proc; the table gives
what each recorded, its share of what was sent, and its CPU per recorded
message. With `--before`, an earlier build runs 1 to 3 as well, after the
build under test, for a comparison on the same machine in the same hour.

    python3 scripts/bench/joined.py --bin $CARGO_TARGET_DIR/release --zenohd $CARGO_TARGET_DIR/tools/bin/zenohd \\
        --python $CARGO_TARGET_DIR/python-venv/bin/python [--robots 100] [--rate 1000] [--seconds 20] \\
        [--before AN_EARLIER_BUILDS_BIN] [--zenohd-cfg KEY:VALUE ...]
"""

import argparse
import json
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from processes import cpu_s, free_port, stop, wait_http

HERE = Path(__file__).resolve().parent


def metric(http, name):
    text = urllib.request.urlopen(f"http://{http}/metrics", timeout=5).read().decode()
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines()
               if line.split("{")[0].split(" ")[0] == name and not line.startswith("#"))


def load(args, endpoint, binary):
    return subprocess.Popen(
        [f"{binary}/datcos-agent", "load", "--robots", str(args.robots), "--rate", str(args.rate),
         "--team", "bench", "--seconds", str(args.seconds), "--connect", endpoint, "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def sent_of(process):
    """What a finished `load` says it sent, every kind."""
    out, _ = process.communicate(timeout=600)
    report = json.loads(out)
    return report["states"] + report["events"] + report["snapshots"] + report["health"]


def server(binary, work, extra):
    http = f"127.0.0.1:{free_port()}"
    process = subprocess.Popen(
        [f"{binary}/datcos-server", "--team", "bench", "--http", http,
         "--record-dir", str(work / "recordings"), "--state-dir", str(work / "state"), *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_http(http)
    return process, http


def embedded(args, work, binary, label):
    zenoh = f"tcp/127.0.0.1:{free_port()}"
    srv, http = server(binary, work / f"embedded{label}", ["--zenoh-listen", zenoh])
    time.sleep(1)
    cpu0 = cpu_s(srv.pid)
    sent = sent_of(load(args, zenoh, binary))
    time.sleep(3)
    recorded = metric(http, "datcos_recorded_messages_total")
    dropped = metric(http, "datcos_dropped_total")
    cpu = cpu_s(srv.pid) - cpu0
    stop(srv)
    return [(f"datcos-server{label}, embedded router (routing included)", sent, recorded, cpu, dropped)]


# The router's data queue toward each link, as deploy/zenoh/make-config.py
# writes it.
DEPLOY_QUEUE = "transport/link/tx/queue/size/data:16"


def router(args, extra_cfg=()):
    zenoh = f"tcp/127.0.0.1:{free_port()}"
    cfg = [f"--cfg={c}" for c in [*args.zenohd_cfg, *extra_cfg]]
    process = subprocess.Popen([args.zenohd, "--no-multicast-scouting", "-l", zenoh, *cfg],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1)
    return process, zenoh


def joined(args, work, binary, label, deploy_queue=False):
    zenohd, zenoh = router(args, [DEPLOY_QUEUE] if deploy_queue else [])
    name = "joined to zenohd, deploy/zenoh's queue" if deploy_queue else "joined to zenohd"
    work = work / f"joined{label}{'-queue' if deploy_queue else ''}"
    srv, http = server(binary, work, ["--zenoh-connect", zenoh])
    time.sleep(1)
    cpus0 = [cpu_s(p.pid) for p in (srv, zenohd)]
    sent = sent_of(load(args, zenoh, binary))
    time.sleep(3)
    recorded = metric(http, "datcos_recorded_messages_total")
    dropped = metric(http, "datcos_dropped_total")
    cpus = [cpu_s(p.pid) - c for p, c in zip((srv, zenohd), cpus0)]
    stop(srv)
    stop(zenohd)
    return [
        (f"datcos-server{label} {name}", sent, recorded, cpus[0], dropped),
        ("zenohd, routing for it", sent, None, cpus[1], None),
    ]


def python_recorder(args, work):
    zenohd, zenoh = router(args)
    recorder = subprocess.Popen(
        [args.python, str(HERE / "python_recorder.py"), "--connect", zenoh, "--team", "bench",
         "--out", str(work / "python.mcap")], stdout=subprocess.PIPE, text=True)
    assert recorder.stdout.readline().strip() == "ready"
    time.sleep(1)
    cpus0 = [cpu_s(p.pid) for p in (recorder, zenohd)]
    sent = sent_of(load(args, zenoh, args.bin))
    time.sleep(3)
    cpus = [cpu_s(p.pid) - c for p, c in zip((recorder, zenohd), cpus0)]
    recorder.send_signal(signal.SIGTERM)
    out, _ = recorder.communicate(timeout=120)
    stop(zenohd)
    return [
        ("Python recorder joined to zenohd", sent, int(out.split()[-1]), cpus[0], None),
        ("zenohd, routing for it", sent, None, cpus[1], None),
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True)
    parser.add_argument("--zenohd", required=True)
    parser.add_argument("--python", required=True)
    parser.add_argument("--robots", type=int, default=100)
    parser.add_argument("--rate", type=float, default=1000)
    parser.add_argument("--seconds", type=float, default=20)
    parser.add_argument("--before", help="an earlier build's binaries, measured the same way in the same run")
    parser.add_argument("--zenohd-cfg", action="append", default=[],
                        help="a KEY:VALUE for zenohd's --cfg (repeatable), e.g. 'transport/link/tx/queue/size/data:16'")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="datcos-joined-"))
    builds = [("", args.bin)] + ([(" (before)", args.before)] if args.before else [])
    rows = []
    for label, binary in builds:
        rows += embedded(args, work, binary, label) + joined(args, work, binary, label)
        rows += joined(args, work, binary, label, deploy_queue=True)
    rows += python_recorder(args, work)
    print(f"{args.robots} robots x 2 wheels x {args.rate:.0f} Hz for {args.seconds:.0f} s\n")
    print("| process | sent | recorded | share | dropped by the server's own queues | CPU s"
          " | CPU us per recorded message |")
    print("|---|---|---|---|---|---|---|")
    for name, sent, recorded, cpu, dropped in rows:
        if recorded is None:
            print(f"| {name} | | | | | {cpu:.1f} | |")
            continue
        per = 1e6 * cpu / recorded if recorded else float("nan")
        own = "" if dropped is None else f"{dropped:.0f}"
        print(f"| {name} | {sent} | {recorded:.0f} | {100 * recorded / sent:.1f} % | {own} | {cpu:.1f}"
              f" | {per:.1f} |")


if __name__ == "__main__":
    main()
