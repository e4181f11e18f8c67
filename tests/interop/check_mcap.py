"""Third-party reader check: decode a grainflow recording with the PyPI packages `mcap` and
`mcap-protobuf-support`, using only the schema embedded in the file (no generated Python code),
and compare every value with what the Rust writer says it wrote.

Usage: python check_mcap.py DIR   (DIR holds interop.mcap and expected.json from the Rust
example `interop_fixture`). Exits non-zero with a message naming the first mismatch.
"""

import json
import math
import sys
from pathlib import Path

from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def fail(msg: str) -> None:
    print(f"interop FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def same(a, b) -> bool:
    """Exact equality, float bits included (JSON carries the shortest round-trip repr)."""
    if isinstance(b, float) or isinstance(a, float):
        return float(a) == float(b) and math.copysign(1, float(a)) == math.copysign(1, float(b))
    return a == b


def compare(path: str, got, want) -> None:
    if isinstance(want, dict):
        for k, v in want.items():
            compare(f"{path}.{k}", getattr(got, k), v)
    elif isinstance(want, list):
        got = list(got)
        if len(got) != len(want):
            fail(f"{path}: {len(got)} values, expected {len(want)}")
        for n, (g, w) in enumerate(zip(got, want)):
            if not same(g, w):
                fail(f"{path}[{n}]: {g!r} != {w!r}")
    elif not same(got, want):
        fail(f"{path}: {got!r} != {want!r}")


def main() -> None:
    d = Path(sys.argv[1])
    want = json.loads((d / "expected.json").read_text())
    with open(d / "interop.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            fail("no summary section")
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        for topic, name in [("/grainflow/run", "grainflow.v1.RunHeader"), ("/grainflow/step", "grainflow.v1.Step")]:
            if topic not in topics:
                fail(f"topic {topic} missing; found {sorted(topics)}")
            schema = topics[topic]
            if schema.name != name or schema.encoding != "protobuf":
                fail(f"{topic}: schema {schema.name} ({schema.encoding})")
            fds = FileDescriptorSet.FromString(schema.data)
            files = sorted(fd.name for fd in fds.file)
            if files != ["grainflow/v1/run.proto", "grainflow/v1/step.proto"]:
                fail(f"{topic}: descriptor set holds {files}")
        steps = []
        header = None
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == "/grainflow/run":
                if message.log_time != 0:
                    fail(f"run header log_time {message.log_time}")
                header = decoded
            else:
                if message.log_time != decoded.step:
                    fail(f"step {decoded.step} has log_time {message.log_time}")
                steps.append(decoded)
        if header is None:
            fail("no run header")
        compare("header", header, want["header"])
        if len(steps) != len(want["steps"]):
            fail(f"{len(steps)} steps, expected {len(want['steps'])}")
        for got, w in zip(steps, want["steps"]):
            compare(f"step[{w['step']}]", got, w)
        attachments = [a.name for a in reader.iter_attachments()]
        if attachments != ["scene.toml"]:
            fail(f"attachments {attachments}")
    print(f"interop: {len(steps)} steps, {sum(len(s.grains.x) for s in steps)} grain rows and "
          f"{sum(len(s.contacts.i) for s in steps)} contact rows decoded from the embedded schema, all equal")
    print("interop: 1 passed, 0 failed")


if __name__ == "__main__":
    main()
