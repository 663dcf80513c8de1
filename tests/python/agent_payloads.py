"""A third-party Zenoh client (eclipse-zenoh for Python) reads what a
datcos-agent publishes: every key of the contract decodes as JSON with the
fields DESIGN.md section 2 promises, and the config queryable answers.

Usage: python tests/python/agent_payloads.py PATH/TO/datcos-agent
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

import zenoh

STATE_FIELDS = {"v", "team", "robot", "wheel", "seq", "t_unix_us", "current_a",
                "speed_mps", "ref_mps", "state", "tcs_index"}
EVENT_FIELDS = {"v", "team", "robot", "wheel", "seq", "t_unix_us", "kind", "phase",
                "level", "action", "severity"}
SNAPSHOT_FIELDS = {"v", "team", "robot", "wheel", "event_seq", "t0_unix_us", "dt_us",
                   "current_a", "speed_mps", "ref_mps", "state"}
HEALTH_FIELDS = {"v", "team", "robot", "t_unix_us", "loop_hz", "loop_jitter_p99_us",
                 "events_by_kind", "bytes_sent", "dropped_samples"}
STATES = {"adherence", "slipping", "accelerating", "braking", "steady"}
KINDS = {"slip", "braking_slip", "blocking", "pushed", "wheel_lifted",
         "collision_landmark", "collision_robot", "lateral_collision", "reversal",
         "line_crossing", "uneven_ground"}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    agent = sys.argv[1]
    port = free_port()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    got = {"state": [], "event": [], "snapshot": [], "health": []}
    lock = threading.Lock()

    def keep(kind):
        def callback(sample):
            message = json.loads(sample.payload.to_bytes())
            with lock:
                got[kind].append((str(sample.key_expr), message))
        return callback

    with zenoh.open(conf) as session:
        subscribers = [
            session.declare_subscriber("datcos/@v1/py/*/wheel/*/state", keep("state")),
            session.declare_subscriber("datcos/@v1/py/*/event", keep("event")),
            session.declare_subscriber("datcos/@v1/py/*/snapshot", keep("snapshot")),
            session.declare_subscriber("datcos/@v1/py/*/health", keep("health")),
        ]
        state_dir = tempfile.mkdtemp(prefix="datcos-py-")
        robot = subprocess.Popen(
            [agent, "--robot", "r1", "--team", "py", "--source", "sim:braking",
             "--connect", f"tcp/127.0.0.1:{port}", "--boot-timeout-ms", "200",
             "--state-dir", state_dir],
            stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.time() + 20
            while time.time() < deadline:
                with lock:
                    done = (len(got["state"]) >= 50 and len(got["event"]) >= 2
                            and got["snapshot"] and len(got["health"]) >= 2)
                if done:
                    break
                time.sleep(0.2)
            replies = list(session.get("datcos/@v1/py/r1/config", timeout=5.0))
            thresholds = json.loads(replies[0].ok.payload.to_bytes())
        finally:
            robot.send_signal(signal.SIGTERM)
            _, stderr = robot.communicate(timeout=15)
            shutil.rmtree(state_dir, ignore_errors=True)
        for s in subscribers:
            s.undeclare()

    assert robot.returncode == 0, stderr
    with lock:
        counts = {k: len(v) for k, v in got.items()}
        assert counts["state"] >= 50 and counts["event"] >= 2, counts
        assert counts["snapshot"] >= 1 and counts["health"] >= 2, counts
        for key, m in got["state"]:
            assert STATE_FIELDS <= m.keys(), m
            assert m["v"] == 1 and m["state"] in STATES, m
            assert key == f"datcos/@v1/py/r1/wheel/{m['wheel']}/state", key
        seqs = [m["seq"] for _, m in got["event"]]
        assert seqs == sorted(set(seqs)) and seqs[0] == 1, seqs
        for _, m in got["event"]:
            assert EVENT_FIELDS <= m.keys() and m["kind"] in KINDS, m
            assert m["phase"] in {"start", "end"} and m["level"] in {"local", "global"}, m
        for _, m in got["snapshot"]:
            assert SNAPSHOT_FIELDS <= m.keys(), m.keys()
            n = len(m["current_a"])
            assert n > 400 and len(m["speed_mps"]) == n and len(m["state"]) == n, n
        for _, m in got["health"]:
            assert HEALTH_FIELDS <= m.keys(), m
    assert thresholds["version"] >= 1 and "events" in thresholds, thresholds
    print(f"python client decoded {counts} and the config queryable")


if __name__ == "__main__":
    main()
