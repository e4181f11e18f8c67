#!/usr/bin/env python3
"""How often does a collision in grainflow's flow strike grains that touch others? (issue 13,
goal 1: docs/bench/multi_impact showed that an impact on touching grains ends differently in
Contact Dynamics (Moreau's law) and in soft contacts at every stiffness; this counts how many
collisions of the flow are of that kind.)

For each (ν, e, Δt) the script simulates peers.py's scene (workflow/template.toml, N = 1000,
seed 1, `--warmup` strain of warm-up), exports one strain window of the recording (`grainflow
export`) and classifies every collision, a contact whose episode starts in that step (the
analysis's `episode_start`, ε = 10⁻³ σ) and that carries an impulse:

* *simultaneous*: either grain has another contact carrying an impulse in the same step: the step
  solves the impacts together (Moreau's law on all of them);
* *held*: either grain has another contact carrying an impulse that was already active in the step
  before;
* *third grain within g*: in the step before, a grain other than the pair is within surface gap g
  of one of them, the gap soft contacts compare with v t_c.

  python3 docs/bench/peers/touching.py                      # the committed page (about 7 min)
  python3 docs/bench/peers/touching.py --from-data          # redraw from the JSON

Writes docs/bench/touching/touching.{json,md}.
"""
from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import peers  # noqa: E402  (the venv, machine, git, scene)

OUT = peers.ROOT / "docs" / "bench" / "touching"


GAP_THRESHOLDS = (1e-4, 3e-4, 1e-3)       # sigma; LAMMPS's v t_c at e = 0.01 is 9e-4 (k_n = 1e7), 3e-4 (1e8)


def classify(export: Path, n: int, nu: float) -> dict:
    """Shares of the collisions in `grainflow export`'s tables in `export` (N = n grains)."""
    import numpy as np  # noqa: PLC0415  (the venv's)
    import pyarrow.parquet as pq  # noqa: PLC0415
    t = pq.read_table(export / "contacts.parquet", columns=["step", "i", "j", "impulse", "episode_start", "was_active_prev"])
    step = t["step"].to_numpy().astype(np.int64)
    i = t["i"].to_numpy().astype(np.int64)
    j = t["j"].to_numpy().astype(np.int64)
    pushed = t["impulse"].to_numpy() > 0.0
    start = t["episode_start"].fill_null(False).to_numpy(zero_copy_only=False).astype(bool)
    was = t["was_active_prev"].fill_null(False).to_numpy(zero_copy_only=False).astype(bool)

    def per_grain(mask):
        keys = np.concatenate([step[mask] * n + i[mask], step[mask] * n + j[mask]])
        return np.unique(keys, return_counts=True)

    def count_of(table, keys):
        u, c = table
        if len(u) == 0:
            return np.zeros(len(keys), dtype=np.int64)
        pos = np.searchsorted(u, keys)
        pos = np.minimum(pos, len(u) - 1)
        return np.where(u[pos] == keys, c[pos], 0)

    coll = pushed & start
    ki, kj = step[coll] * n + i[coll], step[coll] * n + j[coll]
    all_pushed = per_grain(pushed)
    # the collision itself is one of each grain's pushed contacts
    simultaneous = (count_of(all_pushed, ki) > 1) | (count_of(all_pushed, kj) > 1)
    held_tab = per_grain(pushed & was)          # the collision is a start, so never among these
    held = (count_of(held_tab, ki) > 0) | (count_of(held_tab, kj) > 0)
    steps = pq.read_metadata(export / "steps.parquet").num_rows
    k = int(coll.sum())
    gaps = third_grain_gaps(export, nu, step[coll], i[coll], j[coll])
    return {"collisions": k, "steps": steps, "pushed_per_step": float(pushed.sum()) / max(steps, 1),
            "simultaneous": float(simultaneous.mean()) if k else None,
            "held": float(held.mean()) if k else None,
            "third_gap_median": float(np.median(gaps)) if len(gaps) else None,
            "third_gap_below": {f"{t:g}": float(np.mean(gaps < t)) for t in GAP_THRESHOLDS} if len(gaps) else {}}


