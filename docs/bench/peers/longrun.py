#!/usr/bin/env python3
"""Long runs of both codes from their start states: does the flow relax, and what do the two
codes read once it has? (issue 13, goal 1)

peers.py compares means over a fixed warm-up and production; this script shows the time series
behind them. Each run shears from strain 0 (no warm-up discarded) and the report gives, per
code and seed, the temperature T = δv² and the pressure p in blocks of --block strain, and the
seed means over strain >= W for several W, with LAMMPS's deviation from grainflow's. The two
codes start differently: grainflow from its own packing with thermal noise on the affine
profile, LAMMPS from its compressed packing (peers.py's `in.prep.lmp`) cold on the affine
profile, so the early blocks show each code's own transient; the late ones are the flow's.

  python3 docs/bench/peers/longrun.py --n 4000 --seeds 1,2 --strain 30 --out docs/bench/peers_long_n4000
  python3 docs/bench/peers/longrun.py --from-data docs/bench/peers_long_n4000   # redraw

Besides T, both codes measure the mean flow the same way: in B = floor(L_y / 4σ) horizontal
layers, the energy (1/N) Σ_b n_b ū_b² of the layers' mean δv_x (grainflow's `dvx2_mean_flow`;
LAMMPS's `fix ave/chunk` in in.shear.lmp with `-var layers B`), and T_thermal = T − that energy.

The scene (ν, e), contact law and units are peers.py's; each process is pinned to --cpu.
Errors of seed means are the standard error over seeds (the slow fluctuations these runs show
make one run's batch-means error optimistic); with one seed, the batch-means error of the
blocks.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import peers  # noqa: E402  (the same scene, contact law, units and run functions)

WINDOWS = (0.0, 2.0, 6.0, 10.0, 16.0)        # strain from which the late means are taken


def lammps_series(work: Path, tag: str, dt: float, rate: float = 1.0) -> dict:
    rows = [list(map(float, ln.split())) for ln in (work / "lammps" / f"ts.{tag}").read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    # columns: step strain p s p_vir s_vir p_kin s_kin T dv2 (peers.py's in.shear.lmp)
    out = {"strain": [r[1] for r in rows], "T": [r[9] / peers.C for r in rows], "p": [r[2] / peers.C for r in rows]}
    # the layers' mean flow (in.shear.lmp with layers > 0), one instantaneous sample per block
    lay = peers.lammps_layers(work / "lammps" / f"ts.{tag}.layers")
    mf_strain, mf = [st * dt * rate for st, _ in lay], [m for _, m in lay]
    out["mf_strain"], out["mf"] = mf_strain, mf
    return out


def gf_series(work: Path, tag: str) -> dict:
    import pyarrow.parquet as pq  # noqa: PLC0415  (the venv's)
    t = pq.read_table(work / "grainflow" / f"analysis.{tag}" / tag / "timeseries.parquet",
                      columns=["strain", "dv2", "p_s", "p_k", "dvx2_mean_flow"]).to_pydict()
    return {"strain": t["strain"], "T": t["dv2"], "p": [a + b for a, b in zip(t["p_s"], t["p_k"])],
            "mf_strain": t["strain"], "mf": t["dvx2_mean_flow"]}


def blocks(series: dict, width: float, total: float) -> dict:
    """Means of T, p and the mean flow's energy (mf) over consecutive strain blocks of `width`
    within [0, total) (grainflow's series also holds the state at strain = total, which would
    make a block of one sample), and T_thermal = T - mf per block."""
    def means(xs, vs):
        acc: dict[int, list] = {}
        for g, v in zip(xs, vs):
            if g < total - 1e-9:
                acc.setdefault(int(g // width), []).append(v)
        return {b: sum(v) / len(v) for b, v in acc.items()}
    t, p, mf = (means(series["strain"], series["T"]), means(series["strain"], series["p"]),
                means(series["mf_strain"], series["mf"]))
    keys = sorted(set(t) & set(mf))
    return {"start": [b * width for b in keys], "T": [t[b] for b in keys], "p": [p[b] for b in keys],
            "mf": [mf[b] for b in keys], "T_thermal": [t[b] - mf[b] for b in keys]}


def run(args) -> dict:
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    pin = ["taskset", "-c", str(args.cpu)] if args.cpu >= 0 else []
    header = {"date": peers.now(), "command": ("python3 docs/bench/peers/longrun.py " + shlex.join(sys.argv[1:])).strip(),
              "machine": peers.machine(), "load_start": peers.loadavg(), "grainflow_git": peers.git_info(),
              "grainflow_binary": {"path": args.gf, "sha256": peers.sha256(Path(args.gf))},
              "lammps_version": peers.lammps_version(),
              "settings": {"n": args.n, "nu": args.nu, "e": args.e, "seeds": args.seeds, "kn": args.kn,
                           "dt": args.dt, "strain": args.strain, "block": args.block, "cpu": args.cpu,
                           "layers": peers.layers_for(args.n, args.nu)}}
    t0 = time.perf_counter()
    runs = []
    for seed in args.seeds:
        peers.lammps_prep(work, args.n, args.nu, seed, pin, False)
        for code in args.codes:
            print(f"longrun: N={args.n} seed={seed} {code} ...", end=" ", flush=True)
            if code == "lammps":
                r = peers.lammps_run(work, args.n, args.nu, args.e, args.kn, seed, 0.0, args.strain, pin, 10)
                ser = lammps_series(work, r["tag"], r["dt"])
            else:
                r = peers.gf_run(work, args.gf, args.n, args.nu, args.e, args.dt, seed, 0.0, args.strain, pin, 10, False)
                ser = gf_series(work, r["tag"])
            b = blocks(ser, args.block, args.strain)
            runs.append({"code": code, "seed": seed, "cpu_per_strain": r["cpu_per_strain"], "blocks": b})
            print(f"{r['cpu_per_strain']:.3g} CPU s/strain; T blocks " + " ".join(f"{x:.3f}" for x in b["T"]), flush=True)
            (work / "longrun.checkpoint.json").write_text(json.dumps({"header": header, "runs": runs}))
    header["load_end"] = peers.loadavg()
    header["wall_s"] = round(time.perf_counter() - t0, 1)
    return {"header": header, "runs": runs}


QUANTITIES = (
    ("T", "T = δv², from the affine profile [(σγ̇)²]"),
    ("mf", "the mean flow's departure from the affine profile, (1/N) Σ_b n_b ū_b² [(σγ̇)²]"),
    ("T_thermal", "T_thermal = T − mean flow, the agitation about the layers' mean flow [(σγ̇)²]"),
    ("p", "p [ρσ²γ̇²]"),
)


def late_mean(b: dict, q: str, w: float) -> float | None:
    v = [x for s, x in zip(b["start"], b[q]) if s >= w]
    return sum(v) / len(v) if v else None


def seed_mean(vals: list[float], blocks_of_one: list[float] | None) -> tuple[float, float | None]:
    m = sum(vals) / len(vals)
    if len(vals) >= 2:
        return m, statistics.stdev(vals) / math.sqrt(len(vals))
    if blocks_of_one and len(blocks_of_one) >= 2:
        return m, statistics.stdev(blocks_of_one) / math.sqrt(len(blocks_of_one))
    return m, None


def late(data: dict, code: str, q: str, win: float):
    rs = [r for r in data["runs"] if r["code"] == code]
    vals = [late_mean(r["blocks"], q, win) for r in rs]
    if not rs or any(v is None for v in vals):
        return None
    one = [x for s, x in zip(rs[0]["blocks"]["start"], rs[0]["blocks"][q]) if s >= win] if len(rs) == 1 else None
    return seed_mean(vals, one)


def render(data: dict, out: Path) -> str:
    h, st = data["header"], data["header"]["settings"]
    L: list[str] = []
    w = L.append
    w(f"# Long runs from the start states: N = {st['n']}, ν = {st['nu']:g}, e = {st['e']:g}")
    w("")
    w(f"Generated by `{h['command']}` on {h['machine']['model']}, {h['machine']['cores']} cores, "
      f"{h['machine']['memory']}, {h['date']}; wall time "
      f"{h.get('wall_s', 0) / 60:.0f} min; load average {', '.join(map(str, h['load_start']))} at the start, "
      f"{', '.join(map(str, h.get('load_end', [])))} at the end. grainflow git {h['grainflow_git']['commit'][:12]}"
      f"{' (tree dirty)' if h['grainflow_git']['dirty'] else ''}, binary sha256 {h['grainflow_binary']['sha256'][:12]}, "
      f"Δt·γ̇ = {st['dt']:g}; LAMMPS {h['lammps_version']}, k_n = {st['kn']:g}. Raw data: [longrun.json](longrun.json).")
    w("")
    w("Both codes shear from strain 0 and nothing is discarded. grainflow starts from its own packing with thermal "
      "noise on the affine profile, LAMMPS cold on the affine profile from its compressed packing (peers.py's "
      "`in.prep.lmp`): the first blocks are each code's transient. Scene, contact law and units as in "
      "[peers.md](../peers.md) (`docs/bench/peers/peers.py`).")
    w("")
    w(f"The mean flow is measured in both codes the same way: the number mean ū_b of δv_x = v_x − γ̇(y − y₀) over "
      f"the grains of each of {st['layers']} horizontal layers of equal height (≈ 4 σ), and its energy "
      "(1/N) Σ_b n_b ū_b², which is exactly the part of T = δv² carried by the layers' mean flow "
      "(grainflow: `dvx2_mean_flow` of `grainflow analyze`, every step; LAMMPS: `fix ave/chunk` of the same "
      "per-atom δv_x, one instantaneous sample per ≈ 0.02 strain). Its noise floor is about B/N of ⟨δv_x²⟩ "
      f"({st['layers']}/{st['n']} here).")
    w("")
    w("![T and the mean flow against strain](longrun.png)")
    w("")
    for q, name in QUANTITIES:
        w(f"## {name}, blocks of {st['block']:g} strain")
        w("")
        nb = max(len(r["blocks"][q]) for r in data["runs"])
        w("| code | seed | " + " | ".join(f"{i * st['block']:g}–{(i + 1) * st['block']:g}" for i in range(nb)) + " |")
        w("|---|---|" + "---|" * nb)
        for r in data["runs"]:
            w(f"| {r['code']} | {r['seed']} | " + " | ".join(f"{x:.3f}" for x in r["blocks"][q]) + " |")
        w("")
    w("## Late means, seed means, and LAMMPS against grainflow")
    w("")
    w("Mean of the blocks starting at strain ≥ W, then over seeds (± the seeds' standard error; with one seed, the "
      "blocks'). LAMMPS vs grainflow: a/b − 1 ± first-order error.")
    w("")
    w("| W | quantity | grainflow | LAMMPS | LAMMPS vs grainflow |")
    w("|---|---|---|---|---|")
    for win in WINDOWS:
        if win >= st["strain"]:
            continue
        for q, _ in QUANTITIES:
            g, lm = late(data, "grainflow", q, win), late(data, "lammps", q, win)
            d, de = (peers.ratio_err(lm[0], lm[1] or 0.0, g[0], g[1] or 0.0) if g and lm else (None, None))
            w(f"| {win:g} | {q} | {peers.fnum(*g) if g else '—'} | {peers.fnum(*lm) if lm else '—'} | "
              f"{f'{100 * d:+.1f} ± {100 * de:.1f} %' if d is not None else '—'} |")
    w("")
    cost = {c: statistics.median(r["cpu_per_strain"] for r in data["runs"] if r["code"] == c)
            for c in ("grainflow", "lammps") if any(r["code"] == c for r in data["runs"])}
    w("CPU seconds per strain (median over seeds, pinned to one core, recording on for grainflow): " +
      ", ".join(f"{c} {v:.3g}" for c, v in cost.items()) + ".")
    w("")
    return "\n".join(L) + "\n"


def figure(data: dict, out: Path) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    st = data["header"]["settings"]
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.4), dpi=110, sharex=True)
    colour = {"grainflow": "tab:blue", "lammps": "tab:red"}
    seen = set()
    for r in data["runs"]:
        b = r["blocks"]
        x = [s + st["block"] / 2 for s in b["start"]]
        lab = None if r["code"] in seen else (f"grainflow Δt·γ̇ = {st['dt']:g}" if r["code"] == "grainflow"
                                              else f"LAMMPS k_n = {st['kn']:g}")
        seen.add(r["code"])
        axes[0].plot(x, b["T"], "-o", ms=3, lw=1, color=colour[r["code"]], alpha=0.8, label=lab)
        axes[0].plot(x, b["T_thermal"], "--", lw=1, color=colour[r["code"]], alpha=0.6)
        axes[1].plot(x, b["mf"], "-o", ms=3, lw=1, color=colour[r["code"]], alpha=0.8)
    axes[0].set_ylabel("T = δv² (solid), T_thermal (dashed)\n[(σγ̇)²]")
    axes[1].set_ylabel("mean flow (1/N) Σ n_b ū_b²\n[(σγ̇)²]")
    axes[1].set_xlabel("strain γ̇t")
    axes[0].set_title(f"N = {st['n']}, ν = {st['nu']:g}, e = {st['e']:g}, {st['block']:g}-strain blocks, "
                      "one line per seed", fontsize=10)
    axes[1].set_xlim(0, st["strain"])
    axes[1].set_ylim(bottom=0)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=9, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "longrun.png")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--nu", type=float, default=0.7)
    ap.add_argument("--e", type=float, default=0.5)
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[1, 2])
    ap.add_argument("--kn", type=float, default=1e6, help="LAMMPS stiffness")
    ap.add_argument("--dt", type=float, default=1e-3, help="grainflow Δt·γ̇")
    ap.add_argument("--strain", type=float, default=30.0, help="total strain per run, from the start state")
    ap.add_argument("--block", type=float, default=2.0, help="block width in strain")
    ap.add_argument("--codes", type=lambda s: s.split(","), default=["lammps", "grainflow"])
    ap.add_argument("--cpu", type=int, default=1, help="core every process is pinned to; -1 = none")
    ap.add_argument("--gf", default=str(peers.GF))
    ap.add_argument("--work", default="/tmp/peers/longrun")
    ap.add_argument("--out", required=True, help="directory of longrun.md, longrun.json and longrun.png")
    ap.add_argument("--from-data", action="store_true", help="redraw from --out's longrun.json only")
    args = ap.parse_args()
    out = Path(args.out)
    if args.from_data:
        data = json.loads((out / "longrun.json").read_text())
    else:
        peers.ensure_env(False, __file__)
        for c in args.codes:
            if c not in ("lammps", "grainflow"):
                sys.exit(f"longrun: --codes takes lammps and/or grainflow, not {c!r}")
        data = run(args)
        out.mkdir(parents=True, exist_ok=True)
        (out / "longrun.json").write_text(json.dumps(data, indent=1))
    figure(data, out)
    (out / "longrun.md").write_text(render(data, out))
    print(f"longrun: wrote {out}/longrun.md, longrun.json, longrun.png", flush=True)


if __name__ == "__main__":
    main()
