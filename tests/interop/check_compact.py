"""Third-party reader check of compact recordings (schema 2): with the PyPI `mcap` and
`mcap-protobuf-support` packages and the schema embedded in the file only, the project's
Python reader (python/grainflow_mcap.py) rebuilds every step's positions and its contacts'
normal, gap and pre-collision normal velocity in numpy from the formulas in
schemas/grainflow/v1/step.proto (`DerivedPositions`, `Contacts.derived_geometry`); they are
compared bit for bit with the full recording of the same run.

Usage: python check_compact.py FULL.mcap COMPACT.mcap [FULL2.mcap COMPACT2.mcap ...]
Exits non-zero naming the first mismatch.
"""

import sys
from pathlib import Path

import numpy as np

# The project's Python reader: its rebuild of the derived columns is what this check tests.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python"))
from grainflow_mcap import read, read_stored  # noqa: E402


def fail(msg: str) -> None:
    print(f"compact interop FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def bits(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def same(name: str, got, want) -> None:
    g, w = bits(got), bits(want)
    if g.shape != w.shape:
        fail(f"{name}: {g.shape} values, expected {w.shape}")
    bad = np.nonzero(g != w)[0]
    if bad.size:
        k = bad[0]
        fail(f"{name}[{k}]: {got[k]!r} != {want[k]!r} ({bad.size} of {g.size} differ)")


def check(full_path: str, compact_path: str) -> tuple[int, int, int]:
    h_full, full = read_stored(full_path)
    try:
        h, compact = read(compact_path)
    except ValueError as e:
        fail(f"{compact_path}: {e}")
    if (h_full.schema_major, h.schema_major) != (1, 2):
        fail(f"schema majors {h_full.schema_major}, {h.schema_major}: expected 1 (full) and 2 (compact)")
    if len(full) != len(compact):
        fail(f"{len(compact)} compact steps, {len(full)} full ones")
    derived_steps = derived_contacts = 0
    for s, ref in zip(compact, full):
        g, c, rg, rc = s.grains, s.contacts, ref.grains, ref.contacts
        derived_steps += g.HasField("derived_positions")
        derived_contacts += len(c.i) if c.derived_geometry else 0
        for name, got, want in [("x", g.x, rg.x), ("y", g.y, rg.y), ("vx", g.vx, rg.vx),
                                ("vy", g.vy, rg.vy), ("nx", c.nx, rc.nx), ("ny", c.ny, rc.ny),
                                ("gap", c.gap, rc.gap),
                                ("normal_velocity_pre", c.normal_velocity_pre, rc.normal_velocity_pre),
                                ("impulse", c.impulse, rc.impulse)]:
            same(f"step {s.step} {name}", np.array(got), np.array(want))
    if derived_steps == 0 or derived_contacts == 0:
        fail(f"{compact_path}: nothing was derived ({derived_steps} steps, {derived_contacts} contacts)")
    return len(compact), derived_steps, derived_contacts


def main() -> None:
    args = sys.argv[1:]
    if not args or len(args) % 2:
        fail("usage: check_compact.py FULL.mcap COMPACT.mcap [...]")
    for full, compact in zip(args[::2], args[1::2]):
        n, ds, dc = check(full, compact)
        print(f"compact interop: {compact}: {n} steps, positions of {ds} derived steps and "
              f"{dc} derived contacts rebuilt in numpy, all bit for bit equal to {full}")
    print(f"compact interop: {len(args) // 2} passed, 0 failed")


if __name__ == "__main__":
    main()
