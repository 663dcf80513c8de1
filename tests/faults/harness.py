"""The multi-host fault harness.

A coach host (a stock zenohd with the deploy/zenoh TLS and access-control
configuration, and datcos-server) and three robot hosts (datcos-agent with the
match scenario), each in its own network namespace, joined by veth pairs to a
bridge in a switch namespace. This process stands beside them on the bridge
as the bench laptop. Where namespaces cannot be made, everything runs on
loopback addresses instead and robot r2 reaches the router through a TCP
proxy that this process can cut.

The access control is tried first (forged messages, queries and
subscriptions across robots, a client without a certificate). Faults, each
with its assertion: the router restarted, r2's link down for 10 s, the
server killed with SIGKILL and restarted, the recording disk full, a client
flooding the live stream. Then the team's router joins a venue router and
the league view reads the team through it. At the end, every event seq
each agent sent must be in the recordings. A table is printed.

    python tests/faults/harness.py --bin DIR --zenohd PATH [--loopback]
"""

import argparse
import contextlib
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
import urllib.error
import urllib.request
from pathlib import Path

import zenoh
from mcap.exceptions import McapError
from mcap.reader import make_reader
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as ws_connect

ROOT = Path(__file__).resolve().parents[2]
TEAM = "datcos"
ROBOTS = ["r1", "r2", "r3"]
# What the processes log: with every connection attempt of Zenoh's, so that
# a session slow to come back after a router restart says why.
LOG_FILTER = "info,zenoh::net::runtime::orchestrator=debug"
# r2's link is cut 30 s into its match scenario, so that the cut spans the
# push at 33 s and its burst of events.
LINK_CUT_AT_S = 30.0
SUBNET = "10.77.0"
NS = {"sw": "dtc-sw", "coach": "dtc-coach", **{r: f"dtc-{r}" for r in ROBOTS}}
HOST_IP = {"coach": f"{SUBNET}.1", "bench": f"{SUBNET}.100",
           **{r: f"{SUBNET}.{11 + i}" for i, r in enumerate(ROBOTS)}}


def sh(*args, check=True):
    return subprocess.run(args, check=check, capture_output=True, text=True)


