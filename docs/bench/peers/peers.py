#!/usr/bin/env python3
"""grainflow against LAMMPS, side by side: speed per unit strain at matched accuracy (issue 13, goal 1).

Runs both codes on the same scene (2D frictionless inelastic bidisperse disks 1:1.4, 50:50, simple
shear at constant volume with Lees-Edwards boundaries, gamma_dot = 1), interleaved in one invocation,
each pinned to one core, and writes docs/bench/peers.json (raw data) and docs/bench/peers.md (report).

  python3 docs/bench/peers/peers.py                      # the committed report (N = 1000)
  python3 docs/bench/peers/peers.py --quick              # whole path in about a minute, to a temp dir
  python3 docs/bench/peers/peers.py --from-data          # redraw peers.md from peers.json alone
  python3 docs/bench/peers/peers.py --scenes all --n 1000,16000   # the issue's full grid

LAMMPS (pip `lammps[mpi]`, pinned in requirements.txt) is installed on demand into the project venv
(.venv, created by tests/setup-python.sh if missing).  The script needs Python 3.11; once the venv
exists it re-executes itself under the venv's Python (pyarrow, pinned in tests/requirements.txt and in
requirements.txt, reads grainflow's per-step time series).

Units and conversions (../shared/peers/lammps/units_conversion.md, re-derived in peers.md):
LAMMPS length d_small, mass rho d_small^2; grainflow length sigma = 1.2 d_small, mass rho sigma^2.
p_G = p_L / 1.44,  s_G = -s_L / 1.44  (LAMMPS s = -P_xy > 0, grainflow s = Sigma_xy < 0),
T_G = dv2_L / 1.44 with T = dv2 = <|v - u(y)|^2> per grain (grainflow's temperature).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import functools
import json
import math
import os
import random
import re
import resource
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]                       # the repository (docs/bench/peers -> root)
VENV = ROOT / ".venv"
LMP = VENV / "bin" / "lmp"
GF = ROOT / "target" / "release" / "grainflow"   # the release binary every script runs by default
C = 1.44                                     # (sigma / d_small)^2
ALL_NU = (0.7, 0.8, 0.82)
ALL_E = (0.0, 0.5, 0.9)
# the N = 1000 grid, the scenes the shared 2026-12-15 set-up measured first (so that a stopped run has them)
DEFAULT_SCENES = "0.8:0.5,0.7:0.9,0.8:0.9,0.7:0.5,0.8:0,0.7:0,0.82:0.9,0.82:0.5,0.82:0"
OBS = ("p", "s", "T")
# reported beside OBS, not part of the criterion: T about the layers' mean flow (grainflow's dv2_thermal), which
# leaves out a box-sized secondary flow whose strength differs between the codes (docs/performance.md, goal 1,
# "What the nu = 0.7, e = 0.5 disagreement was"), and that flow's energy
THERMAL_OBS = ("T_thermal", "mf")
MEAN_FLOW_LAYER_WIDTH = 4.0                  # sigma; temperature.rs's MEAN_FLOW_LAYER_WIDTH
# grainflow time steps per scene when --dt is not given: the default 1e-3 and two finer ones; 3e-5 is added
# where docs/bench/accuracy.md (N = 400, 2026-12-17) needs it for 2 % (nu = 0.82 with e = 0.5, 0.9; T = dv2
# there is +9 % at 3e-4 and +5 % at 1e-4 for e = 0.9). For p, s, T alone it finds nothing beyond 2 % from 3e-4
# on elsewhere (p^s and s^s at nu = 0.7, e = 0.9, 3e-4 read beyond, likely by chance: within at 1e-3 and 1e-4).
DT_BASE = [1e-3, 3e-4, 1e-4]
DT_EXTRA = {(0.82, 0.5): [3e-5], (0.82, 0.9): [3e-5]}


def dt_levels(args, nu: float, e: float) -> list[float]:
    if args.dt:
        return list(args.dt)
    return DT_BASE + DT_EXTRA.get((nu, e), [])
TOL = 0.02                                    # the goal's 2 %
CRITERIA = ("strict", "lenient")


# ----------------------------------------------------------------------------- environment
def ensure_env(skip_install: bool, script: str = __file__) -> None:
    """Create the venv (tests/setup-python.sh) and install LAMMPS if `lmp` is missing, then
    re-execute `script` (this one, or a script importing it) under the venv's Python."""
    if not (VENV / "bin" / "python").exists():
        print("peers: creating the project venv with tests/setup-python.sh", flush=True)
        subprocess.run([str(ROOT / "tests" / "setup-python.sh")], check=True)
    if not LMP.exists() and not skip_install:
        print("peers: installing LAMMPS into .venv (docs/bench/peers/requirements.txt)", flush=True)
        subprocess.run([str(VENV / "bin" / "pip"), "install", "--disable-pip-version-check",
                        "-r", str(HERE / "requirements.txt")], check=True)
    if Path(sys.prefix).resolve() != VENV.resolve():
        os.execv(str(VENV / "bin" / "python"), [str(VENV / "bin" / "python"), script] + sys.argv[1:])


