"""A third-party reader of the recordings: the Python `mcap` library reads
a recording of the demo (tests/data/review-match.mcap, or the files given),
and every message of every channel decodes as JSON that its channel's
JSON Schema accepts. Prints a line per schema; exits non-zero on the first
message that does not hold."""

import json
import sys
from collections import Counter
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]


def check(path: Path) -> Counter:
    counts: Counter = Counter()
    validators = {}
    with path.open("rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json", channel.topic
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            if schema.id not in validators:
                document = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(document)
                validators[schema.id] = jsonschema.Draft202012Validator(document)
            payload = json.loads(message.data)
            errors = sorted(validators[schema.id].iter_errors(payload), key=str)
            if errors:
                sys.exit(f"{path.name}: {channel.topic} seq {message.sequence}: {errors[0].message}")
            counts[schema.name] += 1
    return counts


def main() -> None:
    paths = [Path(p) for p in sys.argv[1:]] or [ROOT / "tests/data/review-match.mcap"]
    for path in paths:
        counts = check(path)
        for name, n in sorted(counts.items()):
            print(f"{path.name}: {n} {name} messages, each valid against its schema")
        expected = {"datcos.WheelState", "datcos.Event", "datcos.Snapshot", "datcos.Health", "datcos.Pose"}
        missing = expected - counts.keys()
        if missing:
            sys.exit(f"{path.name}: no messages of {sorted(missing)}")


if __name__ == "__main__":
    main()
