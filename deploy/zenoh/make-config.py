#!/usr/bin/env python3
"""Writes the zenohd and session configurations of a team (or a venue).

    deploy/zenoh/make-config.py coach  --team T --robots r1,r2 --tls DIR [--listen EP]
    deploy/zenoh/make-config.py robot  --team T --name r1 --tls DIR
    deploy/zenoh/make-config.py server --team T --tls DIR
    deploy/zenoh/make-config.py venue  --teams a,b --tls DIR [--listen EP]
    deploy/zenoh/make-config.py team-router --team T --robots r1,r2 --tls DIR --venue EP

`coach` is the team's router: TLS with client certificates, and access
control that lets each robot publish only under datcos/@v1/<team>/<robot>/
and lets only the server query a robot's `config`. Subjects are the
certificates' common names made by make-certs.sh. The output is JSON5 on
stdout; deploy/zenoh/*.json5 are this script's output for the examples in
deploy/zenoh/README.md (a test compares them).
"""

import argparse
import json
import sys

# Every message kind the access control knows.
ALL_MESSAGES = [
    "put", "delete", "declare_subscriber", "query", "reply",
    "declare_queryable", "liveliness_token", "liveliness_query",
    "declare_liveliness_subscriber",
]


def team_keys(team):
    # `**` does not cross a verbatim chunk such as @alive: it is named.
    base = f"datcos/@v1/{team}"
    return [f"{base}/**", f"{base}/*/@alive"]


# Every team's keys. A declaration is allowed when a rule's key holds all
# of it: a league view's `datcos/@v1/*/*/health` is in these, not in one
# team's.
ALL_TEAMS = ["datcos/@v1/**", "datcos/@v1/*/*/@alive"]

# Hearing of others' subscriptions, queryables and presence queries:
# without it a session does not send what they want. It reveals only key
# expressions.
INTEREST = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber",
            "liveliness_query"]


def tls_block(d, listen_name=None, connect_name=None):
    block = {"root_ca_certificate": f"{d}/ca.pem"}
    if listen_name:
        block["listen_certificate"] = f"{d}/{listen_name}.pem"
        block["listen_private_key"] = f"{d}/{listen_name}.key"
    if connect_name:
        block["connect_certificate"] = f"{d}/{connect_name}.pem"
        block["connect_private_key"] = f"{d}/{connect_name}.key"
    # Both ends: the router asks for a certificate, a client presents one.
    block["enable_mtls"] = True
    # Links close when a certificate expires: a revoked robot is out at the
    # end of its certificate at the latest.
    block["close_link_on_expiration"] = True
    return {"link": {"tls": block}}


def team_acl(team, robots):
    rules, subjects, policies = [], [], []
    server = f"{team}.server"
    rules.append({
        "id": "team-all", "permission": "allow", "flows": ["ingress", "egress"],
        "messages": ALL_MESSAGES, "key_exprs": team_keys(team),
    })
    subjects.append({"id": "server", "cert_common_names": [server]})
    policies.append({"rules": ["team-all"], "subjects": ["server"]})
    # A robot hears of the server's subscriptions (wider than its own
    # prefix), and of a league view's: without them it sends nothing.
    rules.append({
        "id": "hear-interest", "permission": "allow", "flows": ["egress"],
        "messages": INTEREST, "key_exprs": ALL_TEAMS,
    })
    # A robot watches the server's liveliness token (it declares its
    # publishers again when the coach is there and nobody matches them); it
    # may not declare that token itself.
    coach_token = [f"datcos/@v1/{team}/server/@alive"]
    rules += [
        {"id": "coach-watch", "permission": "allow", "flows": ["ingress"],
         "messages": ["declare_liveliness_subscriber", "liveliness_query"], "key_exprs": coach_token},
        {"id": "coach-seen", "permission": "allow", "flows": ["egress"],
         "messages": ["liveliness_token", "reply"], "key_exprs": coach_token},
    ]
    for robot in robots:
        prefix = f"datcos/@v1/{team}/{robot}"
        rules += [
            {
                # Its own key space, both ways: publish, its queryables and
                # replies, its liveliness token, its `cmd` subscription.
                "id": f"{robot}-own", "permission": "allow",
                "flows": ["ingress", "egress"],
                "messages": ["put", "declare_subscriber", "declare_queryable",
                             "reply", "liveliness_token"],
                "key_exprs": [f"{prefix}/**", f"{prefix}/@alive"],
            },
            {
                # Queries on its config and event history reach it; it may
                # not send them (only the server queries `config`).
                "id": f"{robot}-queried", "permission": "allow",
                "flows": ["egress"], "messages": ["query"],
                "key_exprs": [f"{prefix}/**"],
            },
            {
                # At boot it fetches its thresholds from the server.
                "id": f"{robot}-boot", "permission": "allow",
                "flows": ["ingress", "egress"],
                "messages": ["query", "reply", "declare_queryable"],
                "key_exprs": [f"datcos/@v1/{team}/server/thresholds/{robot}"],
            },
        ]
        subjects.append({"id": robot, "cert_common_names": [f"{team}.{robot}"]})
        policies.append({
            "rules": [f"{robot}-own", f"{robot}-queried", f"{robot}-boot",
                      "hear-interest", "coach-watch", "coach-seen"],
            "subjects": [robot],
        })
    return {
        "enabled": True, "default_permission": "deny",
        "rules": rules, "subjects": subjects, "policies": policies,
    }