def sh(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ""


def machine() -> dict:
    model, cpus = "", os.cpu_count()
    for line in sh(["lscpu"]).splitlines():
        k, _, v = line.partition(":")
        if k.strip() == "Model name":
            model = v.strip()
        elif k.strip() == "CPU(s)":
            cpus = int(v.strip())
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f"{kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return {"model": model, "cores": cpus, "memory": mem, "kernel": os.uname().release}


def git_info() -> dict:
    commit = sh(["git", "-C", str(ROOT), "rev-parse", "HEAD"])
    dirty = sh(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"])
    return {"commit": commit, "dirty": bool(dirty)}


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


# ----------------------------------------------------------------------------- timing
def timed(cmd: list[str], cwd: Path, log: Path) -> dict:
    """Run one process to completion; CPU seconds (user + sys of it and its waited-for
    descendants) from getrusage(RUSAGE_CHILDREN) differences: one process at a time."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    la0 = loadavg()
    t0 = time.perf_counter()
    with open(log, "w") as out:
        rc = subprocess.run(cmd, cwd=cwd, stdout=out, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if rc != 0:
        tail = log.read_text(errors="replace")[-3000:]
        raise RuntimeError(f"command failed ({rc}): {shlex.join(cmd)}\n{tail}")
    return {"cpu_s": round(cpu, 3), "wall_s": round(wall, 3), "load_before": la0, "load_after": loadavg(),
            "user_s": round(r1.ru_utime - r0.ru_utime, 3), "sys_s": round(r1.ru_stime - r0.ru_stime, 3)}


# ----------------------------------------------------------------------------- statistics
def batch_means(x: list[float], nb: int) -> tuple[float, float, int]:
    """Mean and its standard error from nb contiguous batches of equal length (the samples are
    equally spaced in strain in both codes, so batches are equal strain blocks)."""
    n = len(x) // nb * nb
    if n == 0 or nb < 2:
        return float("nan"), float("nan"), 0
    x = x[len(x) - n:]
    k = n // nb
    bm = [sum(x[i * k:(i + 1) * k]) / k for i in range(nb)]
    m = sum(bm) / nb
    var = sum((b - m) ** 2 for b in bm) / (nb - 1)
    return m, math.sqrt(var / nb), nb


def drift(x: list[float], nb: int) -> tuple[float, float] | None:
    """Stationarity check of a production series: the mean of its second half over that of its
    first, minus one, and the first-order error of that ratio, each half's error from its own
    nb/2 batches (the samples batch_means uses). A flow still relaxing from its start state reads
    beyond its error here (grainflow and LAMMPS start differently: grainflow with thermal noise,
    LAMMPS cold on the affine profile). None when nb < 4."""
    h = nb // 2
    n = len(x) // (2 * h) * (2 * h)
    if h < 2 or n == 0:
        return None
    x = x[len(x) - n:]
    m1, e1, _ = batch_means(x[:n // 2], h)
    m2, e2, _ = batch_means(x[n // 2:], h)
    d, e = ratio_err(m2, e2, m1, e1)
    return None if d is None else (d, e)


DRIFT_OBS = ("p", "T")                        # the series checked for stationarity


def ratio_err(a, ea, b, eb):
    """a/b - 1 and its error (independent errors, first order)."""
    if not (a and b) or any(v is None or (isinstance(v, float) and math.isnan(v)) for v in (a, ea, b, eb)):
        return None, None
    r = a / b
    return r - 1.0, abs(r) * math.hypot(ea / a, eb / b)


# ----------------------------------------------------------------------------- LAMMPS side
def write_init(n: int, nu0: float, seed: int, out: Path) -> float:
    """Random sequential addition of N/2 small (d = 1) and N/2 large (d = 1.4) disks at
    packing fraction nu0 in a square periodic box (LAMMPS data file, atom_style sphere).
    Same algorithm as ../shared/peers/lammps/gen_init.py. Returns the total disk area."""
    rng = random.Random(seed)
    d = [1.0] * (n // 2) + [1.4] * (n - n // 2)
    typ = [1] * (n // 2) + [2] * (n - n // 2)
    area = sum(math.pi * (di / 2) ** 2 for di in d)
    L = math.sqrt(area / nu0)
    order = sorted(range(n), key=lambda i: -d[i])
    nc = max(1, int(L / 1.4))
    cs = L / nc
    cells: dict = {}
    pos = [None] * n
    for i in order:
        for _ in range(100000):
            x, y = rng.random() * L, rng.random() * L
            cx, cy = int(x / cs) % nc, int(y / cs) % nc
            ok = True
            for ix in (-1, 0, 1):
                for iy in (-1, 0, 1):
                    for j in cells.get(((cx + ix) % nc, (cy + iy) % nc), ()):
                        dx = x - pos[j][0]
                        dy = y - pos[j][1]
                        dx -= L * round(dx / L)
                        dy -= L * round(dy / L)
                        if dx * dx + dy * dy < (0.5 * (d[i] + d[j]) * 1.02) ** 2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[i] = (x, y)
                cells.setdefault((cx, cy), []).append(i)
                break
        else:
            raise RuntimeError("random insertion failed")
    with open(out, "w") as f:
        f.write(f"# random RSA 2D bidisperse disks N={n} nu0={nu0} seed={seed} (peers.py)\n\n")
        f.write(f"{n} atoms\n2 atom types\n\n")
        f.write(f"0.0 {L:.12f} xlo xhi\n0.0 {L:.12f} ylo yhi\n-0.5 0.5 zlo zhi\n0.0 0.0 0.0 xy xz yz\n\n")
        f.write("Atoms # sphere\n\n")
        for i in range(n):
            f.write(f"{i + 1} {typ[i]} {d[i]:.3f} 1.0 {pos[i][0]:.12f} {pos[i][1]:.12f} 0.0\n")
    return area


def lammps_version() -> str:
    # the version banner of the installed build (lmp -h prints it on its first lines)
    out = sh([str(LMP), "-h"])
    m = re.search(r"LAMMPS.*?\((\d+ \w+ \d{4}[^)]*)\)", out) or re.search(r"(\d+ \w{3} \d{4}[^\n]*)", out)
    pip = sh([str(VENV / "bin" / "pip"), "show", "lammps"])
    pv = re.search(r"^Version: (.*)$", pip, re.M)
    return (m.group(1).strip() if m else "?") + (f" (pip lammps {pv.group(1)})" if pv else "")


def lammps_prep(work: Path, n: int, nu: float, seed: int, pin: list[str], quick: bool) -> dict:
    d = work / "lammps"
    d.mkdir(parents=True, exist_ok=True)
    for f in ("in.contact.lmp", "in.prep.lmp", "in.shear.lmp"):
        shutil.copy(HERE / f, d / f)
    data = d / f"data.N{n}_nu{nu}_s{seed}"
    if data.exists():
        return {"data": data.name, "cached": True}
    init = d / f"init.N{n}_s{seed}"
    area = write_init(n, 0.30, seed, init)
    cmd = pin + [str(LMP), "-in", "in.prep.lmp", "-var", "nu", f"{nu}", "-var", "adisk", f"{area:.9f}",
                 "-var", "init", init.name, "-var", "out", data.name, "-log", f"log.prep.N{n}_nu{nu}_s{seed}",
                 "-screen", "none"]
    if quick:
        cmd += ["-var", "tcomp", "3", "-var", "trelax", "2"]
    t = timed(cmd, d, d / f"out.prep.N{n}_nu{nu}_s{seed}")
    return {"data": data.name, "cached": False, **t}


def zeta_limited(e: float) -> float:
    """Damping ratio ζ of the *clamped* linear spring-dashpot (`limit_damping`: the normal force
    max(0, k δ + c δ̇), c = 2 ζ √(k m_eff)) whose binary collision has restitution e.

    Head-on, the overlap is δ(t) = v₀ e^{−ζω₀t} sin(ω_d t)/ω_d (ω_d = ω₀√(1 − ζ²)) until the force
    first reaches zero, at t* < π/ω_d where δ is still positive; from then on the force stays zero
    (k δ + c δ̇ only falls as δ shrinks at constant δ̇ < 0), so e = −δ̇(t*)/v₀. e falls
    monotonically with ζ, to 0.1355 at ζ → 1 (critical damping): smaller e cannot be reached by
    an underdamped clamped contact. Both roots by bisection (units ω₀ = v₀ = 1)."""
    def e_of(z: float) -> float:
        wd = math.sqrt(1.0 - z * z)
        def ddot(t: float) -> float:
            return math.exp(-z * t) * (math.cos(wd * t) - z * math.sin(wd * t) / wd)
        def force(t: float) -> float:
            return math.exp(-z * t) * math.sin(wd * t) / wd + 2.0 * z * ddot(t)
        lo, hi = 1e-12, math.pi / wd          # force > 0 just after impact, < 0 at δ = 0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if force(mid) > 0.0 else (lo, mid)
        return -ddot(lo)
    z_max = 0.999
    if not e_of(z_max) < e < 1.0:
        raise ValueError(f"--limit-damping: restitution e = {e:g} is outside ({e_of(z_max):.4f}, 1), the range "
                         "an underdamped clamped linear spring-dashpot can reach")
    lo, hi = 0.0, z_max
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if e_of(mid) > e else (lo, mid)
    return 0.5 * (lo + hi)


# How far (relative) a small-large collision's restitution may be from the small-small one's: the law has
# no scale, but Δt = t_c/50 of a small-small contact resolves a small-large one in more steps (at e = 0.2:
# 0.2010 against 0.2000; a small-small impact at speed 5, in 36 steps, 0.1984).
TSUJI_CHECK_TOL = 0.01


def binary_restitution(tsuji_c: float, diameters: tuple[float, float] = (1.0, 1.0)) -> float:
    """Restitution of LAMMPS's head-on binary collision with in.contact.lmp's Hertz law (`hertz 1`,
    damping tsuji with coefficient `tsuji_c`): two disks of these diameters (areal density 1),
    one at speed 1 onto the other at rest, run until they have separated."""
    with tempfile.TemporaryDirectory(prefix="peers_tsuji_") as tmp:
        work = Path(tmp)
        (d1, d2) = diameters
        gap = 1e-3
        x2 = 0.5 * (d1 + d2) + gap
        types = (1 if d1 == 1.0 else 2, 1 if d2 == 1.0 else 2)
        cmds = ["dimension 2", "units lj", "atom_style sphere", "atom_modify map array", "boundary m m p",
                "region box block -5 10 -5 5 -0.5 0.5", "create_box 2 box",
                f"create_atoms {types[0]} single 0.0 0.0 0.0", f"create_atoms {types[1]} single {x2!r} 0.0 0.0",
                "set type 1 diameter 1.0", "set type 2 diameter 1.4", "set type 1 density/disc 1.0",
                "set type 2 density/disc 1.0", "variable kn index 1e6", "variable e index 0.5",
                "variable hertz index 1", f"variable tsuji_c index {tsuji_c!r}",
                f"include {HERE / 'in.contact.lmp'}", "velocity all set 0.0 0.0 0.0", "group g1 id 1",
                "velocity g1 set 1.0 0.0 0.0", "fix 1 all nve/sphere disc", "fix 2 all enforce2d", "thermo 0",
                f"variable nrun equal round(({gap!r}+20*${{tc}})/${{dt}})", "run ${nrun}",
                'print "STATE $(x[2]-x[1]:%.17g) $(vx[1]:%.17g) $(vx[2]:%.17g)"']
        (work / "in.binary.lmp").write_text("\n".join(cmds) + "\n")
        out = subprocess.run([str(LMP), "-in", "in.binary.lmp", "-log", "none", "-nocite"],
                             capture_output=True, text=True, check=True, cwd=work).stdout
        f = next(ln.split() for ln in out.splitlines() if ln.startswith("STATE"))
        dist, v1, v2 = (float(x) for x in f[1:4])
        if dist <= 0.5 * (d1 + d2) or v2 < v1:
            raise RuntimeError(f"binary collision (tsuji_c = {tsuji_c!r}) not over after 20 t_c")
        return v2 - v1


@functools.cache
def tsuji_coefficient(e: float) -> float:
    """The `damping tsuji` coefficient c whose Hertz binary collision (in.contact.lmp, `hertz 1`)
    has restitution e, by bisection on LAMMPS's own collision. LAMMPS maps c to the damping by
    Tsuji's polynomial, α(c), η = α √(m_eff F/δ); the disks' collision then does not have
    restitution c (measured: c = 0 gives e = 0.110, the most dissipative Hertz contact it offers).
    With no scale in the law, the restitution is the same for every pair type (checked here on a
    small-large pair, to TSUJI_CHECK_TOL) and every impact speed, up to the time step's
    resolution of the contact."""
    e_min, e_max = binary_restitution(0.0), binary_restitution(1.0)
    if not e_min < e < e_max:
        raise ValueError(f"--law hertz: restitution e = {e:g} is outside ({e_min:.4f}, {e_max:.4f}), the range "
                         "LAMMPS's Hertz contact with `damping tsuji` can reach")
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if binary_restitution(mid) < e else (lo, mid)
    c = 0.5 * (lo + hi)
    e_sl = binary_restitution(c, (1.0, 1.4))
    if abs(e_sl - e) > TSUJI_CHECK_TOL * e:
        raise RuntimeError(f"--law hertz: c = {c:.6f} gives e = {e:g} small-small but {e_sl:.5f} small-large")
    return c


def hertz_vars(e: float) -> dict:
    """in.contact.lmp's index variables for Hertz's law with restitution e (`--law hertz`)."""
    return {"hertz": 1, "tsuji_c": tsuji_coefficient(e)}


def layers_for(n: int, nu: float) -> int:
    """grainflow's layer count for the mean flow (temperature.rs, `mean_flow_layers`):
    B = floor(L_y / 4σ), L_y the square box's side in σ (σ = 1.2 d_small, the mean diameter). LAMMPS needs it
    before any grainflow run exists, so it is computed here from the scene, not read from a recording."""
    area = n / 2 * math.pi / 4 * ((1 / 1.2) ** 2 + (1.4 / 1.2) ** 2)
    return max(1, int(math.sqrt(area / nu) / MEAN_FLOW_LAYER_WIDTH))


def lammps_layer_samples(path: Path) -> list[tuple[int, list[float], list[float]]]:
    """in.shear.lmp's `${ts}.layers` (`fix ave/chunk`, one instantaneous sample per block): "step chunks count",
    then per layer "chunk coord count mean(dvx)". Returns (step, counts n_b, mean dvx u_b) per sample, u_b in
    LAMMPS's units (d_small γ̇)."""
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    out = []
    i = 0
    while i < len(lines):
        step, nch = int(lines[i][0]), int(lines[i][1])
        rows = lines[i + 1:i + 1 + nch]
        out.append((step, [float(r[2]) for r in rows], [float(r[3]) for r in rows]))
        i += 1 + nch
    return out


def lammps_layers(path: Path) -> list[tuple[int, float]]:
    """(step, (1/N) sum_b n_b u_b^2) per sample of `lammps_layer_samples`, in grainflow's units (σγ̇)²: the
    energy of the layers' mean flow about the affine profile, grainflow's `dvx2_mean_flow`."""
    return [(step, sum(c * u * u for c, u in zip(n, us)) / sum(n) / C)
            for step, n, us in lammps_layer_samples(path)]


def lammps_run(work: Path, n: int, nu: float, e: float, kn: float, seed: int, warmup: float, strain: float,
               pin: list[str], nb: int, limit: bool = False, law: str = "linear") -> dict:
    d = work / "lammps"
    tag = (f"N{n}_nu{nu}_e{e}_kn{kn:g}_s{seed}" + ("_limited" if limit else "")
           + ("_hertz" if law == "hertz" else ""))
    cmd = pin + [str(LMP), "-in", "in.shear.lmp", "-var", "data", f"data.N{n}_nu{nu}_s{seed}",
                 "-var", "kn", f"{kn:g}", "-var", "e", f"{e}", "-var", "geq", f"{warmup}",
                 "-var", "gprod", f"{strain}", "-var", "ts", f"ts.{tag}", "-log", f"log.{tag}", "-screen", "none",
                 "-var", "layers", str(layers_for(n, nu))]
    if limit:
        cmd += ["-var", "limit", "1", "-var", "zeta_limited", repr(zeta_limited(e))]
    if law == "hertz":
        cmd += [a for k, v in hertz_vars(e).items() for a in ("-var", k, repr(v))]
    t = timed(cmd, d, d / f"out.{tag}")
    log = (d / f"log.{tag}").read_text()
    dt = float(re.search(r"^CONTACT .* dt=([\d.eE+-]+)", log, re.M).group(1))
    m = re.search(r"STEPS_PER_UNIT_STRAIN (\d+) neq=(\d+) nprod=(\d+)", log)
    nstrain, neq, nprod = (int(g) for g in m.groups())
    loops = re.findall(r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps", log)
    cpu_use = re.findall(r"^([\d.]+)% CPU use", log, re.M)
    rows = [list(map(float, ln.split())) for ln in (d / f"ts.{tag}").read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    # columns: step strain p s p_vir s_vir p_kin s_kin T dv2
    col = {k: [r[i] for r in rows] for i, k in enumerate(
        ["step", "strain", "p", "s", "p_vir", "s_vir", "p_kin", "s_kin", "T_L", "dv2"])}
    # the layers' mean flow, sampled at the end of every block (and once where the production starts)
    mf_at = dict(lammps_layers(d / f"ts.{tag}.layers"))
    missing = [int(st) for st in col["step"] if int(st) not in mf_at]
    if missing:
        raise RuntimeError(f"{tag}: ts.{tag}.layers has no sample at {len(missing)} of the {len(rows)} block ends "
                           f"(first: step {missing[0]})")
    mf = [mf_at[int(st)] for st in col["step"]]
    conv = {  # to grainflow's units and signs
        "p": [v / C for v in col["p"]],
        "s": [-v / C for v in col["s"]],
        "T": [v / C for v in col["dv2"]],
        "T_dof": [v / C**2 for v in col["T_L"]],          # sum m |v-u|^2 / (2N-2), grainflow mass units
        "p_contact": [v / C for v in col["p_vir"]],
        "p_kinetic": [v / C for v in col["p_kin"]],
        "mf": mf,
        "T_thermal": [v / C - m for v, m in zip(col["dv2"], mf)],
    }
    obs = {}
    for k, v in conv.items():
        mean, err, b = batch_means(v, nb)
        obs[k] = [mean, err]
    drifts = {k: drift(conv[k], nb) for k in DRIFT_OBS}
    strain_total = (neq + nprod) * dt
    return {"code": "lammps", "level": f"kn={kn:g}", "kn": kn, "e_run": e, "seed": seed, "dt": dt, "tag": tag,
            "steps_per_strain": nstrain, "steps": neq + nprod, "strain_total": strain_total,
            "strain_production": nprod * dt, "samples": len(rows), "batches": nb,
            "loop_wall_s": [float(lp[0]) for lp in loops], "cpu_use_pct": [float(c) for c in cpu_use],
            **t, "cpu_per_strain": t["cpu_s"] / strain_total, "obs": obs, "drift": drifts}


# ----------------------------------------------------------------------------- grainflow side
def gf_tag_suffix(settings: list[str]) -> str:
    """The part of a run's file tag naming its extra `--set KEY=VALUE` settings (`--gf-set`), so
    that runs with other settings never share a file."""
    return "".join("_" + re.sub(r"[^A-Za-z0-9.+-]", "-", kv) for kv in settings)


def gf_run(work: Path, gf: str, n: int, nu: float, e: float, dt: float, seed: int, warmup: float,
           strain: float, pin: list[str], nb: int, keep: bool, settings: list[str] = ()) -> dict:
    d = work / "grainflow"
    d.mkdir(parents=True, exist_ok=True)
    tag = f"N{n}_nu{nu}_e{e}_dt{dt:g}_s{seed}" + gf_tag_suffix(list(settings))
    rec = d / f"{tag}.mcap"
    total = warmup + strain
    cmd = pin + [gf, "simulate", str(ROOT / "workflow" / "template.toml"),
                 *(x for kv in settings for x in ("--set", kv)),
                 "--set", f"flow.packing_fraction={nu}", "--set", f"flow.restitution={e}",
                 "--set", f"time.dt={dt:g}", "--set", f"time.strain={total:g}",
                 "--set", f"time.warmup_strain={warmup:g}", "--set", f"grains.count={n}",
                 "--set", f"seed={seed}", "--out", str(rec), "--quiet", "--overwrite", "--force"]
    t = timed(cmd, d, d / f"out.sim.{tag}")
    size = rec.stat().st_size
    adir = d / f"analysis.{tag}"
    acmd = pin + [gf, "analyze", str(rec), "--out", str(adir), "--no-figures",
                  "--observables", "stress,temperature"]
    ta = timed(acmd, d, d / f"out.analyze.{tag}")
    import pyarrow.parquet as pq  # noqa: PLC0415  (the venv's; see the module docstring)
    ts = pq.read_table(adir / tag / "timeseries.parquet",
                       columns=["step", "strain", "p_s", "s_s", "p_k", "s_k", "dv2", "kinetic_energy",
                                "dvx2_mean_flow", "dv2_thermal"]).to_pydict()
    summ = json.loads((adir / "summary.json").read_text())[0]
    steps = ts["step"]
    series = {
        "p": [a + b for a, b in zip(ts["p_s"], ts["p_k"])],
        "s": [a + b for a, b in zip(ts["s_s"], ts["s_k"])],
        "T": ts["dv2"],
        "T_dof": [2 * k / (2 * n - 2) for k in ts["kinetic_energy"]],
        "p_contact": ts["p_s"],
        "p_kinetic": ts["p_k"],
        "mf": ts["dvx2_mean_flow"],
        "T_thermal": ts["dv2_thermal"],
    }
    obs = {}
    for k, v in series.items():
        mean, err, b = batch_means(v, nb)
        obs[k] = [mean, err]
    drifts = {k: drift(series[k], nb) for k in DRIFT_OBS}
    # cross-check with grainflow's own summary (its mean over the same steps, its blocking error)
    own = {"p_s": [summ.get("p_s"), summ.get("p_s_err")], "s_s": [summ.get("s_s"), summ.get("s_s_err")],
           "dv2": [summ.get("dv2"), summ.get("dv2_err")], "p_total": [summ.get("p_total"), summ.get("p_total_err")]}
    if not keep:
        rec.unlink()
    return {"code": "grainflow", "level": f"dt={dt:g}", "dt": dt, "e_run": e, "seed": seed, "tag": tag,
            "steps": int(round(total / dt)), "strain_total": total, "strain_production": strain,
            "samples": len(steps), "first_step": steps[0] if steps else None, "batches": nb,
            "recording_bytes": size, **t, "cpu_per_strain": t["cpu_s"] / total,
            "analyze": {"cpu_s": ta["cpu_s"], "wall_s": ta["wall_s"]}, "summary": own, "obs": obs,
            "drift": drifts}


# ----------------------------------------------------------------------------- driver
def parse_scenes(s: str) -> list[tuple[float, float]]:
    if s == "all":
        return [(nu, e) for nu in ALL_NU for e in ALL_E]
    out = []
    for item in s.split(","):
        nu, e = item.split(":")
        out.append((float(nu), float(e)))
    return out


def floats(s: str) -> list[float]:
    return [float(x) for x in s.split(",") if x]


def run(args) -> dict:
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    pin = ["taskset", "-c", str(args.cpu)] if args.cpu >= 0 else []
    gf = args.gf
    header = {
        "date": now(),
        "command": ("python3 docs/bench/peers/peers.py " + shlex.join(sys.argv[1:])).strip(),
        "machine": machine(),
        "load_start": loadavg(),
        "grainflow_git": git_info(),
        "grainflow_binary": {"path": gf, "version": sh([gf, "--version"]), "sha256": sha256(Path(gf)),
                             "mtime": _dt.datetime.fromtimestamp(Path(gf).stat().st_mtime, _dt.timezone.utc)
                             .strftime("%Y-%m-%d %H:%M UTC")},
        "lammps_version": lammps_version(),
        "python": sys.version.split()[0],
        "settings": {"n": args.n, "scenes": args.scenes, "strain": args.strain, "warmup": args.warmup,
                     "batches": args.batches, "kn": args.kn, "dt": args.dt or "auto", "e0": args.e0,
                     "seeds": args.seeds, "cpu": args.cpu, "quick": args.quick,
                     "limit_damping": args.limit_damping, "law": args.law, "gf_set": args.gf_set,
                     "timing": "whole-process CPU seconds (user + sys) / total sheared strain (warm-up + production)"},
    }
    print(f"peers: {header['date']}, load {header['load_start']}, LAMMPS {header['lammps_version']}, "
          f"grainflow {header['grainflow_git']['commit'][:10]}", flush=True)
    t_start = time.perf_counter()
    scenes = []
    order = 0
    for n in args.n:
        for nu, e in parse_scenes(args.scenes):
            e_run = args.e0 if e == 0.0 else e
            sc = {"n": n, "nu": nu, "e": e, "e_run": e_run, "runs": [], "prep": []}
            for seed in args.seeds:
                sc["prep"].append({"seed": seed, **lammps_prep(work, n, nu, seed, pin, args.quick)})
                lam = [("lammps", kn) for kn in args.kn]
                gfl = [("grainflow", dt) for dt in dt_levels(args, nu, e)]
                seq = []   # interleaved: grainflow, LAMMPS, grainflow, LAMMPS, ...
                while lam or gfl:
                    if gfl:
                        seq.append(gfl.pop(0))
                    if lam:
                        seq.append(lam.pop(0))
                for code, lev in seq:
                    order += 1
                    label = f"N={n} nu={nu} e={e_run} seed={seed} {code} {'kn' if code == 'lammps' else 'dt'}={lev:g}"
                    print(f"peers: [{order}] {label} ...", end=" ", flush=True)
                    try:
                        if code == "lammps":
                            r = lammps_run(work, n, nu, e_run, lev, seed, args.warmup, args.strain, pin, args.batches,
                                           args.limit_damping, args.law)
                        else:
                            r = gf_run(work, gf, n, nu, e_run, lev, seed, args.warmup, args.strain, pin,
                                       args.batches, args.keep, args.gf_set)
                        r["order"] = order
                        print(f"{r['cpu_per_strain']:.3f} CPU s/strain, p={r['obs']['p'][0]:.4g}±{r['obs']['p'][1]:.2g}"
                              f" s={r['obs']['s'][0]:.4g} T={r['obs']['T'][0]:.4g}  (load {r['load_after'][0]})",
                              flush=True)
                    except Exception as exc:  # noqa: BLE001  (a failed run is reported, not hidden)
                        r = {"code": code, "level": f"{'kn' if code == 'lammps' else 'dt'}={lev:g}",
                             ("kn" if code == "lammps" else "dt"): lev, "seed": seed, "order": order,
                             "error": str(exc)[-2000:]}
                        print(f"FAILED: {str(exc)[:300]}", flush=True)
                    sc["runs"].append(r)
                    ck = work / "peers.checkpoint.json"   # a killed invocation leaves its data here
                    ck.write_text(json.dumps({"header": {**header, "complete": False, "load_end": loadavg(),
                                                         "wall_s": round(time.perf_counter() - t_start, 1)},
                                              "scenes": scenes + [sc]}, indent=1))
            scenes.append(sc)
    header["load_end"] = loadavg()
    header["complete"] = True
    header["wall_s"] = round(time.perf_counter() - t_start, 1)
    return {"header": header, "scenes": scenes}


# ----------------------------------------------------------------------------- analysis of the data
def replica_err(ms: list[float], es: list[float]) -> float:
    """Error of the mean of k independent runs with values ms and own errors es: the larger of
    their spread (sample standard deviation) and their own errors (rms), over sqrt(k) — the rule
    of `grainflow combine` for seeds of one point (`replica_mean` in
    crates/grainflow-analysis/src/combine.rs). One run's batch-means error tends to understate
    the spread between runs, which several seeds then measure."""
    k = len(ms)
    own = math.sqrt(sum(x * x for x in es) / k)
    sd = statistics.stdev(ms) if k > 1 else 0.0
    return max(sd, own) / math.sqrt(k)


def combine(runs: list[dict]) -> dict:
    """Runs of one code and level (one per seed) -> observables (mean over seeds, error
    `replica_err`) and the median CPU seconds per strain."""
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return {"failed": True, "errors": [r.get("error", "") for r in runs]}
    k = len(ok)
    obs = {}
    for q in ok[0]["obs"]:
        ms = [r["obs"][q][0] for r in ok]
        es = [r["obs"][q][1] for r in ok]
        obs[q] = [sum(ms) / k, replica_err(ms, es)]
    dr = {}
    for q in DRIFT_OBS:
        ds = [r.get("drift", {}).get(q) for r in ok]
        if ds and all(d is not None for d in ds):
            dr[q] = [sum(d[0] for d in ds) / k, replica_err([d[0] for d in ds], [d[1] for d in ds])]
    return {"obs": obs, "drift": dr, "cpu_per_strain": statistics.median(r["cpu_per_strain"] for r in ok),
            "seeds": [r["seed"] for r in ok], "failed": False}


def verdict(dev, err) -> str:
    """accuracy.md's rule: 'within' if |dev| + 2 err <= 2 %, 'beyond' if |dev| - 2 err > 2 %,
    otherwise the statistics cannot tell ('n.s.', not shown beyond)."""
    if dev is None:
        return "?"
    if abs(dev) + 2 * err <= TOL:
        return "within"
    if abs(dev) - 2 * err > TOL:
        return "beyond"
    return "n.s."


def evaluate(data: dict) -> list[dict]:
    out = []
    for sc in data["scenes"]:
        levels = {}
        for r in sc["runs"]:
            levels.setdefault((r["code"], r.get("kn", r.get("dt"))), []).append(r)
        L = {k[1]: combine(v) for k, v in levels.items() if k[0] == "lammps"}
        G = {k[1]: combine(v) for k, v in levels.items() if k[0] == "grainflow"}
        g_ok = sorted(k for k, v in G.items() if not v["failed"])      # dt ascending: finest first
        l_ok = sorted(k for k, v in L.items() if not v["failed"])      # kn ascending: stiffest last
        ref_g = G[g_ok[0]] if g_ok else None
        ref_l = L[l_ok[-1]] if l_ok else None
        ev = {"n": sc["n"], "nu": sc["nu"], "e": sc["e"], "e_run": sc["e_run"], "rows": [],
              "ref_dt": g_ok[0] if g_ok else None, "ref_kn": l_ok[-1] if l_ok else None}
        for code, table, keys in (("grainflow", G, sorted(G, reverse=True)), ("lammps", L, sorted(L))):
            for lev in keys:
                c = table[lev]
                row = {"code": code, "level": lev, "failed": c["failed"]}
                if not c["failed"]:
                    row.update(obs=c["obs"], cpu_per_strain=c["cpu_per_strain"], drift=c.get("drift", {}))
                    for refname, ref in (("vs_gf", ref_g), ("vs_lammps", ref_l)):
                        if ref is None:
                            continue
                        dv = {}
                        for q in OBS + tuple(q for q in THERMAL_OBS if q in c["obs"] and q in ref["obs"]):
                            d, e = ratio_err(c["obs"][q][0], c["obs"][q][1], ref["obs"][q][0], ref["obs"][q][1])
                            dv[q] = [d, e, verdict(d, e)]
                        row[refname] = dv
                    # converged, two readings of "within 2 % of the rigid limit" (grainflow's finest Δt):
                    # strict  = every point estimate |dev| <= 2 % (p, s, T);
                    # lenient = none shown beyond 2 % (|dev| - 2 err > 2 %), docs/bench/accuracy.md's rule.
                    # A LAMMPS k_n below the stiffest one run is also converged when it is within 2 % of the
                    # stiffest (the stiffness no longer matters), the brief's "or".
                    refs = [row.get("vs_gf")]
                    if code == "lammps" and lev != ev["ref_kn"]:
                        refs.append(row.get("vs_lammps"))
                    row["converged"] = {
                        "strict": any(r and all(abs(r[q][0]) <= TOL for q in OBS) for r in refs),
                        "lenient": any(r and all(r[q][2] != "beyond" for q in OBS) for r in refs)}
                else:
                    row["error"] = c["errors"][0][:300]
                ev["rows"].append(row)
        # speed-ups t_LAMMPS / t_grainflow for every pair of levels, and at matched accuracy
        gr = [r for r in ev["rows"] if r["code"] == "grainflow" and not r["failed"]]
        lr = [r for r in ev["rows"] if r["code"] == "lammps" and not r["failed"]]
        ev["pairs"] = [{"dt": g["level"], "kn": l["level"],
                        "speedup": l["cpu_per_strain"] / g["cpu_per_strain"]} for g in gr for l in lr]
        ev["matched"] = {}
        for crit in CRITERIA:
            gc = [g for g in gr if g["converged"][crit]]
            lc = [l for l in lr if l["converged"][crit]]
            g_m = min(gc, key=lambda r: r["cpu_per_strain"]) if gc else None
            l_m = min(lc, key=lambda r: r["cpu_per_strain"]) if lc else None
            m = {"dt": g_m["level"] if g_m else None, "kn": l_m["level"] if l_m else None,
                 "gf_cpu": g_m["cpu_per_strain"] if g_m else None, "lammps_cpu": l_m["cpu_per_strain"] if l_m else None,
                 "speedup": (l_m["cpu_per_strain"] / g_m["cpu_per_strain"]) if (g_m and l_m) else None,
                 "lammps_converged": bool(lc)}
            if not lc and lr and g_m:
                stiff = max(lr, key=lambda r: r["level"])
                m["speedup_vs_stiffest"] = stiff["cpu_per_strain"] / g_m["cpu_per_strain"]
                m["stiffest_kn"] = stiff["level"]
            ev["matched"][crit] = m
        out.append(ev)
    return out


# ----------------------------------------------------------------------------- rendering
def fnum(x, err=None):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if err is None or err == 0 or math.isnan(err):
        return f"{x:.4g}"
    # two significant digits of the error, the value to the same decimal place
    ex = math.floor(math.log10(abs(err))) - 1
    dec = max(0, -ex)
    return f"{x:.{dec}f} ± {err:.{dec}f}"


def fdev(d):
    if not d or d[0] is None:
        return "—"
    txt = f"{100 * d[0]:+.1f} ± {100 * d[1]:.1f} %"
    return f"**{txt}**" if d[2] == "beyond" else (txt if d[2] == "within" else f"({txt})")


def lev_name(code, lev):
    return f"grainflow Δt·γ̇ = {sci(lev)}" if code == "grainflow" else f"LAMMPS k_n = {sci(lev)}"


def sci(x):
    m, ex = f"{x:.0e}".split("e")
    ex = int(ex)
    sup = str(ex).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"10{sup}" if m == "1" else f"{m}·10{sup}"


def findings(ev: list[dict]) -> str:
    """The headline's reading, computed from the data (so that --from-data redraws it too)."""
    out = ["**What the data say** (computed from peers.json):", ""]
    multi_n = len({x["n"] for x in ev}) > 1

    def lab(s):
        e = f"0 ({s['e_run']:g})" if s["e"] == 0 else f"{s['e']:g}"
        return f"ν = {s['nu']:g}, e = {e}" + (f", N = {s['n']}" if multi_n else "")

    for crit, what in (("strict", "point estimates of p, s, T within 2 % of the rigid limit in both codes"),
                       ("lenient", "p, s, T not shown beyond 2 % in both codes")):
        ms = [(s, s["matched"][crit]["speedup"]) for s in ev if s["matched"][crit]["speedup"] is not None]
        nol = [s for s in ev if not s["matched"][crit]["lammps_converged"]]
        txt = f"- Speed-up at matched accuracy, {crit} ({what}): "
        if ms:
            lo = min(ms, key=lambda t: t[1])
            hi = max(ms, key=lambda t: t[1])
            reach = [s for s, v in ms if v >= 10]
            rng = (f"{lo[1]:.2f}× ({lab(lo[0])})" if len(ms) == 1 else
                   f"{lo[1]:.2f}× ({lab(lo[0])}) to {hi[1]:.2f}× ({lab(hi[0])})")
            txt += (f"{rng} in the {len(ms)} scene{'s' if len(ms) != 1 else ''} where both "
                    f"codes have a converged level; ≥ 10× in {len(reach)} of {'them' if len(ms) != 1 else 'it'}"
                    + (" (" + "; ".join(lab(s) for s in reach) + ")" if reach else "") + ".")
        else:
            txt += "no scene has a converged level in both codes."
        if nol:
            txt += " No LAMMPS k_n run is converged in " + "; ".join(
                lab(s) + (f" (grainflow against LAMMPS's stiffest, k_n = {sci(s['matched'][crit]['stiffest_kn'])}: "
                          f"{s['matched'][crit]['speedup_vs_stiffest']:.2f}×)"
                          if s["matched"][crit].get("speedup_vs_stiffest") else "")
                for s in nol) + "."
        out.append(txt)
    base = [(s, next((p["speedup"] for p in s["pairs"] if p["dt"] == 1e-3 and p["kn"] == 1e6), None)) for s in ev]
    base = [(s, v) for s, v in base if v is not None]
    if base:
        out.append(f"- grainflow at its default Δt·γ̇ = 10⁻³ against LAMMPS at k_n = 10⁶ (the levels of the issue's "
                   f"first table): {min(v for _, v in base):.2f}× to {max(v for _, v in base):.2f}×.")
    worst = {}
    for s in ev:
        stiff = next((r for r in s["rows"] if r["code"] == "lammps" and r["level"] == s["ref_kn"] and not r["failed"]), None)
        if stiff and "vs_gf" in stiff:
            for q in OBS:
                d = stiff["vs_gf"][q]
                if d[0] is not None and (q not in worst or abs(d[0]) > abs(worst[q][1][0])):
                    worst[q] = (s, d)
    split = []
    for s in ev:
        stiff = next((r for r in s["rows"] if r["code"] == "lammps" and r["level"] == s["ref_kn"] and not r["failed"]), None)
        if stiff and "vs_gf" in stiff:
            bad = [q for q in OBS if stiff["vs_gf"][q][2] == "beyond"]
            if bad:
                split.append(f"{lab(s)} ({', '.join(bad)})")
    if split:
        out.append("- Where even LAMMPS's stiffest k_n disagrees with grainflow's finest Δt beyond 2 % (" + "; ".join(split)
                   + "), a LAMMPS level counts as converged only by agreeing with the stiffer k_n, so the speed-up "
                   "there compares two codes that give different answers; more stiffness (or more seeds) would tell "
                   "which is off.")
    thermal = []
    for s in ev:
        stiff = next((r for r in s["rows"] if r["code"] == "lammps" and r["level"] == s["ref_kn"] and not r["failed"]), None)
        if stiff and "T_thermal" in stiff.get("vs_gf", {}):
            fine = next(r for r in s["rows"] if r["code"] == "grainflow" and r["level"] == s["ref_dt"])
            thermal.append(f"{lab(s)}: T_thermal {fdev(stiff['vs_gf']['T_thermal'])}, mean flow "
                           f"{fnum(*stiff['obs']['mf'])} (LAMMPS) against {fnum(*fine['obs']['mf'])} (grainflow)")
    if thermal:
        out.append("- T about the layers' mean flow, LAMMPS's stiffest against grainflow's finest (not in the "
                   "criterion; per scene below): " + "; ".join(thermal) + ".")
    if worst:
        out.append("- The two codes at their most accurate levels (LAMMPS's stiffest against grainflow's finest), largest "
                   "disagreement of each observable: " + "; ".join(f"{q}: {fdev(d)} ({lab(s)})" for q, (s, d) in worst.items())
                   + " (bold = beyond 2 % by the statistics, parentheses = cannot tell).")
    return "\n".join(out)


def render(data: dict) -> str:
    h = data["header"]
    st = h["settings"]
    ev = evaluate(data)
    L = []
    w = L.append
    w("# grainflow against LAMMPS: speed per unit strain at matched accuracy (issue 13, goal 1)")
    w("")
    w(f"Generated by `{h['command'].strip()}` on {h['machine']['model']}, {h['machine']['cores']} cores, "
      f"{h['machine']['memory']}, {h['date']}; wall time {h['wall_s'] / 60:.0f} min. "
      f"Load average (1, 5, 15 min) {', '.join(map(str, h['load_start']))} at the start, "
      f"{', '.join(map(str, h['load_end']))} at the end (other work may share the machine: the load averages say how much; "
      f"every timed process here was pinned to core {st['cpu']} with `taskset -c {st['cpu']}`, one at a time). "
      f"grainflow: git {h['grainflow_git']['commit'][:12]}{' (working tree dirty)' if h['grainflow_git']['dirty'] else ''}, "
      f"release binary `{h['grainflow_binary']['path']}` ({h['grainflow_binary']['version']}, built "
      f"{h['grainflow_binary']['mtime']}, sha256 {h['grainflow_binary']['sha256'][:12]}). "
      f"LAMMPS {h['lammps_version']}, one MPI rank. Raw data: [peers.json](peers.json); "
      f"redraw this page from it with `python3 docs/bench/peers/peers.py --from-data`.")
    w("")
    if not h.get("complete", True):
        w("**Incomplete: this invocation was stopped before its end; the page shows the runs it finished.**")
        w("")
    if st.get("quick"):
        w("**This is a `--quick` run (tiny strains): it checks the path, its numbers mean nothing.**")
        w("")
    w("## The scene and the method")
    w("")
    w(f"N = {', '.join(map(str, st['n']))} disks, 50:50 bidisperse with diameter ratio 1.4, frictionless, restitution e, "
      "simple shear γ̇ = 1 at constant volume with Lees–Edwards boundaries, packing fraction ν. "
      "**grainflow**: Contact Dynamics (rigid disks), `workflow/template.toml` (tolerance 10⁻⁴) with "
      "`--set` for ν, e, Δt, N, strain and seed"
      + ("".join(f", **`--set {kv}`**" for kv in st.get("gf_set", [])) if st.get("gf_set") else "")
      + ", **recording every step to MCAP** (the product's path), then "
      "`grainflow analyze --observables stress,temperature` on the recording (not timed). "
      + ("**LAMMPS**: soft DEM, `pair granular` **Hertz's law** (`hertz`, `damping tsuji`, frictionless, "
         "`--law hertz`): F_n = k_h R_eff^½ δ^{3/2} plus Tsuji's dashpot, whose coefficient is solved per e on "
         "LAMMPS's own binary collision (`tsuji_coefficient` in peers.py) so that every pair has restitution e "
         "(small–large pairs within 1 %, the time step's resolution); k_h matched to k_n by the largest overlap of "
         "a small–small impact at speed 1 (d_small per unit time), Δt = t_c/50 of that impact; "
         if st.get("law") == "hertz" else
         "**LAMMPS**: soft DEM, `pair granular` linear spring-dashpot (`hooke`, `damping mass_velocity`, "
      + ("frictionless), **with `limit_damping`** (the normal force clamped at zero, so the dashpot never pulls), "
         "damping ratio ζ solved per e for that clamped contact (`zeta_limited` in peers.py) and the same for every "
         "pair type, so that every pair has restitution e, "
         if st.get("limit_damping") else
         "frictionless), damping ratio ζ = −ln e / √(π² + ln² e) per pair type so that every pair has restitution e, ")
         + "Δt = t_c/50 of a small–small contact, ") +
      "`fix deform xy erate 1 remap v flip yes` (Lees–Edwards), "
      "stresses from `compute pressure` with `temp/deform` (kinetic part relative to the affine profile), "
      "inputs in [peers/](peers/) (adapted from `../shared/peers/lammps/`). Its start state is a random dilute "
      "packing compressed to ν at k_n = 10⁴ with viscous drag and relaxed (`in.prep.lmp`, not timed: grainflow's "
      "own packing is inside its timed process, which favours LAMMPS slightly); both codes then start from the affine "
      "shear profile.")
    w("")
    w(f"Each run shears {st['warmup']:g} strain of warm-up (discarded) and {st['strain']:g} strain of production. "
      f"**Statistical errors**: batch means over {st['batches']} equal strain blocks of the production, the same "
      "estimator for both codes (grainflow: every step; LAMMPS: samples every 10 steps averaged in ≈ 0.02-strain blocks). "
      f"Seeds: {', '.join(map(str, st['seeds']))} (independent initial packings of each code; with several, values are "
      "seed means, their errors the larger of the seeds' spread and their own errors, over √seeds, `grainflow "
      "combine`'s rule for replicas). Deviations a/b − 1 ± first-order error, in %: plain when *within* 2 % (|dev| + 2·err ≤ 2 %), "
      "**bold** when *beyond* (|dev| − 2·err > 2 %), in parentheses when the statistics cannot tell "
      "(docs/bench/accuracy.md's rule). Batch-means errors from one run tend to be optimistic (see Caveats).")
    w("")
    w(f"**Cost**: {st['timing']}, of one process pinned to one core (grainflow's recorder and compression threads "
      "share that core). Runs of the two codes alternate in one invocation (grainflow, LAMMPS, grainflow, LAMMPS, … "
      "per scene) so that machine drift cancels in the ratios. **Speed-up** = LAMMPS's CPU s per strain / "
      "grainflow's (the goal is ≥ 10).")
    w("")
    w("**Units** (grainflow's, docs/units.md): length σ = mean diameter = 1.2 d_small, mass m = ρσ², time 1/γ̇. "
      "LAMMPS runs in d_small = 1, ρ = 1, so the same physical 2D stress is 1.44× larger in its units: "
      "p = p_LAMMPS / 1.44; s = Σ_xy (grainflow's sign, negative) = −s_LAMMPS / 1.44 (LAMMPS reports s = −P_xy > 0); "
      "p = p^s + p^k and s = s^s + s^k in grainflow (contact + kinetic, the analogue of LAMMPS's virial + kinetic). "
      "T = δv² = ⟨|v − u(y)|²⟩ per grain, both components, no mass (grainflow's temperature), "
      "measured in LAMMPS as the number mean of |v − u|² from per-species `temp/deform` "
      "(Σ_g T_g (2N_g − 2)/m_g / N), T = δv²_LAMMPS / 1.44. (LAMMPS's own mass-weighted T per degree of freedom, "
      "÷ 1.44², is compared with 2 KE/(2N − 2) in peers.json, `T_dof`.)")
    if any(s["e"] == 0.0 for s in data["scenes"]):
        w("")
        w(f"**e = 0**: LAMMPS's damping needs ln e (ζ → 1 at e → 0, t_c → ∞), so these scenes are run at "
          f"**e = {st['e0']:g} in both codes** (matched physics); they are labelled e = 0 ({st['e0']:g}).")
    w("")
    w("**Reference (the rigid limit)**: grainflow at its smallest Δt·γ̇ of the scene (rigid disks; docs/bench/accuracy.md "
      "for how far that Δt itself is from Δt → 0). A level of either code is *converged* when its p, s and T are within "
      "2 % of that reference, or, for a LAMMPS k_n below the stiffest run, within 2 % of the stiffest k_n "
      "(the stiffness no longer matters); \"within\" read two ways: **strict**, every point estimate |dev| ≤ 2 % (the headline); **lenient**, "
      "none shown beyond 2 % (|dev| − 2·err > 2 %), accuracy.md's *not shown beyond*, which accepts deviations "
      "up to 2 % plus twice their error. The finest grainflow level is converged by definition. Neither reading is "
      "the answer alone: with one seed the reference itself is uncertain by its error bar (see Caveats).")
    w("")

    # ---- headline
    w("## Headline")
    w("")
    w("Speed-up = LAMMPS's CPU s per unit strain / grainflow's, each code at its cheapest *converged* level "
      "(strict and lenient: see *Reference* above).")
    w("")
    w("| N | ν | e | strict: grainflow Δt·γ̇ | LAMMPS k_n | speed-up | lenient: grainflow Δt·γ̇ | LAMMPS k_n | speed-up | grainflow 10⁻³ vs LAMMPS 10⁶ | LAMMPS stiffest vs grainflow finest: p | s | T |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in ev:
        rows = {(r["code"], r["level"]): r for r in s["rows"]}
        stiff = rows.get(("lammps", s["ref_kn"])) if s["ref_kn"] else None
        base = next((p["speedup"] for p in s["pairs"] if p["dt"] == 1e-3 and p["kn"] == 1e6), None)
        e_lab = f"0 ({s['e_run']:g})" if s["e"] == 0 else f"{s['e']:g}"
        cells = []
        for crit in CRITERIA:
            m = s["matched"][crit]
            if m["speedup"] is not None:
                sp = f"**{m['speedup']:.2f}**"
            elif m.get("speedup_vs_stiffest") is not None:
                sp = f"none converged; {m['speedup_vs_stiffest']:.2f} against {sci(m['stiffest_kn'])}"
            else:
                sp = "—"
            g = f"{sci(m['dt'])} ({m['gf_cpu']:.3g} s)" if m["dt"] else "none"
            lk = f"{sci(m['kn'])} ({m['lammps_cpu']:.3g} s)" if m["kn"] else "none"
            cells += [g, lk, sp]
        devs = [fdev(stiff["vs_gf"][q]) if stiff and "vs_gf" in stiff else "—" for q in OBS]
        w(f"| {s['n']} | {s['nu']:g} | {e_lab} | " + " | ".join(cells) + f" | {f'{base:.2f}' if base else '—'} | "
          + " | ".join(devs) + " |")
    w("")
    w("Levels are given with their CPU seconds per unit strain in parentheses.")
    w("The last three columns are the two codes' disagreement at their most accurate levels.")
    w("")
    w(findings(ev))
    w("")

    # ---- per scene
    w("## Per scene: observables, deviations, cost")
    w("")
    w("Values in grainflow's units (p, s in m/t², T in σ²/t²). *vs rigid* = against grainflow at the smallest Δt; "
      "*vs stiffest* = against LAMMPS at the largest k_n.")
    for s in ev:
        e_lab = f"0 (run at {s['e_run']:g})" if s["e"] == 0 else f"{s['e']:g}"
        w("")
        w(f"### N = {s['n']}, ν = {s['nu']:g}, e = {e_lab}")
        w("")
        w("| code, level | p | s | T = δv² | p vs rigid | s vs rigid | T vs rigid | p vs stiffest | s vs stiffest | T vs stiffest | converged strict / lenient | CPU s / strain |")
        w("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in s["rows"]:
            name = lev_name(r["code"], r["level"])
            if r["failed"]:
                w(f"| {name} | failed: {r['error'][:120]} | | | | | | | | | | |")
                continue
            o = r["obs"]
            vg = r.get("vs_gf", {})
            vl = r.get("vs_lammps", {}) if r["code"] == "lammps" else {}
            isref_g = r["code"] == "grainflow" and r["level"] == s["ref_dt"]
            isref_l = r["code"] == "lammps" and r["level"] == s["ref_kn"]
            cg = ["ref"] * 3 if isref_g else [fdev(vg.get(q)) for q in OBS]
            cl = ["ref"] * 3 if isref_l else ([fdev(vl.get(q)) for q in OBS] if r["code"] == "lammps" else [""] * 3)
            w(f"| {name} | {fnum(*o['p'])} | {fnum(*o['s'])} | {fnum(*o['T'])} | {' | '.join(cg)} | {' | '.join(cl)} | "
              f"{'yes' if r['converged']['strict'] else 'no'} / {'yes' if r['converged']['lenient'] else 'no'} | "
              f"{r['cpu_per_strain']:.3g} |")
        w("")
        th = [r for r in s["rows"] if not r["failed"] and all(q in r["obs"] for q in THERMAL_OBS)]
        if th:
            w("The temperature about the layers' mean flow (not in the criterion): *mean flow* = (1/N) Σ_b n_b ū_b², the "
              f"energy of the mean δv_x of {layers_for(s['n'], s['nu'])} horizontal layers (≈ 4 σ each; a box-sized "
              "secondary flow), and T_thermal = T − mean flow (grainflow's `dvx2_mean_flow`, `dv2_thermal`; LAMMPS: "
              "`fix ave/chunk`, one sample per block):")
            w("")
            w("| code, level | mean flow | T_thermal | T_thermal vs rigid | T_thermal vs stiffest |")
            w("|---|---|---|---|---|")
            for r in th:
                isref_g = r["code"] == "grainflow" and r["level"] == s["ref_dt"]
                isref_l = r["code"] == "lammps" and r["level"] == s["ref_kn"]
                cg = "ref" if isref_g else fdev(r.get("vs_gf", {}).get("T_thermal"))
                cl = "ref" if isref_l else (fdev(r.get("vs_lammps", {}).get("T_thermal")) if r["code"] == "lammps" else "")
                w(f"| {lev_name(r['code'], r['level'])} | {fnum(*r['obs']['mf'])} | {fnum(*r['obs']['T_thermal'])} | "
                  f"{cg} | {cl} |")
            w("")
        dl = [(r, q, r["drift"][q]) for r in s["rows"] if not r["failed"] for q in DRIFT_OBS if q in r.get("drift", {})]
        if dl:
            moving = [f"{lev_name(r['code'], r['level'])} {q}" for r, q, d in dl if verdict(d[0], d[1]) == "beyond"]
            per = {}
            for r, q, d in dl:
                per.setdefault(lev_name(r["code"], r["level"]), []).append(
                    f"{q} {fdev([d[0], d[1], verdict(d[0], d[1])])}")
            w("Stationarity, the production's second half against its first (seed mean; beyond 2 % in bold): " + "; ".join(
                f"{name}: {', '.join(v)}" for name, v in per.items())
              + (". **Not stationary: " + ", ".join(moving) + "** — the flow was still relaxing from its start state, "
                 "so these means depend on the warm-up and the run length, not only on the code." if moving else "."))
            w("")
        gr = sorted({p["dt"] for p in s["pairs"]}, reverse=True)
        kr = sorted({p["kn"] for p in s["pairs"]})
        if gr and kr:
            w("Speed-up (LAMMPS CPU s per strain / grainflow's) for every pair of levels:")
            w("")
            w("| | " + " | ".join(f"LAMMPS k_n = {sci(k)}" for k in kr) + " |")
            w("|---|" + "---|" * len(kr))
            for dt in gr:
                cells = [next(f"{p['speedup']:.2f}" for p in s["pairs"] if p["dt"] == dt and p["kn"] == k) for k in kr]
                w(f"| grainflow Δt·γ̇ = {sci(dt)} | " + " | ".join(cells) + " |")

    # ---- runs
    w("")
    w("## Every run, in the order run")
    w("")
    w("| # | N | ν | e run | code | level | seed | strain (warm-up + production) | steps | CPU s | wall s | CPU s / strain | load before → after (1 min) | notes |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    allruns = sorted(((sc, r) for sc in data["scenes"] for r in sc["runs"]), key=lambda t: t[1]["order"])
    for sc, r in allruns:
        lev = r.get("kn", r.get("dt"))
        if "error" in r:
            w(f"| {r['order']} | {sc['n']} | {sc['nu']:g} | {sc['e_run']:g} | {r['code']} | {lev:g} | {r['seed']} | "
              f"failed | | | | | | {r['error'][:150]} |")
            continue
        if r["code"] == "lammps":
            note = f"Δt = {r['dt']:.3g}; production loop {sum(r['loop_wall_s'][1:2]) or 0:.1f} s wall"
        else:
            note = (f"recording {r['recording_bytes'] / 1e6:.0f} MB; analysis {r['analyze']['cpu_s']:.1f} CPU s "
                    "(not in the cost)")
        w(f"| {r['order']} | {sc['n']} | {sc['nu']:g} | {sc['e_run']:g} | {r['code']} | {sci(lev)} | {r['seed']} | "
          f"{r['strain_total']:.3g} | {r['steps']} | {r['cpu_s']:.1f} | {r['wall_s']:.1f} | {r['cpu_per_strain']:.3g} | "
          f"{r['load_before'][0]} → {r['load_after'][0]} | {note} |")
    w("")
    w("LAMMPS prepares each start state once per (N, ν, seed) and reuses it for every e and k_n, untimed in the "
      "comparison (`in.prep.lmp`): " + "; ".join(
        f"N = {sc['n']}, ν = {sc['nu']:g}, seed {p['seed']}: {p['cpu_s']:.1f} CPU s"
        for sc in data["scenes"] for p in sc["prep"] if not p.get("cached")) + ".")
    w("")
    # ---- caveats
    w("## Caveats")
    w("")
    spread = []
    for sc in ev:
        r3 = next((r for r in sc["rows"] if r["code"] == "grainflow" and r["level"] == 3e-4 and not r["failed"]), None)
        if r3 and sc["ref_dt"] == 1e-4 and "vs_gf" in r3 and sc["nu"] <= 0.8:
            for q in OBS:
                spread.append((abs(r3["vs_gf"][q][0]), q, sc))
    nseeds = len(st["seeds"])
    txt = (f"- **Statistics.** {'One seed' if nseeds == 1 else f'{nseeds} seeds'} per level, {st['strain']:g} strain of "
           "production. Batch-means errors of one run understate the spread between runs (docs/performance.md compares "
           "them with seed spreads), and in dense flow the runs of one code at two levels are two independent "
           "chaotic trajectories.")
    if spread:
        m = max(spread, key=lambda t: t[0])
        txt += (f" grainflow at 3·10⁻⁴ against 10⁻⁴, which docs/bench/accuracy.md finds equal within its errors for "
                f"p, s, T at ν ≤ 0.8, differs here by up to {100 * m[0]:.1f} % ({m[1]} at ν = {m[2]['nu']:g}, e = "
                f"{('0 (' + format(m[2]['e_run'], 'g') + ')') if m[2]['e'] == 0 else format(m[2]['e'], 'g')}): that is the noise floor of the *strict* reading, which therefore can move a "
                "level in or out of *converged* by chance, for either code.")
    w(txt)
    w("- **Cost measure.** Whole-process CPU time over the whole sheared strain includes start-up and the warm-up "
      "transient for both codes; LAMMPS's start state (compression to ν) is prepared outside the timed runs, "
      "grainflow's packing is inside them. grainflow's time includes writing every step to MCAP (zstd, writer thread "
      "on the same core); LAMMPS writes only a block-average file. The analysis of grainflow's recording, which "
      "produces its p, s, T here, is not counted (its CPU time is in the run table), as LAMMPS's on-the-fly "
      "computes are counted inside its run.")
    w("- **LAMMPS settings not tuned.** Δt = t_c/50 (a common choice; a larger fraction of t_c would be cheaper and "
      "less accurate, not scanned here), neighbour skin 0.2 d_small checked every step, `pair granular` (the shared "
      "set-up, `../shared/peers/lammps/README.md`, measured the older `gran/hooke` faster in throughput, but it has one "
      "damping for all pair types, so e is exact only for small–large pairs), one MPI rank"
      + (", `limit_damping` on (`--limit-damping`). " if st.get("limit_damping") else
         ", and no `limit_damping`: the dashpot pulls at separation, most at strong damping (the e = 0 scenes run at "
         "e = 0.01). Clamping it (`--limit-damping`, ζ re-solved for the same e) moved LAMMPS's T by +0.4 % at "
         "ν = 0.7, e = 0.5, N = 4000, three seeds (docs/bench/peers_n4000_nu070_e050_limited). ") +
      "The pip build is the 2025 "
      "release; the shared set-up found the 2021 Debian build faster per step, so another build can shift the ratios.")
    w("- **Machine.** The cores may be shared with other work (load averages in the run table); processes were "
      "pinned to one core and alternated, so the ratios are better than the absolute seconds. "
      "Two reports whose grainflow runs differed only in the relaxation rule (which moved no observable "
      "measurably in 8- and 160-seed checks) differed by ≈ 1.5 × their errors rms (docs/performance.md, goal 1): "
      "one seed's batch-means errors are too small; use several seeds (`--seeds`) before reading 2 %.")
    w("")
    # ---- what is missing
    w("## What this run does not cover")
    w("")
    done = {(sc["n"], sc["nu"], sc["e"]) for sc in data["scenes"]}
    want = [(n, nu, e) for n in (1000, 16000) for nu in ALL_NU for e in ALL_E]
    missing = [t for t in want if t not in done]
    if missing:
        parts = []
        for n in (1000, 16000):
            ms = [(nu, e) for nn, nu, e in missing if nn == n]
            if len(ms) == len(ALL_NU) * len(ALL_E):
                parts.append(f"N = {n}: all nine scenes")
            elif ms:
                parts.append(f"N = {n}: " + ", ".join(f"(ν = {nu:g}, e = {e:g})" for nu, e in ms))
        w("Not run in this invocation (issue 13 asks for ν ∈ {0.7, 0.8, 0.82} × e ∈ {0, 0.5, 0.9} at N = 1000 and "
          "16 000): " + "; ".join(parts) + ". The whole grid runs with")
        w("")
        w("```sh")
        w(f"python3 docs/bench/peers/peers.py --scenes all --n 1000,16000 --strain {st['strain']:g} --warmup {st['warmup']:g}")
        w("```")
        w("")
        per_scene = [sum(r.get("wall_s", 0) + r.get("analyze", {}).get("wall_s", 0) for r in sc["runs"])
                     for sc in data["scenes"] if sc["n"] == 1000 and not st.get("quick")]
        if per_scene:
            m1000 = sum(per_scene) / len(per_scene)
            est = m1000 * 9 * (1 + 16 ** 1.14) / 3600
            w(f"At this run's mean of {m1000 / 60:.0f} min per N = 1000 scene (both codes, all levels) and a cost "
              "per strain ∝ N (LAMMPS) to N^1.14 (grainflow, docs/performance.md) at N = 16 000, that is of the order "
              f"of {est:.0f} hours on one core.")
        w("")
    else:
        w("The whole grid of issue 13 is in this run.")
        w("")
    fails = [(sc, r) for sc in data["scenes"] for r in sc["runs"] if "error" in r]
    if fails:
        w("Failed runs (their error text is in peers.json): " + "; ".join(
            f"#{r['order']} N = {sc['n']} ν = {sc['nu']:g} e = {sc['e_run']:g} {r['code']} {r['level']}" for sc, r in fails) + ".")
        w("")
    return "\n".join(L) + "\n"


# ----------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=DEFAULT_SCENES,
                    help=f"comma-separated nu:e pairs, or 'all' (the issue's 3 x 3 grid); default {DEFAULT_SCENES}")
    ap.add_argument("--n", type=lambda s: [int(x) for x in s.split(",")], default=[1000], help="grain counts, e.g. 1000,16000")
    ap.add_argument("--strain", type=float, default=15.0, help="production strain per run (after the warm-up)")
    ap.add_argument("--warmup", type=float, default=3.0, help="warm-up strain per run (discarded)")
    ap.add_argument("--batches", type=int, default=10, help="batches of the batch-means errors")
    ap.add_argument("--kn", type=floats, default=[1e6, 1e7], help="LAMMPS stiffnesses")
    ap.add_argument("--dt", type=floats, default=None,
                    help="grainflow time steps dt*gamma_dot for every scene (default: 1e-3,3e-4,1e-4, plus 3e-5 at "
                         "nu = 0.82 with e = 0.5, 0.9)")
    ap.add_argument("--e0", type=float, default=0.01, help="restitution both codes run for the e = 0 scenes")
    ap.add_argument("--limit-damping", action="store_true",
                    help="LAMMPS contacts with `limit_damping` (the normal force clamped at zero: no pull at "
                         "separation), ζ re-solved so that a binary collision still has restitution e; needs e > 0.136")
    ap.add_argument("--law", choices=("linear", "hertz"), default="linear",
                    help="LAMMPS's contact law: linear spring-dashpot (default) or Hertz's law with `damping tsuji` "
                         "(in.contact.lmp; stiffness matched to --kn by the largest overlap at impact speed 1, "
                         "restitution e for every pair type, e > 0.110)")
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[1], help="seeds (initial packings)")
    ap.add_argument("--gf-set", action="append", default=[], metavar="KEY=VALUE",
                    help="an extra `--set KEY=VALUE` for every grainflow run (repeatable), e.g. "
                         "solver.activation=predictive; the report names them")
    ap.add_argument("--cpu", type=int, default=1, help="core every timed process is pinned to (taskset); -1 = none")
    ap.add_argument("--gf", default=str(GF),
                    help="grainflow release binary (default: the project's, built with "
                         "`cargo build --release -p grainflow`)")
    ap.add_argument("--work", default="/tmp/peers/work", help="scratch directory for run outputs")
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench"), help="directory of peers.md and peers.json")
    ap.add_argument("--keep", action="store_true", help="keep grainflow's recordings (default: deleted once analysed)")
    ap.add_argument("--quick", action="store_true",
                    help="check the whole path in about a minute: tiny strains, written to a temporary directory")
    ap.add_argument("--from-data", nargs="?", const="", default=None, metavar="JSON",
                    help="redraw peers.md (in --out) from peers.json (default: the one in --out) only")
    ap.add_argument("--no-install", action="store_true", help="do not install LAMMPS (fail if missing)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.from_data is not None:
        src = Path(args.from_data) if args.from_data else out / "peers.json"
        data = json.loads(src.read_text())
        out.mkdir(parents=True, exist_ok=True)
        (out / "peers.md").write_text(render(data))
        print(f"peers: redrew {out / 'peers.md'} from {src}")
        return
    if not (Path(args.gf).is_file() and os.access(args.gf, os.X_OK)):
        sys.exit(f"peers: --gf {args.gf}: no grainflow binary there; build it with "
                 "`cargo build --release -p grainflow` or name one with --gf")
    if args.law == "hertz" and args.limit_damping:
        sys.exit("peers: --law hertz and --limit-damping: the clamp is a setting of the linear law only "
                 "(in.contact.lmp); choose one")
    ensure_env(args.no_install)
    if args.quick:
        tmp = Path(tempfile.mkdtemp(prefix="peers-quick-"))
        out = tmp
        args.work = str(tmp / "work")
        args.strain, args.warmup, args.batches = 0.3, 0.1, 4
        if args.scenes == DEFAULT_SCENES:
            args.scenes = "0.7:0.9,0.8:0"
    data = run(args)
    out.mkdir(parents=True, exist_ok=True)
    tmpj = out / ".peers.json.partial"
    tmpj.write_text(json.dumps(data, indent=1) + "\n")
    tmpj.replace(out / "peers.json")
    md = render(data)
    tmpm = out / ".peers.md.partial"
    tmpm.write_text(md)
    tmpm.replace(out / "peers.md")
    print(f"peers: wrote {out / 'peers.json'} and {out / 'peers.md'} in {data['header']['wall_s']:.0f} s")


if __name__ == "__main__":
    main()
