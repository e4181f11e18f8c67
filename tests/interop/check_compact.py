"""Third-party reader check of compact recordings (schema 2): with the PyPI `mcap` and
`mcap-protobuf-support` packages and the schema embedded in the file only, rebuild every
step's positions and its contacts' normal, gap and pre-collision normal velocity in numpy from
the formulas in schemas/grainflow/v1/step.proto (`DerivedPositions`, `Contacts.derived_geometry`),
and compare them bit for bit with the full recording of the same run.

Usage: python check_compact.py FULL.mcap COMPACT.mcap [FULL2.mcap COMPACT2.mcap ...]
Exits non-zero naming the first mismatch.
"""

import math
import sys

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def fail(msg: str) -> None:
    print(f"compact interop FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def read(path: str):
    """(header, [step, ...]) as stored, decoded from the file's own schema."""
    header, steps = None, []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            if channel.topic == "/grainflow/run":
                header = decoded
            else:
                steps.append(decoded)
    return header, steps


def rem_euclid(a, b):
    """Rust's f64::rem_euclid: C fmod, then + |b| if negative."""
    r = np.fmod(a, b)
    return np.where(r < 0.0, r + abs(b), r)


def offset(scene, t: float) -> float:
    """Lees–Edwards offset δ(t) = (γ̇ L_y t) mod L_x (a result equal to L_x becomes 0)."""
    if scene.shear_rate == 0.0:
        return 0.0
    d = float(rem_euclid(np.float64(scene.shear_rate * scene.box_y * t), scene.box_x))
    return 0.0 if d >= scene.box_x else d


def wrap(scene, x, y, delta):
    """The simulator's wrap into the cell (LeesEdwardsBox::wrap), element-wise."""
    lx, ly = scene.box_x, scene.box_y
    x, y = x.copy(), y.copy()
    ky = np.floor(y / ly)
    m = ky != 0.0
    y[m] -= ky[m] * ly
    y[m & (y >= ly)] -= ly
    y[m & (y < 0.0)] = 0.0
    x[m] -= ky[m] * delta
    x = rem_euclid(x, lx)
    x[x >= lx] = 0.0
    return x, y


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
    h_full, full = read(full_path)
    h, compact = read(compact_path)
    if (h_full.schema_major, h.schema_major) != (1, 2):
        fail(f"schema majors {h_full.schema_major}, {h.schema_major}: expected 1 (full) and 2 (compact)")
    sc = h.scene
    if len(full) != len(compact):
        fail(f"{len(compact)} compact steps, {len(full)} full ones")
    d = np.array(sc.diameter)
    adaptive = sc.HasField("stepping")
    prev = None
    derived_steps = derived_contacts = 0
    for s, ref in zip(compact, full):
        g, c = s.grains, s.contacts
        vx, vy = np.array(g.vx), np.array(g.vy)
        if g.HasField("derived_positions") or c.derived_geometry:
            if prev is None or prev["step"] + 1 != s.step:
                fail(f"step {s.step} derives from a step not before it")
            half = 0.5 * (s.dt if adaptive else sc.dt)
            t_mid = prev["time"] + half if adaptive else (prev["step"] + 0.5) * sc.dt
            xm = prev["x"] + half * prev["vx"]
            ym = prev["y"] + half * prev["vy"]
        if g.HasField("derived_positions"):
            derived_steps += 1
            x, y = wrap(sc, xm + half * vx, ym + half * vy, s.lees_edwards_offset)
            dp = g.derived_positions
            idx = np.array(dp.index, dtype=np.int64)
            x[idx], y[idx] = np.array(dp.x), np.array(dp.y)
        else:
            x, y = np.array(g.x), np.array(g.y)
        same(f"step {s.step} x", x, ref.grains.x)
        same(f"step {s.step} y", y, ref.grains.y)
        if c.derived_geometry:
            i, j = np.array(c.i, dtype=np.int64), np.array(c.j, dtype=np.int64)
            kx, ky = np.array(c.image_x, dtype=np.float64), np.array(c.image_y, dtype=np.float64)
            delta_mid = offset(sc, t_mid)
            dy = (ym[j] - ym[i]) + ky * sc.box_y
            dx = ((xm[j] - xm[i]) + ky * delta_mid) + kx * sc.box_x
            r = np.sqrt(dx * dx + dy * dy)
            safe = np.where(r > 0.0, r, 1.0)
            nx = np.where(r > 0.0, dx / safe, 1.0)
            ny = np.where(r > 0.0, dy / safe, 0.0)
            gap = r - 0.5 * (d[i] + d[j])
            pvx, pvy = prev["vx"], prev["vy"]
            u = ((pvx[j] + ky * (sc.shear_rate * sc.box_y)) - pvx[i]) * nx + (pvy[j] - pvy[i]) * ny
            derived_contacts += len(i)
        else:
            nx, ny, gap, u = (np.array(v) for v in (c.nx, c.ny, c.gap, c.normal_velocity_pre))
        rc = ref.contacts
        for name, got, want in [("nx", nx, rc.nx), ("ny", ny, rc.ny), ("gap", gap, rc.gap),
                                ("normal_velocity_pre", u, rc.normal_velocity_pre),
                                ("impulse", c.impulse, rc.impulse), ("vx", vx, ref.grains.vx)]:
            same(f"step {s.step} {name}", np.array(got), np.array(want))
        prev = {"step": s.step, "time": s.time, "x": x, "y": y, "vx": vx, "vy": vy}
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
