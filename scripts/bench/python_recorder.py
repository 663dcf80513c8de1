"""A plain Zenoh-to-MCAP recorder, the yardstick for the server's joined
mode: one client session on the router, one subscriber of a team's keys,
each sample written as it comes to an MCAP file (zstd chunks, one channel
per key, no schema), counted. It stops on SIGTERM and prints its count.

    python3 scripts/bench/python_recorder.py --connect tcp/127.0.0.1:7447 --team bench --out FILE
"""

import argparse
import signal
import threading
import time

import zenoh
from mcap.writer import CompressionType, Writer


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", required=True)
    parser.add_argument("--team", default="datcos")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    lock = threading.Lock()
    out = open(args.out, "wb")
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start()
    channels = {}
    count = [0]

    def on_sample(sample):
        key = str(sample.key_expr)
        now = time.time_ns()
        with lock:
            channel = channels.get(key)
            if channel is None:
                channel = channels[key] = writer.register_channel(key, "json", 0)
            writer.add_message(channel, now, sample.payload.to_bytes(), now)
            count[0] += 1

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{args.connect}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    subscriber = session.declare_subscriber(f"datcos/@v1/{args.team}/**", on_sample)
    print("ready", flush=True)
    while not stop.wait(0.2):
        pass
    subscriber.undeclare()
    session.close()
    with lock:
        writer.finish()
        out.close()
        print(f"recorded {count[0]}", flush=True)


if __name__ == "__main__":
    main()
