#!/usr/bin/env python3
"""The league view: every team's robots at a venue, from their health and
events, read through the venue router with the `venue.league` certificate.

    python3 deploy/zenoh/league_view.py --connect tls/VENUE:7447 --tls DIR [--seconds N] [--json]

Needs eclipse-zenoh (`pip install eclipse-zenoh==1.10.2`, the version the
project pins). Prints a table every two seconds; with --seconds it stops
after that long, and with --json it prints the last view as JSON instead.
"""

import argparse
import json
import threading
import time

import zenoh


class League:
    """What has been heard, by team and robot."""

    def __init__(self):
        self.lock = threading.Lock()
        self.robots = {}

    def robot(self, key):
        _, _, team, robot, *_ = key.split("/")
        return self.robots.setdefault((team, robot), {"health": None, "events": 0, "online": False})

    def on_health(self, sample):
        with self.lock:
            health = json.loads(sample.payload.to_bytes())
            self.robot(str(sample.key_expr))["health"] = health

    def on_event(self, sample):
        with self.lock:
            self.robot(str(sample.key_expr))["events"] += 1

    def on_alive(self, sample):
        key = str(sample.key_expr)
        if key.split("/")[3] == "server":
            return  # a team's server token, not a robot
        with self.lock:
            self.robot(key)["online"] = sample.kind == zenoh.SampleKind.PUT

    def view(self):
        with self.lock:
            return [
                {
                    "team": team, "robot": robot, "online": r["online"],
                    "events_heard": r["events"],
                    "loop_hz": (r["health"] or {}).get("loop_hz"),
                    "events_by_kind": (r["health"] or {}).get("events_by_kind", {}),
                }
                for (team, robot), r in sorted(self.robots.items())
            ]


def table(view):
    lines = [f"{'team':<12} {'robot':<8} {'online':<7} {'loop Hz':>8} {'events':>7}  by kind"]
    for r in view:
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(r["events_by_kind"].items()))
        hz = f"{r['loop_hz']:.0f}" if r["loop_hz"] else "-"
        lines.append(f"{r['team']:<12} {r['robot']:<8} {str(r['online']):<7} {hz:>8} "
                     f"{r['events_heard']:>7}  {kinds}")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", required=True, help="the venue router's endpoint")
    parser.add_argument("--tls", required=True, help="directory with ca.pem and venue.league.{pem,key}")
    parser.add_argument("--seconds", type=float, help="stop after this long")
    parser.add_argument("--json", action="store_true", help="print the last view as JSON")
    args = parser.parse_args()
    conf = zenoh.Config()
    for key, value in {
        "mode": "client",
        "connect/endpoints": [args.connect],
        "scouting/multicast/enabled": False,
        "transport/link/tls/root_ca_certificate": f"{args.tls}/ca.pem",
        "transport/link/tls/connect_certificate": f"{args.tls}/venue.league.pem",
        "transport/link/tls/connect_private_key": f"{args.tls}/venue.league.key",
        "transport/link/tls/enable_mtls": True,
    }.items():
        conf.insert_json5(key, json.dumps(value))
    league = League()
    with zenoh.open(conf) as session:
        session.declare_subscriber("datcos/@v1/*/*/health", league.on_health)
        session.declare_subscriber("datcos/@v1/*/*/event", league.on_event)
        session.liveliness().declare_subscriber("datcos/@v1/*/*/@alive", league.on_alive, history=True)
        start = time.monotonic()
        while args.seconds is None or time.monotonic() - start < args.seconds:
            time.sleep(2.0 if args.seconds is None else min(2.0, args.seconds))
            if not args.json:
                print(table(league.view()) + "\n", flush=True)
    if args.json:
        print(json.dumps(league.view(), indent=2))


if __name__ == "__main__":
    main()
