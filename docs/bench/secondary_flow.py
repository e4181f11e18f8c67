#!/usr/bin/env python3
"""The secondary flow seeded by the initial placement: report docs/bench/secondary_flow.md.

At N = 1000, ν = 0.7 grainflow's mean flow (a box-sized departure from the affine profile,
`dvx2_mean_flow`) carried twice LAMMPS's energy at every Δt and stiffness
(docs/performance.md, goal 1). This script measures where it comes from and what it does to T:

1. grainflow, N = 1000, ν = 0.7, e = 0.5, Δt·γ̇ = 10⁻³, seeds 1…8, each placement
   (`grains.placement = "uniform"`, the only placement before 2026-12-21, and "stratified",
   the default since): the initial state's box-scale density fluctuations (rms of the area in
   8 horizontal layers about its mean, step 0; also of LAMMPS's own packings of the same seeds,
   peers.py's, with LAMMPS), and over a long run the mean flow's energy,
   T = δv², T_thermal = δv² − mean flow and p = p^s + p^k in strain windows (seed means ± their
   standard errors).
2. The mean flow's longest mode along y, ū(y) ≈ a cos 2πy/L_y + b sin 2πy/L_y from the 8 layer
   means (grainflow's `mean_flow_cos`, `mean_flow_sin`, computed here from the positions so that
   both codes' figures come from one formula), per strain in the first 30 strain of two uniform seeds in grainflow, and in LAMMPS
   (k_n = 10⁷, docs/bench/peers/in.shear.lmp) started from the very same positions (grainflow's
   step 0 written as a LAMMPS data file, affine velocities in both): whether the same initial
   state grows the same flow in the other code. LAMMPS's own packings' mean-flow energy is read
   from the committed nine-seed report (docs/bench/peers_warm10_nu070_e050_9seeds/peers.json).

Usage (from the repository root; the venv of tests/setup-python.sh, LAMMPS from
docs/bench/peers/requirements.txt for part 2):

    python3 docs/bench/secondary_flow.py                      # 16 min on one core (--jobs 1)
    python3 docs/bench/secondary_flow.py --quick --out /tmp/sf.md   # a check in a minute
    python3 docs/bench/secondary_flow.py --nu 0.8 --strain 30 --no-lammps --out docs/bench/secondary_flow_nu080.md

(`--n`, `--nu`, `--e` for other scenes; LAMMPS's own nine-seed reference is read only for the
default scene.)

Every process is pinned to one core of `--cores` (default 0,1), one process per core.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import queue
import re
import shlex
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
VENV = ROOT / ".venv"
LMP = VENV / "bin" / "lmp"
PEERS = HERE / "peers"
NINE_SEEDS = HERE / "peers_warm10_nu070_e050_9seeds" / "peers.json"
C = 1.44               # (σ / d_small)²: LAMMPS velocities² to grainflow's units
PLACEMENTS = ("uniform", "stratified")
LAYERS = 0             # the mean flow's layer count, set by main from the scene (peers.layers_for)


def venv_python_or_exit() -> None:
    """Re-run under the project venv (numpy, pyarrow, mcap, matplotlib)."""
    py = VENV / "bin" / "python"
    if Path(sys.prefix).resolve() != VENV.resolve() and py.exists() and not os.environ.get("SF_IN_VENV"):
        os.environ["SF_IN_VENV"] = "1"
        os.execv(str(py), [str(py), *sys.argv])


venv_python_or_exit()
sys.path.insert(0, str(PEERS))
from peers import lammps_layer_samples, lammps_prep, layers_for  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_protobuf.decoder import DecoderFactory  # noqa: E402



def run(cmd: list[str], cwd: Path | None = None) -> None:
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{shlex.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")


def scene_args(args, placement: str, seed: int, strain: float, full: bool = False) -> list[str]:
    sets = {"flow.packing_fraction": args.nu, "flow.restitution": args.e, "time.dt": args.dt,
            "time.strain": strain, "time.warmup_strain": 0.001, "grains.count": args.n, "seed": seed,
            "grains.placement": placement}
    if full:
        sets["record.encoding"] = "full"
    return [x for k, v in sets.items() for x in ("--set", f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")]


def first_step(path: Path):
    """(header, step 0) of a recording, decoded with the schema in the file."""
    header = None
    with open(path, "rb") as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if ch.topic == "/grainflow/run":
                header = m
            else:
                return header, m
    raise RuntimeError(f"{path}: no step")


def layer_area_rms(d: np.ndarray, y: np.ndarray, ly: float) -> float:
    b = np.minimum((np.mod(y, ly) / ly * LAYERS).astype(int), LAYERS - 1)
    a = np.bincount(b, weights=d * d, minlength=LAYERS)
    return float(np.sqrt(np.mean((a / a.mean() - 1) ** 2)))


def long_run(args, placement: str, seed: int, core: int) -> dict:
    """One long run: step 0's layer-area rms and the windowed series."""
    w = args.work / f"{placement}_s{seed}"
    w.mkdir(parents=True, exist_ok=True)
    rec = w / "run.mcap"
    pin = ["taskset", "-c", str(core)]
    run(pin + [args.gf, "simulate", str(ROOT / "workflow" / "template.toml"),
               *scene_args(args, placement, seed, args.strain), "--out", str(rec), "--quiet", "--overwrite",
               "--force"])
    h, s0 = first_step(rec)
    rms = layer_area_rms(np.asarray(h.scene.diameter), np.asarray(s0.grains.y), h.scene.box_y)
    out = w / "analysis"
    shutil.rmtree(out, ignore_errors=True)
    run(pin + [args.gf, "analyze", str(rec), "--out", str(out), "--no-figures", "--observables",
               "stress,temperature"])
    ts = pq.read_table(out / "run" / "timeseries.parquet",
                       columns=["strain", "dvx2_mean_flow", "dv2", "dv2_thermal", "p_s", "p_k"]).to_pydict()
    if not args.keep:
        rec.unlink()
    g = np.asarray(ts["strain"])
    series = {"mf": np.asarray(ts["dvx2_mean_flow"]), "T": np.asarray(ts["dv2"]),
              "T_thermal": np.asarray(ts["dv2_thermal"]),
              "p": np.asarray(ts["p_s"]) + np.asarray(ts["p_k"])}
    windows = {}
    for a, b in zip(args.edges[:-1], args.edges[1:]):
        m = (g >= a) & (g < b)
        windows[f"{a:g}-{b:g}"] = {k: float(v[m].mean()) for k, v in series.items()}
    # the mean flow's energy per unit strain, for the figure
    per = {}
    for k in range(int(args.strain)):
        m = (g >= k) & (g < k + 1)
        per[k] = float(series["mf"][m].mean())
    return {"placement": placement, "seed": seed, "layer_area_rms": rms, "windows": windows, "per_strain": per}