class Network:
    """The namespaces, or loopback where they cannot be made."""

    def __init__(self, loopback):
        self.loopback = loopback or not self._try_namespaces()
        self.proxy = None
        if self.loopback:
            self.coach_ip = "127.0.0.1"
        else:
            self.coach_ip = HOST_IP["coach"]

    def _try_namespaces(self):
        self.teardown()
        try:
            sh("ip", "netns", "add", NS["sw"])
        except (subprocess.CalledProcessError, FileNotFoundError) as e:
            print(f"network namespaces cannot be made here ({e}); using loopback addresses")
            return False
        sw = NS["sw"]
        sh("ip", "-n", sw, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", sw, "link", "set", "br0", "up")
        for host in ["coach", *ROBOTS, "bench"]:
            inner, outer = f"dtc-{host}-if", f"sw-{host}"
            if host == "bench":
                sh("ip", "link", "add", inner, "type", "veth", "peer", "name", outer, "netns", sw)
                target = []
            else:
                sh("ip", "netns", "add", NS[host])
                sh("ip", "-n", NS[host], "link", "add", inner, "type", "veth",
                   "peer", "name", outer, "netns", sw)
                sh("ip", "-n", NS[host], "link", "set", "lo", "up")
                target = ["-n", NS[host]]
            sh("ip", *target, "addr", "add", f"{HOST_IP[host]}/24", "dev", inner)
            sh("ip", *target, "link", "set", inner, "up")
            sh("ip", "-n", sw, "link", "set", outer, "master", "br0")
            sh("ip", "-n", sw, "link", "set", outer, "up")
        return True

    def teardown(self):
        for ns in NS.values():
            sh("ip", "netns", "del", ns, check=False)
        sh("ip", "link", "del", "dtc-bench-if", check=False)

    def prefix(self, host):
        """The command prefix that runs a program on `host`."""
        if self.loopback or host == "bench":
            return []
        return ["ip", "netns", "exec", NS[host]]

    def router_endpoint(self, robot=None):
        if self.loopback and robot == "r2":
            return f"tls/127.0.0.1:{self.proxy.port}"
        return f"tls/{self.coach_ip}:7447"

    def link(self, robot, up):
        if self.loopback:
            (self.proxy.restore if up else self.proxy.cut)()
        else:
            sh("ip", "-n", NS["sw"], "link", "set", f"sw-{robot}", "up" if up else "down")


class CuttableProxy:
    """A TCP forwarder to the router whose link can be cut (loopback mode)."""

    def __init__(self, target):
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.up = True
        self.open = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            client, _ = self.listener.accept()
            if not self.up:
                client.close()
                continue
            server = socket.create_connection(self.target)
            self.open += [client, server]
            for a, b in [(client, server), (server, client)]:
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    def _pipe(self, a, b):
        try:
            while self.up and (data := a.recv(65536)):
                b.sendall(data)
        except OSError:
            pass
        for s in (a, b):
            try:
                s.close()
            except OSError:
                pass

    def cut(self):
        self.up = False
        for s in self.open:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.open = []

    def restore(self):
        self.up = True


class Match:
    """The processes of one run and what they leave behind."""

    def __init__(self, args, net, work):
        self.bin, self.zenohd_path, self.net, self.work = Path(args.bin), args.zenohd, net, work
        self.records = work / "recordings"
        self.procs = {}
        self.results = []
        tls = work / "tls"
        host = net.coach_ip
        sh(str(ROOT / "deploy/zenoh/make-certs.sh"), str(tls), TEAM, host, *ROBOTS, "rogue")
        make = [sys.executable, str(ROOT / "deploy/zenoh/make-config.py")]
        self.configs = {}
        listen = f"tls/{host}:7447"
        self.configs["router"] = self._write("router.json5", make + [
            "coach", "--team", TEAM, "--robots", ",".join(ROBOTS), "--tls", str(tls),
            "--listen", listen])
        self.configs["server"] = self._write(
            "server.json5", make + ["server", "--team", TEAM, "--tls", str(tls)])
        for name in ROBOTS + ["rogue"]:
            self.configs[name] = self._write(f"{name}.json5", make + [
                "robot", "--team", TEAM, "--name", name, "--tls", str(tls)])
        self.http = f"http://{host}:8080"

    def _write(self, name, command):
        path = self.work / name
        path.write_text(sh(*command).stdout)
        return path

    def start(self, name):
        logs = self.work / "logs"
        logs.mkdir(exist_ok=True)
        if name in ("router", "venue"):
            host, command = "coach", [self.zenohd_path, "-c", str(self.configs[name])]
        elif name == "server":
            host, command = "coach", [
                str(self.bin / "datcos-server"), "--http", f"{self.net.coach_ip}:8080",
                "--team", TEAM, "--zenoh-connect", self.net.router_endpoint(),
                "--zenoh-config", str(self.configs["server"]),
                "--record-dir", str(self.records), "--state-dir", str(self.work / "server-state")]
        else:
            # The rogue: a robot the team does not have (r4), on r3's host,
            # with a certificate the team's authority made but no rule names.
            robot, host, seed = ("r4", "r3", 7) if name == "rogue" else (
                name, name, ROBOTS.index(name) + 1)
            command = [
                str(self.bin / "datcos-agent"), "--robot", robot, "--team", TEAM,
                "--connect", self.net.router_endpoint(name),
                "--zenoh-config", str(self.configs[name]),
                "--state-dir", str(self.work / f"state-{name}"), "--seed", str(seed)]
        log = open(logs / f"{name}.log", "a")
        self.procs[name] = subprocess.Popen(
            self.net.prefix(host) + command, stdout=log, stderr=subprocess.STDOUT,
            env={**os.environ, "RUST_LOG": LOG_FILTER})

    def stop(self, name, sig=signal.SIGTERM):
        proc = self.procs.pop(name)
        proc.send_signal(sig)
        proc.wait(timeout=30)

    def get(self, path, timeout=2.0):
        with urllib.request.urlopen(self.http + path, timeout=timeout) as r:
            return json.load(r)

    def put(self, path, body):
        token = (self.work / "server-state/token").read_text().strip()
        request = urllib.request.Request(
            self.http + path, data=json.dumps(body).encode(), method="PUT",
            headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=10) as r:
            return json.load(r)

    def serving(self):
        try:
            with urllib.request.urlopen(self.http + "/healthz", timeout=2):
                return True
        except OSError:
            return False

    def online(self):
        try:
            team = self.get("/api/v1/team")
        except (OSError, urllib.error.URLError, ValueError):
            return set()
        return {r["robot"] for r in team["robots"] if r["online"]}

    def wait(self, what, test, timeout):
        """Seconds until `test()` holds; fails the run after `timeout`."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if test():
                return time.monotonic() - t0
            time.sleep(0.05)
        raise AssertionError(f"{what}: not within {timeout} s")

    def record(self, fault, assertion, measured, ok=True):
        self.results.append((fault, assertion, measured, ok))
        print(f"  {'ok' if ok else 'FAILED'}: {fault}: {assertion} ({measured})", flush=True)
        assert ok, f"{fault}: {assertion}: {measured}"

    def zenoh_session(self, who, endpoint=None):
        conf = zenoh.Config.from_file(str(self.configs[who]))
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint or self.net.router_endpoint()]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        return zenoh.open(conf)


def security(m):
    """What a robot's certificate lets it do through the router."""
    prefix = f"datcos/@v1/{TEAM}"
    with m.zenoh_session("server") as coach, m.zenoh_session("rogue") as rogue, \
            m.zenoh_session("r3") as r3:
        heard = []
        coach.declare_subscriber(f"{prefix}/*/event",
                                 lambda s: heard.append(s.payload.to_bytes()))
        time.sleep(1.0)
        forged = json.dumps({"v": 1, "team": TEAM, "robot": "r1", "seq": 1, "forged": True})
        rogue.put(f"{prefix}/r1/event", forged)
        r3.put(f"{prefix}/r1/event", forged)
        time.sleep(1.5)
        got = sum(b"forged" in payload for payload in heard)
        m.record("access control", "a forged event under another robot's prefix is dropped",
                 f"{got} of 2 forgeries reached the server's subscriber; "
                 f"{len(heard)} real events did", got == 0 and len(heard) > 0)
        # Nor does it hear another robot's telemetry.
        overheard, coach_heard = [], []
        r3.declare_subscriber(f"{prefix}/r1/health", lambda s: overheard.append(1))
        coach.declare_subscriber(f"{prefix}/r1/health", lambda s: coach_heard.append(1))
        time.sleep(2.5)
        m.record("access control", "a robot cannot read another robot's data",
                 f"r1's health heard by r3: {len(overheard)}, by the server: {len(coach_heard)}",
                 not overheard and coach_heard)
        # A robot sees the server's liveliness token (and so knows the
        # coach is there); a token of its own under the server's key is
        # not passed on.
        coach_seen = len(list(r3.liveliness().get(f"{prefix}/server/@alive", timeout=2.0)))
        forged_tokens = []
        coach.liveliness().declare_subscriber(f"{prefix}/server/@alive",
                                              lambda s: forged_tokens.append(1))
        time.sleep(0.5)
        fake = r3.liveliness().declare_token(f"{prefix}/server/@alive")
        time.sleep(1.0)
        fake.undeclare()
        m.record("access control", "a robot sees the server's token and cannot forge one",
                 f"server tokens seen by r3: {coach_seen}; forged ones heard by the server: "
                 f"{len(forged_tokens)}", coach_seen == 1 and not forged_tokens)
        by_robot = len(list(r3.get(f"{prefix}/r1/config", timeout=2.0)))
        by_server = len(list(coach.get(f"{prefix}/r1/config", timeout=2.0)))
        m.record("access control", "only the server may query a robot's config",
                 f"replies: robot r3 {by_robot}, server {by_server}",
                 by_robot == 0 and by_server == 1)
    # A client with no certificate does not get a link at all.
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([m.net.router_endpoint()]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    try:
        zenoh.open(conf).close()
        refused = False
    except zenoh.ZError:
        refused = True
    m.record("TLS", "a client without the team's certificate cannot connect", "refused" if refused else "connected", refused)
    # A robot with a certificate the rules do not name runs, unheard.
    m.start("rogue")
    log = m.work / "logs" / "rogue.log"
    m.wait("the rogue agent running", lambda: "robot datcos/r4 starts" in log.read_text(), 20)
    time.sleep(2)
    online = m.online()
    m.stop("rogue")
    m.record("access control", "a robot whose certificate no rule names is never seen",
             f"the rogue r4 runs; online: {sorted(online)}", online == set(ROBOTS))


def router_restart(m):
    m.stop("router", signal.SIGKILL)
    m.wait("robots offline after the router went", lambda: not m.online(), 10)
    m.start("router")
    back = m.wait("robots back after the router restart", lambda: m.online() == set(ROBOTS), 15)
    m.record("router restarted (SIGKILL)", "every robot back within 3 s", f"{back:.2f} s", back <= 3.0)


def now_us():
    return time.time_ns() // 1000


def link_down(m):
    boot_us = m.get("/api/v1/robots/r2")["last_health"]["boot_unix_us"]
    time.sleep(max(0.0, boot_us / 1e6 + LINK_CUT_AT_S - time.time()))
    down_us = now_us()
    m.net.link("r2", up=False)
    gone = m.wait("r2 offline", lambda: "r2" not in m.online(), 10)
    m.record("r2's link down for 10 s", "offline shown within 2 s", f"{gone:.2f} s", gone <= 2.0)
    before = m.get("/api/v1/robots/r2")["events_received"]
    time.sleep(10 - gone)
    m.net.link("r2", up=True)
    m.outage = (down_us, now_us())
    back = m.wait("r2 back", lambda: "r2" in m.online(), 20)
    m.record("r2's link down for 10 s", "back after the link returns", f"{back:.2f} s")
    # Its outage's events come after (their order is checked in the recordings).
    m.wait("r2's outage events", lambda: m.get("/api/v1/robots/r2")["missing_seqs"] == 0
           and m.get("/api/v1/robots/r2")["events_received"] > before, 20)
    # The recorder flushes every second: what the outage brought is on disk
    # before the next fault kills the server.
    time.sleep(1.5)


def running(m, robot):
    """The thresholds version `robot` says it runs (its last health)."""
    health = m.get(f"/api/v1/robots/{robot}").get("last_health") or {}
    return health.get("thresholds_version")


def server_kill(m, version):
    m.stop("server", signal.SIGKILL)
    cut = sorted(m.records.glob("*.mcap"))
    m.start("server")
    m.wait("server serving", lambda: bool(m.online()), 20)
    recovered = sorted(m.records.glob("*-recovered.mcap"))
    m.record("server SIGKILL and restart", "the cut recording recovered at start",
             f"{len(cut)} file(s) before, {len(recovered)} recovered, "
             f"{len(list(m.records.glob('*.mcap.cut')))} kept aside", len(recovered) >= 1)
    team = m.get("/api/v1/thresholds")
    m.wait("the robots' health", lambda: all(running(m, r) for r in ROBOTS), 5)
    applied = {r: running(m, r) for r in ROBOTS}
    m.record("server SIGKILL and restart", "thresholds intact (server and robots)",
             f"version {team['version']}, robots run "
             + ", ".join(f"{r} {v}" for r, v in applied.items()),
             team["version"] == version and all(v == version for v in applied.values()))
    m.wait("recording resumed", lambda: any(f["recording"] for f in m.get("/api/v1/recordings")), 10)
    m.record("server SIGKILL and restart", "recording resumes", "a new file is being written")


def disk_full(m):
    filler = m.records / "filler"
    with open(filler, "wb") as f:
        try:
            while True:
                f.write(b"\0" * (1 << 20))
                f.flush()
        except OSError:
            pass
    alert = lambda: [a for a in m.get("/api/v1/team")["alerts"] if a["kind"] == "recording"]
    took = m.wait("the recording alert", lambda: bool(alert()), 10)
    reason = alert()[0].get("reason", "")
    m.record("recording disk full", "a clear error and alert", f"after {took:.2f} s: {reason}",
             "No space left" in reason)
    with ws_connect(f"ws://{m.http.removeprefix('http://')}/api/v1/live?types=state") as ws:
        frames = [json.loads(ws.recv(timeout=3)) for _ in range(20)]
    m.record("recording disk full", "live view and REST keep working",
             f"{len(frames)} live state frames, /api/v1/team answers", all(f["type"] == "state" for f in frames))
    time.sleep(3)
    filler.unlink()
    cleared = m.wait("recording resumed", lambda: not alert(), 10)
    m.record("recording disk full", "recording resumes when space returns", f"{cleared:.2f} s after")


def live_flood(m):
    address = f"ws://{m.http.removeprefix('http://')}/api/v1/live"
    idle = contextlib.ExitStack()
    for _ in range(30):
        # They read nothing; closing does not wait for the server's goodbye.
        idle.enter_context(ws_connect(address, ping_interval=None, close_timeout=0.2))
    stop = threading.Event()
    sent = [0]

    closed = []

    def flood():
        try:
            with ws_connect(address) as ws:
                while not stop.is_set():
                    ws.send(json.dumps({"types": ["state", "event"], "state_hz": 50}))
                    sent[0] += 1
        except ConnectionClosed as e:
            closed.append(str(e))

    flooder = threading.Thread(target=flood, daemon=True)
    flooder.start()
    time.sleep(1)
    with ws_connect(address + "?types=state") as watcher:
        t0 = time.monotonic()
        frames = [watcher.recv(timeout=3) for _ in range(100)]
        rate = len(frames) / (time.monotonic() - t0)
    t0 = time.monotonic()
    with urllib.request.urlopen(m.http + "/healthz", timeout=2) as r:
        r.read()
    health_ms = (time.monotonic() - t0) * 1000
    stop.set()
    flooder.join(timeout=5)
    idle.close()
    m.record("a client flooding the live stream", "others still served, REST answers",
             f"{sent[0]} filter messages sent by the flooder"
             f"{' (then cut off by the server)' if closed else ''}; 30 clients not reading; "
             f"a watcher got {rate:.0f} frames/s; /healthz in {health_ms:.0f} ms",
             rate > 20 and health_ms < 1000)


def venue(m):
    """The team's router joined to a venue router; the league view reads
    every team through it."""
    tls, host = m.work / "tls", m.net.coach_ip
    sh(str(ROOT / "deploy/zenoh/make-certs.sh"), str(tls), "venue", host, "league")
    make = [sys.executable, str(ROOT / "deploy/zenoh/make-config.py")]
    m.configs["venue"] = m._write("venue.json5", make + [
        "venue", "--teams", f"{TEAM},rivals", "--tls", str(tls), "--listen", f"tls/{host}:7448"])
    m.configs["router"] = m._write("team-router.json5", make + [
        "team-router", "--team", TEAM, "--robots", ",".join(ROBOTS), "--tls", str(tls),
        "--venue", f"tls/{host}:7448", "--listen", f"tls/{host}:7447"])
    m.start("venue")
    m.stop("router")
    m.start("router")
    try:
        back = m.wait("robots back behind the team router", lambda: m.online() == set(ROBOTS), 30)
    except AssertionError as e:
        # Whether the server, or the robots, never came back.
        alerts = [a["kind"] for a in m.get("/api/v1/team")["alerts"] if a["robot"] == "server"]
        raise AssertionError(f"{e}; online: {sorted(m.online())}; the server's alerts: {alerts}")
    seconds = 5
    out = sh(sys.executable, str(ROOT / "deploy/zenoh/league_view.py"), "--connect",
             f"tls/{host}:7448", "--tls", str(tls), "--seconds", str(seconds), "--json").stdout
    seen = {r["robot"]: r for r in json.loads(out) if r["team"] == TEAM}
    healthy = [r for r, v in seen.items() if v["online"] and v["loop_hz"]]
    m.record("venue", "the league view reads every team's robots through the venue router",
             f"team router joined, robots back in {back:.2f} s; league view heard "
             f"{sorted(healthy)} online with health in {seconds} s",
             sorted(healthy) == ROBOTS)
    m.configs["league"] = m._write("league.json5", make + [
        "robot", "--team", "venue", "--name", "league", "--tls", str(tls)])
    with m.zenoh_session("league", f"tls/{host}:7448") as league:
        replies = len(list(league.get(f"datcos/@v1/{TEAM}/r1/config", timeout=2.0)))
    m.record("venue", "the league view may read, not query a robot's config",
             f"config replies to the league: {replies}", replies == 0)


def seq_check(m):
    """Every seq each agent sent, against what the recordings hold."""
    sent = {}
    for robot in ROBOTS:
        m.stop(robot)
        log = (m.work / "logs" / f"{robot}.log").read_text()
        stops = [line for line in log.splitlines() if " stopped " in line and "events=" in line]
        sent[robot] = int(stops[-1].split("events=")[1].split()[0])
    time.sleep(2)
    # What the server made of each robot, to tell a lost event from one
    # received and not recorded.
    views = {r: m.get(f"/api/v1/robots/{r}") for r in ROBOTS}
    m.stop("server")
    recorded = {r: [] for r in ROBOTS}
    files = sorted(m.records.glob("*.mcap"))
    times = []
    for path in files:
        for schema, data, log_time in recorded_messages(path):
            times.append(log_time)
            if schema == "datcos.Event":
                event = json.loads(data)
                recorded[event["robot"]].append((log_time, event["seq"], event["t_unix_us"]))
    times.sort()
    gap_s = max(b - a for a, b in zip(times, times[1:])) / 1e9
    m.record("end of the match", "the recordings are continuous across every fault",
             f"{len(times)} messages in {len(files)} files, longest silence {gap_s:.2f} s",
             gap_s < 5.0)
    again = {r: (m.work / "logs" / f"{r}.log").read_text().count("declaring the publishers again")
             for r in ROBOTS}
    m.record("end of the match", "publishers declared again (the coach seen, nobody matching for 5 s)",
             ", ".join(f"{r} {n}" for r, n in again.items()))
    for robot in ROBOTS:
        seqs = {seq for _, seq, _ in recorded[robot]}
        missing = sorted(set(range(1, sent[robot] + 1)) - seqs)
        m.record("end of the match", f"{robot}: every event seq sent is recorded",
                 f"sent {sent[robot]}, recorded {len(seqs)} distinct in {len(files)} files, "
                 f"missing {missing[:10]}; the server received {views[robot]['events_received']}, "
                 f"{views[robot]['missing_seqs']} missing", sent[robot] > 0 and not missing)
    # r2's events of its outage: recorded after the link came back, in order.
    down_us, up_us = m.outage
    first = {}  # seq: when its first copy was recorded
    for log_ns, seq, t_us in recorded["r2"]:
        if down_us + 1_500_000 < t_us < up_us:
            first[seq] = min(log_ns, first.get(seq, log_ns))
    outage = sorted((log_ns, seq) for seq, log_ns in first.items())
    arrived_after = all(log_ns // 1000 >= up_us for log_ns, _ in outage)
    in_order = [seq for _, seq in outage] == sorted(seq for _, seq in outage)
    m.record("r2's link down for 10 s", "its outage events delivered after, in order",
             f"{len(outage)} events made while cut off, each first recorded after the link returned: "
             f"{arrived_after}, in seq order: {in_order}", outage and arrived_after and in_order)


def recorded_messages(path):
    """(schema name, payload, log time) of a recording, read up to any damage."""
    with open(path, "rb") as f:
        try:
            for schema, _, message in make_reader(f).iter_messages(log_time_order=False):
                yield schema.name if schema else "", message.data, message.log_time
        except McapError as e:
            raise AssertionError(f"{path.name}: unreadable recording: {e}") from e


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", required=True, help="directory of datcos-server and datcos-agent")
    parser.add_argument("--zenohd", required=True, help="the stock zenohd")
    parser.add_argument("--loopback", action="store_true", help="no namespaces")
    parser.add_argument("--keep", action="store_true",
                        help="keep the logs and recordings when every check passed too")
    args = parser.parse_args()
    net = Network(args.loopback)
    work = Path(tempfile.mkdtemp(prefix="datcos-faults-"))
    mounted = False
    m = None
    keep = args.keep
    try:
        (work / "recordings").mkdir()
        try:
            sh("mount", "-t", "tmpfs", "-o", "size=48m", "tmpfs", str(work / "recordings"))
            mounted = True
        except (subprocess.CalledProcessError, FileNotFoundError) as e:
            print(f"no small disk for the recordings ({e}): the disk-full fault is left out")
        m = Match(args, net, work)
        if net.loopback:
            net.proxy = CuttableProxy(("127.0.0.1", 7447))
        print(f"hosts: {'loopback' if net.loopback else 'network namespaces on a bridge'}; "
              f"work in {work}", flush=True)
        m.start("router")
        time.sleep(0.5)
        m.start("server")
        m.wait("the server serving", m.serving, 20)
        for robot in ROBOTS:
            m.start(robot)
        start = m.wait("every robot online", lambda: m.online() == set(ROBOTS), 30)
        m.record("start", "three robots online through TLS and access control", f"{start:.2f} s")
        booted = [r for r in ROBOTS if "from=Server" in (m.work / "logs" / f"{r}.log").read_text()]
        m.record("access control", "each robot fetches its own thresholds from the server at boot",
                 f"booted from the server: {booted}", booted == ROBOTS)
        m.wait("events flowing", lambda: all(
            m.get(f"/api/v1/robots/{r}")["events_received"] > 0 for r in ROBOTS), 30)
        security(m)
        team = m.get("/api/v1/thresholds")
        team["observer"]["di_deadband_a_per_s"] = round(team["observer"]["di_deadband_a_per_s"] * 1.1, 6)
        answer = m.put("/api/v1/thresholds", team)
        m.wait("thresholds applied", lambda: all(
            running(m, r) == answer["version"] for r in ROBOTS), 10)
        router_restart(m)
        link_down(m)
        server_kill(m, answer["version"])
        if mounted:
            disk_full(m)
        live_flood(m)
        venue(m)
        seq_check(m)
    except BaseException:
        keep = True
        raise
    finally:
        if m:
            for name in list(m.procs):
                m.procs[name].kill()
        if mounted:
            if keep:
                # The small disk goes with the run: its files stay beside it.
                shutil.copytree(work / "recordings", work / "recordings-kept")
            sh("umount", str(work / "recordings"), check=False)
        net.teardown()
        if keep:
            print(f"\nthe processes' logs and recordings are kept in {work}")
    width = max(len(r[0]) for r in m.results)
    print("\nfaults survived:")
    for fault, assertion, measured, ok in m.results:
        print(f"  {'ok ' if ok else 'BAD'} {fault:<{width}}  {assertion}: {measured}")
    if not keep:
        # Every check passed (a failure raised before this): nothing to look at.
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