def third_grain_gaps(export: Path, nu: float, steps, ii, jj):
    """For each collision (step, i, j): the smallest surface gap between i or j and any third grain
    in the step before (the state the impact starts from), with the Lees–Edwards minimum image.
    The box is square with side sqrt(sum of disk areas / ν), as grainflow's scenes are."""
    import numpy as np  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415
    g = pq.read_table(export / "grains.parquet", columns=["step", "diameter", "x", "y"])
    gs = g["step"].to_numpy()
    s0 = int(gs.min())
    n = int((gs == s0).sum())
    xs = g["x"].to_numpy().reshape(-1, n)
    ys = g["y"].to_numpy().reshape(-1, n)
    d = g["diameter"].to_numpy()[:n]
    side = float(np.sqrt(np.sum(np.pi * d * d / 4.0) / nu))
    st = pq.read_table(export / "steps.parquet", columns=["step", "lees_edwards_offset"])
    offset = dict(zip(st["step"].to_numpy().tolist(), st["lees_edwards_offset"].to_numpy().tolist()))
    out = []
    for s, a, b in zip(steps.tolist(), ii.tolist(), jj.tolist()):
        row = s - 1 - s0
        if row < 0:
            continue                              # the window's first step: no state before it
        o = offset[s - 1]
        best = np.inf
        for p in (a, b):
            dx = xs[row] - xs[row, p]
            dy = ys[row] - ys[row, p]
            up, down = dy > side / 2, dy < -side / 2
            dy = np.where(up, dy - side, np.where(down, dy + side, dy))
            dx = np.where(up, dx - o, np.where(down, dx + o, dx))
            dx -= side * np.round(dx / side)
            gap = np.hypot(dx, dy) - 0.5 * (d + d[p])
            gap[[a, b]] = np.inf
            best = min(best, float(gap.min()))
        out.append(best)
    return np.array(out)