def lammps_packing_rms(args, seed: int, core: int) -> float:
    """The layer-area rms of LAMMPS's own packing of `seed` (peers.py's compression from a
    dilute gas, in.prep.lmp), the start state of every peers.py LAMMPS run."""
    d = args.work / "lammps"
    r = lammps_prep(d.parent, args.n, args.nu, seed, ["taskset", "-c", str(core)], False)
    text = (d / r["data"]).read_text().splitlines()
    rows, on = [], False
    for ln in text:
        if ln.startswith("Atoms"):
            on = True
            continue
        t = ln.split()
        if on and len(t) >= 7:
            rows.append((float(t[2]), float(t[4]), float(t[5])))
        elif on and rows:
            break
    a = np.asarray(rows)
    box = next(float(ln.split()[1]) for ln in text if ln.endswith("ylo yhi"))
    return layer_area_rms(a[:, 0], a[:, 2], box)


def mode1_of_layers(n: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(a, b) of ū(y) ≈ a cos 2πy/L + b sin 2πy/L from layer means u and counts n."""
    yc = (np.arange(LAYERS) + 0.5) / LAYERS
    tot = n.sum()
    return (float(2 * (n * u * np.cos(2 * np.pi * yc)).sum() / tot),
            float(2 * (n * u * np.sin(2 * np.pi * yc)).sum() / tot))


def gf_modes(args, seed: int, core: int) -> tuple[list, Path]:
    """Mode 1 per unit strain over the phase run of a uniform seed (a full recording, every
    50th step decoded), and the recording (its step 0 starts LAMMPS)."""
    w = args.work / f"phase_s{seed}"
    w.mkdir(parents=True, exist_ok=True)
    rec = w / "run.mcap"
    run(["taskset", "-c", str(core), args.gf, "simulate", str(ROOT / "workflow" / "template.toml"),
         *scene_args(args, "uniform", seed, args.phase_strain, full=True), "--out", str(rec), "--quiet",
         "--overwrite", "--force"])
    rows = []
    factory = DecoderFactory()
    with open(rec, "rb") as f:
        k = 0
        for schema, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            decode = factory.decoder_for(ch.message_encoding, schema)
            if ch.topic == "/grainflow/run":
                header = decode(msg.data)
                ly, rate = header.scene.box_y, header.scene.shear_rate
                continue
            if k % 50 == 0:
                s = decode(msg.data)
                y = np.mod(np.asarray(s.grains.y), ly)
                ux = np.asarray(s.grains.vx) - (y - ly / 2) * rate
                b = np.minimum((y * LAYERS / ly).astype(int), LAYERS - 1)
                n = np.bincount(b, minlength=LAYERS)
                u = np.bincount(b, weights=ux, minlength=LAYERS) / n
                rows.append((s.strain, *mode1_of_layers(n, u)))
            k += 1
    return per_strain_modes(rows, args.phase_strain), rec


def per_strain_modes(rows: list, strain: float) -> list:
    r = np.asarray(rows)
    out = []
    for k in range(int(round(strain))):
        m = (r[:, 0] >= k) & (r[:, 0] < k + 1)
        out.append((float(r[m, 1].mean()), float(r[m, 2].mean())))
    return out


def lammps_from(args, seed: int, rec: Path, core: int) -> list:
    """LAMMPS (k_n = 10⁷) sheared from grainflow's step 0 of `rec`; mode 1 per unit strain."""
    d = args.work / "lammps"
    d.mkdir(parents=True, exist_ok=True)
    for f in ("in.contact.lmp", "in.shear.lmp"):
        shutil.copy(PEERS / f, d / f)
    h, s0 = first_step(rec)
    sc = h.scene
    dia = np.asarray(sc.diameter) * 1.2                     # σ → d_small (small grains: 1, large: 1.4)
    x = np.mod(np.asarray(s0.grains.x), sc.box_x) * 1.2
    y = np.mod(np.asarray(s0.grains.y), sc.box_y) * 1.2
    data = d / f"data.gf_uniform_s{seed}"
    with open(data, "w") as o:
        o.write(f"grainflow step 0 ({rec.name}, seed {seed}, uniform placement)\n\n{len(x)} atoms\n2 atom types\n\n"
                f"0 {sc.box_x * 1.2!r} xlo xhi\n0 {sc.box_y * 1.2!r} ylo yhi\n-0.5 0.5 zlo zhi\n0 0 0 xy xz yz\n\n"
                "Atoms # sphere\n\n")
        for i, (di, xi, yi) in enumerate(zip(dia, x, y)):
            o.write(f"{i + 1} {1 if di < 1.2 else 2} {float(di)!r} 1.0 {float(xi)!r} {float(yi)!r} 0 0 0 0\n")
    tag = f"gf_uniform_s{seed}"
    run(["taskset", "-c", str(core), str(LMP), "-in", "in.shear.lmp", "-var", "data", data.name, "-var", "kn", "1e7",
         "-var", "e", f"{args.e}", "-var", "geq", "0", "-var", "gprod", f"{args.phase_strain:g}", "-var", "ts",
         f"ts.{tag}", "-var", "layers", str(LAYERS), "-log", f"log.{tag}", "-screen", "none"], cwd=d)
    log = (d / f"log.{tag}").read_text()
    dt = float(re.search(r"^CONTACT .* dt=([\d.eE+-]+)", log, re.M).group(1))
    step0 = int(re.search(r"STEPS_PER_UNIT_STRAIN \d+ neq=(\d+)", log).group(1))
    rows = [((step - step0) * dt, *mode1_of_layers(np.asarray(n), np.asarray(u) / math.sqrt(C)))
            for step, n, u in lammps_layer_samples(d / f"ts.{tag}.layers")]
    return per_strain_modes(rows, args.phase_strain)


FREE_CORES: "queue.Queue[int]" = queue.Queue()


def on_free_core(fn, *a):
    """Runs fn(*a, core) on a core no other job of this script holds (one process per core)."""
    core = FREE_CORES.get()
    try:
        return fn(*a, core)
    finally:
        FREE_CORES.put(core)


def mean_se(v: list[float]) -> tuple[float, float]:
    a = np.asarray(v)
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else float("nan")


def rel(a: tuple, b: tuple) -> str:
    """(a − b)/b in %, with the combined standard error."""
    r = a[0] / b[0] - 1
    e = abs(a[0] / b[0]) * math.hypot(a[1] / a[0], b[1] / b[0])
    return f"{100 * r:+.1f} ± {100 * e:.1f} %"


def figure(runs: list, path: Path, args) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=120)
    for placement, colour in zip(PLACEMENTS, ("tab:red", "tab:blue")):
        sel = [r for r in runs if r["placement"] == placement]
        ks = sorted(sel[0]["per_strain"], key=int)
        m = np.array([[r["per_strain"][k] for k in ks] for r in sel])
        mu, se = m.mean(axis=0), m.std(axis=0, ddof=1) / math.sqrt(len(sel))
        xs = np.array([int(k) + 0.5 for k in ks])
        ax.fill_between(xs, mu - se, mu + se, color=colour, alpha=0.25, lw=0)
        ax.plot(xs, mu, color=colour, lw=1, label=f"grainflow, {placement} placement ({len(sel)} seeds, mean ± s.e.)")
    if args.lammps_mf is not None:
        lm, le = args.lammps_mf
        ax.axhspan(lm - le, lm + le, color="0.5", alpha=0.3, lw=0,
                   label="LAMMPS k_n = 10⁷, own packings, strain 10–30 (nine seeds)")
    ax.set_xlabel("strain γ̇t")
    ax.set_ylabel("mean-flow energy (1/N) Σ_b n_b ū_b²  [(σγ̇)²]")
    ax.set_xlim(0, args.strain)
    ax.set_ylim(bottom=0)
    ax.set_title(f"N = {args.n}, ν = {args.nu:g}, e = {args.e:g}, Δt·γ̇ = {args.dt:g}: mean flow of {LAYERS} layers, "
                 "per unit strain", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gf", default=str(ROOT / "target" / "release" / "grainflow"))
    ap.add_argument("--seeds", default="1,2,3,4,5,6,7,8")
    ap.add_argument("--strain", type=float, default=150.0)
    ap.add_argument("--phase-strain", type=float, default=30.0)
    ap.add_argument("--phase-seeds", default="2,6", help="uniform seeds whose mean-flow mode is followed "
                    "in both codes (full recordings: keep N small); empty for none")
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--nu", type=float, default=0.7)
    ap.add_argument("--e", type=float, default=0.5)
    ap.add_argument("--cores", default="0,1", help="the cores to pin the processes to, one process per core")
    ap.add_argument("--jobs", type=int, help="use only the first JOBS of --cores")
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the long runs' recordings")
    ap.add_argument("--quick", action="store_true", help="3 seeds, 6 strain, phase 3 strain, no LAMMPS")
    ap.add_argument("--work", type=Path, default=Path("/tmp/grainflow-secondary-flow"))
    ap.add_argument("--out", type=Path, default=HERE / "secondary_flow.md")
    args = ap.parse_args()
    cores = [int(c) for c in args.cores.split(",")][:args.jobs]
    for c in cores:
        FREE_CORES.put(c)
    args.jobs = len(cores)
    global LAYERS
    LAYERS = layers_for(args.n, args.nu)
    if args.quick:
        args.seeds, args.strain, args.phase_strain, args.phase_seeds, args.no_lammps = "1,2,3", 6.0, 3.0, "2", True
    seeds = [int(s) for s in args.seeds.split(",")]
    phase_seeds = [int(s) for s in args.phase_seeds.split(",") if s]  # "" = no phase runs
    args.edges = [e for e in (0, 2, 5, 10, 20, 30, 50, 75, 100, 125, 150) if e < args.strain] + [args.strain]
    if not Path(args.gf).exists():
        sys.exit(f"no grainflow binary at {args.gf} (cargo build --release -p grainflow, or --gf)")
    if not args.no_lammps and not LMP.exists():
        sys.exit(f"no LAMMPS at {LMP}: .venv/bin/pip install -r docs/bench/peers/requirements.txt, or --no-lammps")
    args.work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()
    started = _dt.datetime.now(_dt.timezone.utc)
    head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    sha = subprocess.run(["sha256sum", args.gf], capture_output=True, text=True).stdout[:12]
    args.lammps_mf = None
    if NINE_SEEDS.exists() and (args.n, args.nu, args.e) == (1000, 0.7, 0.5):
        d = json.loads(NINE_SEEDS.read_text())
        mfs = [r["obs"]["mf"][0] for sc in d["scenes"] for r in sc["runs"]
               if r["code"] == "lammps" and r["level"] == "kn=1e+07"]
        args.lammps_mf = mean_se(mfs)
        args.lammps_n = len(mfs)

    jobs = [(p, s) for s in seeds for p in PLACEMENTS]
    with ThreadPoolExecutor(args.jobs) as ex:
        futs = [ex.submit(on_free_core, long_run, args, p, s) for p, s in jobs]
        runs = [f.result() for f in futs]
        print(f"long runs done: {len(runs)}", file=sys.stderr)
        gfm = {}
        futs = {s: ex.submit(on_free_core, gf_modes, args, s) for s in phase_seeds}
        for s, f in futs.items():
            gfm[s] = f.result()
        lmm = {}
        lmp_rms = {}
        if not args.no_lammps:
            futs = {s: ex.submit(on_free_core, lammps_packing_rms, args, s) for s in seeds}
            lmp_rms = {s: f.result() for s, f in futs.items()}
            futs = {s: ex.submit(on_free_core, lammps_from, args, s, gfm[s][1]) for s in phase_seeds}
            for s, f in futs.items():
                lmm[s] = f.result()
    load1 = os.getloadavg()
    # the raw data beside the report
    args.out.with_suffix(".json").write_text(json.dumps({"runs": runs, "gf_modes": {s: v[0] for s, v in gfm.items()},
                                                         "lammps_modes": lmm}, indent=1))
    fig_path = args.out.with_suffix(".png")
    figure(runs, fig_path, args)

    out = []
    w = out.append
    w("# The secondary flow seeded by the initial placement")
    w("")
    w(f"Generated by `python3 docs/bench/secondary_flow.py{' ' + ' '.join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else ''}` "
      f"on {started:%Y-%m-%d %H:%M} UTC, HEAD {head}, grainflow binary sha256 {sha}; machine: {os.cpu_count()} cores, "
      f"load {load0[0]:.2f} at the start and {load1[0]:.2f} at the end (1-minute averages); "
      f"{args.jobs} process(es) at a time, each pinned to one core.")
    w("")
    w(f"**Scene**: N = {args.n}, 50:50 bidisperse (diameter ratio 1.4), ν = {args.nu:g}, e = {args.e:g}, γ̇ = 1, Δt·γ̇ = {args.dt:g}, "
      f"`workflow/template.toml` otherwise; seeds {', '.join(map(str, seeds))}; each placement "
      "(`--set grains.placement=…`) from the same seeds. *Mean flow* = (1/N) Σ_b n_b ū_b², ū_b the mean δv_x of the "
      f"grains in horizontal layer b of {LAYERS} (grainflow's `dvx2_mean_flow`); T = δv², T_thermal = δv² − mean "
      "flow, p = p^s + p^k. Values are seed means ± their standard errors (the seed-to-seed spread / √seeds).")
    w("")
    w("## The initial state")
    w("")
    w(f"RMS of the grains' area (D²) in the {LAYERS} layers about its mean, step 0 (after the overlap minimisation):")
    w("")
    w("| placement | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |")
    w("|---|" + "---|" * (len(seeds) + 1))
    for p in PLACEMENTS:
        v = [r["layer_area_rms"] for r in runs if r["placement"] == p]
        w(f"| {p} | " + " | ".join(f"{x:.4f}" for x in v) + f" | {np.mean(v):.4f} |")
    if lmp_rms:
        v = [lmp_rms[s] for s in seeds]
        w("| LAMMPS's own packing (peers.py, in.prep.lmp) | " + " | ".join(f"{x:.4f}" for x in v)
          + f" | {np.mean(v):.4f} |")
    w("")
    w("## The mean flow, T and p over the run")
    w("")
    w(f"![mean-flow energy per unit strain]({fig_path.name})  (raw data: {args.out.with_suffix('.json').name})")
    w("")
    keys = list(runs[0]["windows"])
    w("Mean-flow energy by strain window:")
    w("")
    w("| placement | " + " | ".join(keys) + " |")
    w("|---|" + "---|" * len(keys))
    stat = {}
    for p in PLACEMENTS:
        sel = [r for r in runs if r["placement"] == p]
        for k in keys:
            for o in ("mf", "T", "T_thermal", "p"):
                stat[(p, k, o)] = mean_se([r["windows"][k][o] for r in sel])
        w(f"| {p} | " + " | ".join(f"{stat[(p, k, 'mf')][0]:.4f} ± {stat[(p, k, 'mf')][1]:.4f}" for k in keys) + " |")
    if args.lammps_mf is not None:
        w("")
        w(f"LAMMPS (k_n = 10⁷) from its own packings (compressed from a dilute gas, docs/bench/peers/in.prep.lmp), "
          f"strain 10–30, {args.lammps_n} seeds ({NINE_SEEDS.relative_to(ROOT)}): mean flow "
          f"{args.lammps_mf[0]:.4f} ± {args.lammps_mf[1]:.4f}.")
    w("")
    w("T, T_thermal and p, uniform against stratified placement, in the windows that peers.py's runs use "
      "(10 strain of warm-up, 20 of production) and late in the run:")
    w("")
    w("| window | observable | uniform | stratified | uniform vs stratified |")
    w("|---|---|---|---|---|")
    combos = []
    if all(k in keys for k in ("10-20", "20-30")):
        combos.append(("10–30", ("10-20", "20-30")))
    if all(k in keys for k in ("75-100", "100-125", "125-150")):
        combos.append(("75–150", ("75-100", "100-125", "125-150")))
    if not combos:
        combos = [(k, (k,)) for k in keys]
    for label, ks in combos:
        for o in ("mf", "T", "T_thermal", "p"):
            vals = {}
            for p in PLACEMENTS:
                sel = [r for r in runs if r["placement"] == p]
                # the window's mean per seed: windows weighted by their strain length
                lens = [float(k.split("-")[1]) - float(k.split("-")[0]) for k in ks]
                per_seed = [sum(r["windows"][k][o] * L for k, L in zip(ks, lens)) / sum(lens) for r in sel]
                vals[p] = mean_se(per_seed)
            name = {"mf": "mean flow", "T": "T", "T_thermal": "T_thermal", "p": "p"}[o]
            w(f"| {label} | {name} | {vals['uniform'][0]:.4f} ± {vals['uniform'][1]:.4f} | "
              f"{vals['stratified'][0]:.4f} ± {vals['stratified'][1]:.4f} | {rel(vals['uniform'], vals['stratified'])} |")
    w("")
    if not phase_seeds:
        args.out.write_text("\n".join(out) + "\n")
        print(f"wrote {args.out} and {fig_path}", file=sys.stderr)
        return
    w("## The same initial state in LAMMPS")
    w("")
    w(f"ū(y) ≈ a cos 2πy/L_y + b sin 2πy/L_y fitted to the {LAYERS} layer means, averaged over each unit of strain, "
      "for uniform placements: grainflow (every 50th step of a full recording) and LAMMPS at k_n = 10⁷ started from "
      "grainflow's step 0 (same positions and diameters, affine velocities, no warm-up)" +
      (" — not run (`--no-lammps`)." if args.no_lammps else "."))
    w("")
    hdr = "| strain | " + " | ".join(f"seed {s} grainflow (a, b) | seed {s} LAMMPS (a, b)" if lmm else f"seed {s} grainflow (a, b)"
                                     for s in phase_seeds) + " |"
    w(hdr)
    w("|---|" + "---|" * (len(phase_seeds) * (2 if lmm else 1)))
    for k in range(int(round(args.phase_strain))):
        cells = []
        for s in phase_seeds:
            a, b = gfm[s][0][k]
            cells.append(f"{a:+.3f}, {b:+.3f}")
            if lmm:
                a, b = lmm[s][k]
                cells.append(f"{a:+.3f}, {b:+.3f}")
        w(f"| {k}–{k + 1} | " + " | ".join(cells) + " |")
    w("")
    args.out.write_text("\n".join(out) + "\n")
    print(f"wrote {args.out} and {fig_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
