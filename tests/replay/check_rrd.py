"""Reads a grainflow replay (.rrd) with the matching Python rerun-sdk and checks it against the
recording it came from: `rerun rrd verify` passes, the entity paths are the documented ones, the
number of logged frames is as expected, the static grain radii equal D/2 from the recording's
header, (optionally) every series has one point per replayed step, and (optionally) which
grains share a network colour at a given step.

Usage:
  python check_rrd.py REPLAY.rrd RECORDING.mcap --frames N [--series-points M]
        [--clusters "0,1,2;4,5" --idle "3" --at-step 2]
Exits non-zero with a message naming the first mismatch.
"""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import rerun.experimental as rre
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

ENTITIES = {"/cell", "/grains", "/grains/images", "/contacts"}
SERIES = {"p_s", "p_bc", "p_k", "temperature", "sweeps", "max_overlap"}


def fail(msg: str) -> None:
    print(f"replay check FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def header_of(mcap_path: Path):
    with open(mcap_path, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/grainflow/run"]
        ):
            return msg
    fail(f"{mcap_path}: no run header")


def column(chunk, name):
    batch = chunk.to_record_batch()
    return batch.column(batch.schema.get_field_index(name))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rrd", type=Path)
    ap.add_argument("mcap", type=Path)
    ap.add_argument("--frames", type=int, required=True)
    ap.add_argument("--series-points", type=int, default=None)
    ap.add_argument("--clusters", default="")
    ap.add_argument("--idle", default="")
    ap.add_argument("--at-step", type=int, default=0)
    ap.add_argument("--rerun", default=str(Path(sys.executable).parent / "rerun"))
    a = ap.parse_args()

    verify = subprocess.run([a.rerun, "rrd", "verify", str(a.rrd)], capture_output=True, text=True)
    if verify.returncode != 0:
        fail(f"rerun rrd verify: {verify.stderr.strip()}")

    header = header_of(a.mcap)
    diameters = np.array(header.scene.diameter)
    store = rre.RrdReader(a.rrd).store()
    entities = set()
    radii = None
    frame_steps = set()
    colours_at = None
    series_points = {}
    for chunk in store.stream():
        path = chunk.entity_path
        entities.add(path)
        if path.startswith("/series/") and not chunk.is_static:
            series_points.setdefault(path, set()).update(column(chunk, "step").to_pylist())
        if path == "/grains" and chunk.is_static:
            radii = np.array(column(chunk, "Points2D:radii").to_pylist()[0])
        elif path == "/grains":
            names = chunk.to_record_batch().schema.names
            if "strain" in names:
                fail("strain is logged as a duration timeline (the viewer would show seconds)")
            steps = column(chunk, "step").to_pylist()
            micro = column(chunk, "microstrain").to_pylist()
            per_step = header.scene.shear_rate * header.scene.dt
            for s, m in zip(steps, micro):
                if m != round(s * per_step * 1e6):
                    fail(f"step {s}: microstrain {m}, expected {round(s * per_step * 1e6)}")
            colours = column(chunk, "Points2D:colors").to_pylist()
            for s, c in zip(steps, colours):
                frame_steps.add(s)
                if s == a.at_step:
                    colours_at = c
    missing = ENTITIES - entities
    if missing:
        fail(f"entity paths missing: {sorted(missing)}; found {sorted(entities)}")
    missing = {f"/series/{s}" for s in SERIES} - entities
    if missing:
        fail(f"series missing: {sorted(missing)}")
    if a.series_points is not None:
        for name in sorted(SERIES):
            got = len(series_points.get(f"/series/{name}", ()))
            if got != a.series_points:
                fail(f"/series/{name} has {got} points, expected {a.series_points}")
    if len(frame_steps) != a.frames:
        fail(f"{len(frame_steps)} logged frames, expected {a.frames}")
    if radii is None or len(radii) != len(diameters) or not np.array_equal(radii, (diameters / 2).astype(np.float32)):
        fail(f"radii {radii} differ from D/2 = {diameters / 2}")
    if a.clusters:
        if colours_at is None:
            fail(f"no frame at step {a.at_step}")
        groups = [[int(g) for g in grp.split(",")] for grp in a.clusters.split(";")]
        seen = []
        for grp in groups:
            cs = {colours_at[g] for g in grp}
            if len(cs) != 1:
                fail(f"grains {grp} (one cluster) have colours {cs}")
            seen.append(cs.pop())
        if len(set(seen)) != len(seen):
            fail(f"distinct clusters share a colour: {seen}")
        idle = {colours_at[int(g)] for g in a.idle.split(",") if g}
        if idle & set(seen):
            fail("an idle grain has a cluster colour")
    print(f"replay check: {a.rrd.name}: verified, {len(entities)} entities, {len(frame_steps)} frames, radii = D/2")
    print("replay: 1 passed, 0 failed")


if __name__ == "__main__":
    main()