def render(data: dict) -> str:
    m = data["meta"]
    th = list(data["rows"][0]["third_gap_below"]) if data["rows"] else []
    lines = [
        "# How often a collision strikes grains that touch others (grainflow)",
        "",
        f"Generated by `{m['command']}` on {m['machine']['model']}, {m['machine']['cores']} cores, {m['date']}; "
        f"wall time {m['wall_s']:.0f} s. grainflow: git {m['git']['commit'][:12]}"
        f"{' (working tree dirty)' if m['git']['dirty'] else ''}, binary `{m['gf']}` (sha256 {m['gf_sha'][:12]}). "
        "Raw data: [touching.json](touching.json); redraw with `python3 docs/bench/peers/touching.py --from-data`.",
        "",
        f"peers.py's scene (`workflow/template.toml`, N = {data['n']}, seed {data['seed']}), "
        f"{data['warmup']:g} strain of warm-up, then strain {data['warmup']:g}–{data['warmup'] + data['window']:g} "
        "exported and every collision classified: a contact whose collision episode starts in the step "
        "(`episode_start`, ε = 10⁻³ σ) and that carries an impulse. *Simultaneous*: either grain has another "
        "contact carrying an impulse in the same step, so the step solves the impacts together by Moreau's law. "
        "*Held*: either grain has another contact carrying an impulse that was already active the step before. "
        "*Third grain within g*: in the step before the collision, some grain other than the pair is within a "
        "surface gap g of one of them (negative gaps are the overlaps the contact law allows). "
        "[multi_impact](../multi_impact/multi_impact.md) finds the soft outcome of an impact on grains closer "
        "than the distance they move in one contact, g ≲ v t_c, different from the rigid one at every stiffness; "
        "for LAMMPS at e = 0.01 and v = √T ≈ 0.8 σγ̇ (ν = 0.7), v t_c ≈ 9·10⁻⁴ σ at k_n = 10⁷ and 3·10⁻⁴ σ at "
        "10⁸. Shares are of the collisions in the window (thousands per row: binomial errors ≤ 1 %, one seed).",
        "",
        "| ν | e | Δt·γ̇ | collisions | impulse-carrying contacts per step | simultaneous | held | "
        + " | ".join(f"third grain within {t} σ" for t in th) + " | median gap of the nearest third grain |",
        "|---|---|---|---|---|---|---|" + "---|" * len(th) + "---|",
    ]
    for r in data["rows"]:
        lines.append(f"| {r['nu']:g} | {r['e']:g} | {r['dt']:g} | {r['collisions']} | {r['pushed_per_step']:.1f} | "
                     f"{r['simultaneous'] * 100:.1f} % | {r['held'] * 100:.1f} % | "
                     + " | ".join(f"{r['third_gap_below'][t] * 100:.1f} %" for t in th)
                     + f" | {r['third_gap_median']:.1e} σ |")
    lines.append("")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nu", type=peers.floats, default=[0.7, 0.8])
    ap.add_argument("--dt", type=peers.floats, default=[1e-3, 3e-4, 1e-4])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--e", type=peers.floats, default=[0.01, 0.2, 0.5, 0.9])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--warmup", type=float, default=10.0)
    ap.add_argument("--window", type=float, default=1.0, help="strain exported and classified after the warm-up")
    ap.add_argument("--cpu", type=int, default=-1, help="core to pin grainflow to (taskset); -1 = none")
    ap.add_argument("--gf", default=str(peers.GF))
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--from-data", action="store_true")
    args = ap.parse_args()
    js = args.out / "touching.json"
    if args.from_data:
        (args.out / "touching.md").write_text(render(json.loads(js.read_text())))
        return
    peers.ensure_env(True, __file__)
    pin = ["taskset", "-c", str(args.cpu)] if args.cpu >= 0 else []
    t0 = time.time()
    rows = []
    with tempfile.TemporaryDirectory(prefix="touching_") as tmp:
        for nu, e, dt in ((nu, e, dt) for nu in args.nu for e in args.e for dt in args.dt):
            rec = Path(tmp) / f"nu{nu}_e{e}_dt{dt:g}.mcap"
            subprocess.run(pin + [args.gf, "simulate", str(peers.ROOT / "workflow" / "template.toml"),
                                  "--set", f"flow.packing_fraction={nu}", "--set", f"flow.restitution={e}",
                                  "--set", f"time.dt={dt:g}", "--set", f"time.strain={args.warmup + args.window:g}",
                                  "--set", f"time.warmup_strain={args.warmup:g}", "--set", f"grains.count={args.n}",
                                  "--set", f"seed={args.seed}", "--out", str(rec), "--quiet", "--force"],
                           check=True, stdout=subprocess.DEVNULL)
            ex = Path(tmp) / f"ex_nu{nu}_e{e}_dt{dt:g}"
            subprocess.run([args.gf, "export", str(rec), "--parquet", str(ex)], check=True,
                           stdout=subprocess.DEVNULL)
            r = {"nu": nu, "e": e, "dt": dt, **classify(ex, args.n, nu)}
            rows.append(r)
            print(f"touching: nu={nu:g} e={e:g} dt={dt:g}: {r['collisions']} collisions, simultaneous "
                  f"{r['simultaneous'] * 100:.1f} %, held {r['held'] * 100:.1f} %, third grain within 1e-4: "
                  f"{r['third_gap_below']['0.0001'] * 100:.1f} %", flush=True)
            rec.unlink()
            for f in ex.iterdir():
                f.unlink()
            ex.rmdir()
    data = {"n": args.n, "seed": args.seed, "warmup": args.warmup, "window": args.window, "rows": rows,
            "meta": {"command": ("python3 docs/bench/peers/touching.py " + shlex.join(sys.argv[1:])).strip(),
                     "machine": peers.machine(), "git": peers.git_info(), "gf": args.gf,
                     "gf_sha": peers.sha256(Path(args.gf)), "date": peers.now(), "wall_s": time.time() - t0}}
    args.out.mkdir(parents=True, exist_ok=True)
    js.write_text(json.dumps(data, indent=1) + "\n")
    (args.out / "touching.md").write_text(render(data))
    print(f"touching: wrote {args.out / 'touching.md'}")


if __name__ == "__main__":
    main()
