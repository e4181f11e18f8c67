"""Read grainflow recordings from Python with every column filled in, whatever their encoding.

A recording decodes with the PyPI `mcap` and `mcap-protobuf-support` packages and the schema
embedded in the file alone. A *full* recording (schema 1) then has every column of every step.
A *compact* one (schema 2, the default) leaves out, between key frames, what follows exactly
from the previous step: the grains' positions (`Grains.derived_positions`) and the contacts'
normal, gap and pre-collision normal velocity (`Contacts.derived_geometry`). `read` rebuilds
them in numpy from the formulas in `schemas/grainflow/v1/step.proto`, with the simulator's
operation order, so that they equal the values the simulator computed bit for bit
(`tests/interop/check_compact.py` checks this against full recordings in the test suite).

    import sys; sys.path.insert(0, "python")      # from the repository root
    from grainflow_mcap import read
    header, steps = read("out/default.mcap")
    x = steps[-1].grains.x                       # filled in on every step

Rebuilt steps keep their markers (`grains.HasField("derived_positions")`,
`contacts.derived_geometry`), so a caller can tell which values were derived.
"""

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

RUN_TOPIC = "/grainflow/run"


def read_stored(path):
    """(header, [step, ...]) exactly as stored, decoded from the file's own schema."""
    header, steps = None, []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            if channel.topic == RUN_TOPIC:
                header = decoded
            else:
                steps.append(decoded)
    return header, steps


def read(path):
    """(header, [step, ...]) with the derived columns of a compact recording filled in."""
    header, steps = read_stored(path)
    fill_derived(header, steps)
    return header, steps


def rem_euclid(a, b):
    """Rust's f64::rem_euclid: C fmod, then + |b| if negative."""
    r = np.fmod(a, b)
    return np.where(r < 0.0, r + abs(b), r)


def offset(scene, t):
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


def fill_derived(header, steps):
    """Fills in, in place and in order, what the compact steps of `steps` derive from their
    predecessor. Raises ValueError if a derived step does not follow the step before it."""
    sc = header.scene
    d = np.array(sc.diameter)
    adaptive = sc.HasField("stepping")
    prev = None
    for s in steps:
        g, c = s.grains, s.contacts
        vx, vy = np.array(g.vx), np.array(g.vy)
        derives = g.HasField("derived_positions") or c.derived_geometry
        if derives:
            if prev is None or prev["step"] + 1 != s.step:
                raise ValueError(f"step {s.step} derives from a step not before it")
            half = 0.5 * (s.dt if adaptive else sc.dt)
            t_mid = prev["time"] + half if adaptive else (prev["step"] + 0.5) * sc.dt
            xm = prev["x"] + half * prev["vx"]
            ym = prev["y"] + half * prev["vy"]
        if g.HasField("derived_positions") and len(g.x) == 0:
            x, y = wrap(sc, xm + half * vx, ym + half * vy, s.lees_edwards_offset)
            dp = g.derived_positions
            idx = np.array(dp.index, dtype=np.int64)
            x[idx], y[idx] = np.array(dp.x), np.array(dp.y)
            g.x.extend(x.tolist())
            g.y.extend(y.tolist())
        else:
            x, y = np.array(g.x), np.array(g.y)
        if c.derived_geometry and len(c.nx) == 0:
            i, j = np.array(c.i, dtype=np.int64), np.array(c.j, dtype=np.int64)
            kx = np.array(c.image_x, dtype=np.float64)
            ky = np.array(c.image_y, dtype=np.float64)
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
            c.nx.extend(nx.tolist())
            c.ny.extend(ny.tolist())
            c.gap.extend(gap.tolist())
            c.normal_velocity_pre.extend(u.tolist())
        prev = {"step": s.step, "time": s.time, "x": x, "y": y, "vx": vx, "vy": vy}