def router_base(listen, tls_dir, cert):
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        # A match field's WiFi is shared: nobody is found by multicast.
        "scouting": {"multicast": {"enabled": False}},
        # The router's own state (its configuration, its sessions) is no
        # one's to read over the network.
        "adminspace": {"enabled": False},
        "transport": {
            "unicast": {"compression": {"enabled": True}},
            "link": {
                # Each side closes a silent link after the other's lease: a
                # robot out of reach notices within a second, as the
                # router does (Zenoh's own is 10 s).
                # A link's data queue of 16 batches (2 by default) rides out
                # a busy machine's scheduling at full-rate wheel states, 1 MiB
                # at most; see README.md.
                "tx": {"lease": 1000, "queue": {"size": {"data": 16}}},
                **tls_block(tls_dir, listen_name=cert)["link"],
            },
        },
    }


def coach(args):
    config = router_base(args.listen, args.tls, f"{args.team}.router")
    config["access_control"] = team_acl(args.team, args.robots)
    return config, (
        f"zenohd of team {args.team}'s coach laptop: TLS with client "
        "certificates, and access control by certificate name.\n"
        f"Robots: {', '.join(args.robots)}; the server is {args.team}.server."
    )


def team_router(args):
    config, _ = coach(args)
    config["connect"] = {"endpoints": [args.venue]}
    # The venue router presents its own certificate; this one answers with
    # the team router's.
    own = f"{args.tls}/{args.team}.router"
    config["transport"]["link"]["tls"]["connect_certificate"] = f"{own}.pem"
    config["transport"]["link"]["tls"]["connect_private_key"] = f"{own}.key"
    acl = config["access_control"]
    # The venue router forwards the team's data to and from the league.
    # The league view's subscriptions come in through it, and are wider than
    # the team's key space.
    acl["rules"].append({
        "id": "venue-interest", "permission": "allow", "flows": ["ingress"],
        "messages": INTEREST, "key_exprs": ALL_TEAMS,
    })
    acl["subjects"].append({"id": "venue", "cert_common_names": ["venue.router"]})
    acl["policies"].append({"rules": ["team-all", "venue-interest"], "subjects": ["venue"]})
    return config, (
        f"zenohd of team {args.team} at a venue: its own robots and server as "
        f"on the coach laptop, and joined to the venue router at {args.venue}."
    )


def venue(args):
    config = router_base(args.listen, args.tls, "venue.router")
    rules, subjects, policies = [], [], []
    for team in args.teams:
        rules.append({
            "id": f"{team}-all", "permission": "allow",
            "flows": ["ingress", "egress"], "messages": ALL_MESSAGES,
            "key_exprs": team_keys(team),
        })
        subjects.append({"id": team, "cert_common_names": [f"{team}.router"]})
        policies.append({"rules": [f"{team}-all", "hear-interest"], "subjects": [team]})
    rules.append({
        "id": "hear-interest", "permission": "allow", "flows": ["egress"],
        "messages": INTEREST, "key_exprs": ALL_TEAMS,
    })
    # The league view reads every team's health, events and presence; it
    # writes nothing and queries nothing.
    rules.append({
        "id": "league-read", "permission": "allow", "flows": ["ingress", "egress"],
        "messages": ["declare_subscriber", "put", "declare_liveliness_subscriber",
                     "liveliness_token", "liveliness_query"],
        "key_exprs": ["datcos/@v1/*/*/health", "datcos/@v1/*/*/event",
                      "datcos/@v1/*/*/@alive"],
    })
    subjects.append({"id": "league", "cert_common_names": ["venue.league"]})
    policies.append({"rules": ["league-read"], "subjects": ["league"]})
    config["access_control"] = {
        "enabled": True, "default_permission": "deny",
        "rules": rules, "subjects": subjects, "policies": policies,
    }
    return config, (
        "zenohd of a venue: each team's router joins it, each team's data "
        "stays in its own key space,\nand the league view reads every team's "
        "health and events. Teams: " + ", ".join(args.teams) + "."
    )


def robot(args):
    return {"transport": tls_block(args.tls, connect_name=f"{args.team}.{args.name}")}, (
        f"Session of robot {args.name}: datcos-agent --zenoh-config FILE "
        "--connect tls/ROUTER:7447"
    )


def server(args):
    return {"transport": tls_block(args.tls, connect_name=f"{args.team}.server")}, (
        "Session of the team's server: datcos-server --zenoh-config FILE "
        "--zenoh-connect tls/ROUTER:7447"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="kind", required=True)
    names = lambda text: [n for n in text.split(",") if n]
    for kind in ["coach", "team-router", "venue", "robot", "server"]:
        p = sub.add_parser(kind)
        p.add_argument("--tls", required=True, help="directory of make-certs.sh's files")
        if kind != "venue":
            p.add_argument("--team", required=True)
        if kind in ("coach", "team-router"):
            p.add_argument("--robots", required=True, type=names)
        if kind == "team-router":
            p.add_argument("--venue", required=True, help="the venue router's endpoint")
        if kind == "venue":
            p.add_argument("--teams", required=True, type=names)
        if kind in ("coach", "team-router", "venue"):
            p.add_argument("--listen", default="tls/[::]:7447")
        if kind == "robot":
            p.add_argument("--name", required=True)
    args = parser.parse_args()
    make = {"coach": coach, "team-router": team_router, "venue": venue,
            "robot": robot, "server": server}[args.kind]
    config, about = make(args)
    command = " ".join(["deploy/zenoh/make-config.py"] + sys.argv[1:])
    for line in about.split("\n"):
        print(f"// {line}")
    print(f"// Made by: {command}")
    print(json.dumps(config, indent=2))


if __name__ == "__main__":
    main()
