#!/usr/bin/env python3
"""Restarts a team's zenohd again and again and checks that every session
comes back each time.

The router runs under deploy/zenoh's TLS and access control on loopback;
the sessions are the server's and three robots' (Python, client mode, the
generated configurations). Each round stops the router with SIGTERM, as
`systemctl restart` does, starts it again and waits for every session to
have a router. Exits 1 at the first round a session stays away.

    $VENV/bin/python tests/faults/router_restarts.py --zenohd PATH/zenohd --rounds 40
"""

import argparse
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[2]
SESSIONS = ["server", "r1", "r2", "r3"]
ENDPOINT = "tls/127.0.0.1:17449"


def make(path, *args):
    """Writes make-config.py's configuration for `args` to `path`."""
    path.write_text(subprocess.run(
        [sys.executable, str(ROOT / "deploy/zenoh/make-config.py"), *args],
        check=True, capture_output=True, text=True).stdout)
    return path


def session_config(path):
    config = zenoh.Config.from_file(str(path))
    for key, value in [("mode", '"client"'), ("connect/endpoints", f'["{ENDPOINT}"]'),
                       ("scouting/multicast/enabled", "false"),
                       ("transport/link/tx/lease", "1000")]:
        config.insert_json5(key, value)
    return config


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--zenohd", required=True, help="the stock zenohd")
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--within", type=float, default=15.0, help="seconds to come back")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="datcos-restarts-"))
    tls = work / "tls"
    subprocess.run([str(ROOT / "deploy/zenoh/make-certs.sh"), str(tls), "datcos", "127.0.0.1",
                    *SESSIONS[1:]], check=True, capture_output=True)
    coach = make(work / "coach.json5", "coach", "--team", "datcos", "--robots", ",".join(SESSIONS[1:]),
                 "--tls", str(tls), "--listen", ENDPOINT)
    configs = {"server": make(work / "server.json5", "server", "--team", "datcos", "--tls", str(tls))}
    for robot in SESSIONS[1:]:
        configs[robot] = make(work / f"{robot}.json5", "robot", "--team", "datcos", "--tls", str(tls),
                              "--name", robot)
    log = open(work / "router.log", "a")
    start = lambda: subprocess.Popen([args.zenohd, "-c", str(coach)], stdout=log,
                                     stderr=subprocess.STDOUT)
    router = start()
    time.sleep(0.5)
    sessions = {name: zenoh.open(session_config(configs[name])) for name in SESSIONS}
    times = []
    try:
        for round_ in range(1, args.rounds + 1):
            router.send_signal(signal.SIGTERM)
            router.wait(timeout=30)
            router = start()
            t0 = time.time()
            while True:
                away = [n for n, s in sessions.items() if not list(s.info.routers_zid())]
                if not away or time.time() - t0 > args.within:
                    break
                time.sleep(0.05)
            if away:
                print(f"round {round_}: {away} not back within {args.within} s; "
                      f"the router's log is in {work}")
                return 1
            times.append(time.time() - t0)
        times.sort()
        print(f"{args.rounds} restarts: every session back each time; median "
              f"{times[len(times) // 2]:.2f} s, slowest {times[-1]:.2f} s")
    finally:
        for s in sessions.values():
            s.close()
        router.kill()
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
