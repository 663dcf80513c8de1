"""The README's Python client, run as written beside a demo: it is cut out
of README.md (the block after "From Python"), pointed at this demo's router
port (the only change; a fixed port could be taken on a shared machine),
and run for a few seconds. It must print events of the demo's robots and
the version of r1's thresholds, then stop on Enter.

Usage: python tests/python/readme_client.py PATH/TO/datcos-server
"""

import json
import re
import select
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LISTEN_S = 40


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def readme_snippet() -> str:
    text = (ROOT / "README.md").read_text()
    after = text.split("From Python", 1)[1]
    match = re.search(r"```python\n(.*?)```", after, re.S)
    assert match, "README.md has no python block after 'From Python'"
    return match.group(1)


def main() -> None:
    server = sys.argv[1]
    snippet = readme_snippet()
    assert "tcp/127.0.0.1:7447" in snippet, "the snippet no longer connects to the demo's default port"
    port, http = free_port(), free_port()
    with tempfile.TemporaryDirectory() as tmp:
        demo = subprocess.Popen(
            [server, "demo", "--robots", "2", "--http", f"127.0.0.1:{http}", "--foxglove", "off",
             "--zenoh-listen", f"tcp/127.0.0.1:{port}",
             "--record-dir", f"{tmp}/recordings", "--state-dir", f"{tmp}/state"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            # As a user would: the demo's robots are on the field first.
            wait_for_robots(f"http://127.0.0.1:{http}/api/v1/team", 2)
            client = subprocess.Popen(
                [sys.executable, "-c", snippet.replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{port}")],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            lines = read_until_events(client)
            client.stdin.write("\n")
            client.stdin.flush()
            _, err = client.communicate(timeout=20)
            assert client.returncode == 0, f"the snippet failed ({client.returncode}): {err}"
        finally:
            demo.terminate()
            demo.wait(timeout=30)
    events = [l.split() for l in lines if len(l.split()) == 6]
    robots = {e[0] for e in events}
    print(f"README client: {len(events)} events of {sorted(robots)}; r1's thresholds version printed")


def wait_for_robots(url: str, robots: int) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as answer:
                team = json.load(answer)
            if sum(r["online"] for r in team["robots"]) == robots:
                return
        except OSError:
            pass
        time.sleep(0.5)
    sys.exit(f"the demo's {robots} robots did not come online within 60 s")


def read_until_events(client) -> list:
    """Lines the snippet printed, until it printed r1's version and events of both robots."""
    lines = []
    deadline = time.monotonic() + LISTEN_S
    while time.monotonic() < deadline:
        ready, _, _ = select.select([client.stdout], [], [], 1.0)
        if not ready:
            if client.poll() is not None:
                sys.exit(f"the snippet stopped early: {client.stderr.read()}")
            continue
        line = client.stdout.readline().strip()
        if line:
            lines.append(line)
        events = [l.split() for l in lines if len(l.split()) == 6]
        has_version = any(re.fullmatch(r"\d+", l) for l in lines)
        if has_version and {e[0] for e in events} >= {"r1", "r2"}:
            for robot, seq, wheel, kind, phase, severity in events:
                assert wheel in ("left", "right", "both"), wheel
                assert phase in ("start", "end"), phase
                assert 0.0 <= float(severity) <= 1.0, severity
                assert int(seq) >= 1
            return lines
    sys.exit(f"within {LISTEN_S} s the snippet printed only: {lines}")


if __name__ == "__main__":
    main()
