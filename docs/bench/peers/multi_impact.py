#!/usr/bin/env python3
"""An impact on two touching grains: LAMMPS's soft contacts against the two rigid limits
(issue 13, goal 1: why LAMMPS at e = 0.01 reads T 2-4 % above grainflow at every stiffness run).

Three equal disks (d = 1, m = pi/4, LAMMPS units), no shear, no gravity. Grain 1 moves at v = 1
along x onto grain 2 (initial gap 10^-3); grain 3 sits behind grain 2 at an angle theta from the
x axis, at gap g23. After the impact the script waits until no pair overlaps or approaches (from
then on the disks never meet again) and reports the kinetic energy kept, R = K_after / K_before,
and the final velocities.

Three answers to the same impact:

* **LAMMPS** (soft): peers.py's contact law (in.contact.lmp: linear spring-dashpot with the
  damping of restitution e, dt = t_c/50) at k_n = 1e5 ... 1e8. A linear contact law has no scale
  but t_c ~ k_n^-1/2, so the outcome depends on k_n and g23 only through g23 / (v t_c): at
  g23 = 0 (an enduring contact, as in a dense flow's clusters) it is the same at every k_n, and
  stiffening LAMMPS does not move it.
* **Moreau** (rigid, simultaneous): the impulses of Contact Dynamics with Newton's law per
  contact, u+ = -e u- where a contact is pushed, u+ >= 0 where it is not, solved here exactly
  as a two-contact linear complementarity problem (for a chain: the chain struck as one body).
  grainflow solves this impact that way when
  g23 is within its activation distance (checked by the grainflow-sim test
  `an_impact_on_a_touching_pair_obeys_moreaus_simultaneous_law`).
* **Sequential** (rigid, event-driven): binary collisions with restitution e, one at a time, in
  time order; the limit of both codes when g23 > 0 (LAMMPS as t_c -> 0, grainflow as dt -> 0).

A second set strikes the end of a straight chain of m - 1 touching grains (m = 3 ... 10), and a
scale check repeats the touching impact with the approach gap a fixed fraction of t_c. A third
repeats the touching impacts with LAMMPS's Hertz law (`damping tsuji`, e = 0.2, 0.5, 0.9): a
power law has no scale either, so its outcome is k_n-independent too, and the question is
whether it is the linear law's.

  python3 docs/bench/peers/multi_impact.py                 # the committed report (about 2 min)
  python3 docs/bench/peers/multi_impact.py --from-data     # redraw the page and figure from the JSON

Writes docs/bench/multi_impact/multi_impact.{json,md,png}. LAMMPS is installed on demand into the project
venv as for peers.py.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import peers  # noqa: E402  (the venv, machine, git and LAMMPS contact law)

OUT = peers.ROOT / "docs" / "bench" / "multi_impact"
V0 = 1.0                    # grain 1's speed, d_small / time
G12 = 1e-3                  # grain 1's initial gap to grain 2, d_small
MASS = math.pi / 4.0        # a small disk, rho = 1 per unit area
KN = (1e5, 1e6, 1e7, 1e8)
G23 = (0.0, 1e-4, 1e-3, 1e-2)
E = (0.01, 0.2, 0.5, 0.9)
THETA = (0.0, 60.0)
CHAIN = (3, 4, 6, 10)        # grains in the collinear chain, the striker included
CHAIN_KN = (1e6, 1e8)
HERTZ_E = (0.2, 0.5, 0.9)    # LAMMPS's Hertz contact with damping tsuji cannot reach e < 0.110
MAX_COLLISIONS = 100000      # the event-driven reference stops there (inelastic collapse)


def positions(theta_deg: float, g23: float, g12: float = G12) -> list[tuple[float, float]]:
    th = math.radians(theta_deg)
    x2 = 1.0 + g12
    return [(0.0, 0.0), (x2, 0.0), (x2 + (1.0 + g23) * math.cos(th), (1.0 + g23) * math.sin(th))]


def kept(v: list[tuple[float, float]]) -> float:
    return sum(a * a + b * b for a, b in v) / (V0 * V0)


def settled(r, v) -> bool:
    """No pair overlaps or approaches: |r_ij(t)|^2 is then non-decreasing forever."""
    for i in range(len(r)):
        for j in range(i + 1, len(r)):
            dx, dy = r[j][0] - r[i][0], r[j][1] - r[i][1]
            du, dw = v[j][0] - v[i][0], v[j][1] - v[i][1]
            if dx * dx + dy * dy < 1.0 or dx * du + dy * dw < 0.0:
                return False
    return True


# ----------------------------------------------------------------------------- rigid limits
def moreau(theta_deg: float, e: float) -> list[tuple[float, float]]:
    """Contact Dynamics' simultaneous impact on grains 2-3 in contact (g23 = 0): impulses P >= 0
    on contacts a = (1,2), b = (2,3) with u+ = u- + W P, u+_c >= -e u-_c, complementary to P_c."""
    th = math.radians(theta_deg)
    n = [(1.0, 0.0), (math.cos(th), math.sin(th))]
    v = [[V0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    pairs = [(0, 1), (1, 2)]

    def un(vel, c):
        i, j = pairs[c]
        return (vel[j][0] - vel[i][0]) * n[c][0] + (vel[j][1] - vel[i][1]) * n[c][1]

    u_minus = [un(v, 0), un(v, 1)]
    dot = n[0][0] * n[1][0] + n[0][1] * n[1][1]
    w = [[2.0 / MASS, -dot / MASS], [-dot / MASS, 2.0 / MASS]]
    target = [-e * u for u in u_minus]            # u+ wanted on an active contact
    best = None
    for active in ((True, True), (True, False), (False, True), (False, False)):
        idx = [c for c in range(2) if active[c]]
        p = [0.0, 0.0]
        if len(idx) == 2:
            det = w[0][0] * w[1][1] - w[0][1] * w[1][0]
            r0, r1 = target[0] - u_minus[0], target[1] - u_minus[1]
            p = [(w[1][1] * r0 - w[0][1] * r1) / det, (w[0][0] * r1 - w[1][0] * r0) / det]
        elif len(idx) == 1:
            c = idx[0]
            p[c] = (target[c] - u_minus[c]) / w[c][c]
        u_plus = [u_minus[c] + w[c][0] * p[0] + w[c][1] * p[1] for c in range(2)]
        ok = all(p[c] >= -1e-14 for c in range(2)) and all(u_plus[c] >= target[c] - 1e-14 for c in range(2))
        if ok:
            best = p
            break
    assert best is not None, "the two-contact LCP has a solution for every e in [0, 1]"
    out = [list(x) for x in v]
    for c, (i, j) in enumerate(pairs):
        out[i][0] -= best[c] * n[c][0] / MASS
        out[i][1] -= best[c] * n[c][1] / MASS
        out[j][0] += best[c] * n[c][0] / MASS
        out[j][1] += best[c] * n[c][1] / MASS
    return [tuple(x) for x in out]


def chain_positions(m: int) -> list[tuple[float, float]]:
    """Grain 1, then a collinear chain of m - 1 touching grains (spacing exactly d)."""
    return [(0.0, 0.0)] + [(1.0 + G12 + k, 0.0) for k in range(m - 1)]


def moreau_chain(m: int, e: float) -> list[tuple[float, float]]:
    """Contact Dynamics on a collinear chain: every contact of the chain is pushed with u+ = 0,
    so the m - 1 grains move as one body of mass (m - 1) m_grain, struck with restitution e."""
    w = V0 * (1.0 + e) / m
    return [(V0 - (m - 1) * w, 0.0)] + [(w, 0.0)] * (m - 1)


def sequential(theta_deg: float, e: float, g23: float, max_collisions: int = MAX_COLLISIONS, pos=None):
    """Event-driven rigid disks: the next contact in time, a binary collision with restitution e,
    repeated until no pair approaches. Returns (velocities, collisions); more than max_collisions
    (inelastic collapse, possible for e below 7 - 4 sqrt 3 = 0.072 in a collinear triple) is
    reported as the state then, with the count."""
    r = [list(p) for p in (pos if pos is not None else positions(theta_deg, g23))]
    v = [[V0, 0.0]] + [[0.0, 0.0] for _ in r[1:]]
    count = 0
    while count < max_collisions:
        t_next, pair = math.inf, None
        for i in range(len(r)):
            for j in range(i + 1, len(r)):
                dx, dy = r[j][0] - r[i][0], r[j][1] - r[i][1]
                du, dw = v[j][0] - v[i][0], v[j][1] - v[i][1]
                b = dx * du + dy * dw
                if b >= 0.0:
                    continue
                a = du * du + dw * dw
                c = dx * dx + dy * dy - 1.0
                disc = b * b - a * c
                if disc < 0.0:
                    continue
                t = max(0.0, (-b - math.sqrt(disc)) / a)
                if t < t_next:
                    t_next, pair = t, (i, j)
        if pair is None:
            break
        for k in range(len(r)):
            r[k][0] += v[k][0] * t_next
            r[k][1] += v[k][1] * t_next
        i, j = pair
        dx, dy = r[j][0] - r[i][0], r[j][1] - r[i][1]
        d = math.hypot(dx, dy)
        nx, ny = dx / d, dy / d
        u = (v[j][0] - v[i][0]) * nx + (v[j][1] - v[i][1]) * ny
        k = 0.5 * (1.0 + e) * u                   # equal masses
        v[i][0] += k * nx
        v[i][1] += k * ny
        v[j][0] -= k * nx
        v[j][1] -= k * ny
        count += 1
    return [tuple(x) for x in v], count


# ----------------------------------------------------------------------------- LAMMPS
def contact_time(kn: float, e: float) -> float:
    """in.contact.lmp's t_c of a small-small contact."""
    zeta = -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)
    return math.pi / (math.sqrt(kn / (MASS / 2.0)) * math.sqrt(1.0 - zeta * zeta))


def lammps_impact(theta_deg: float, e: float, kn: float, g23: float, work: Path, pos=None,
                  law: dict | None = None) -> dict:
    """One impact in LAMMPS (the venv's `lmp`): run for the approach plus `wait` contact times,
    print the state, and run again 4 x longer until the disks have settled. `law`: extra index
    variables of in.contact.lmp (Hertz's law: `peers.hertz_vars(e)`)."""
    wait = 200.0
    while True:
        pos = pos if pos is not None else positions(theta_deg, g23)
        cmds = ["dimension 2", "units lj", "atom_style sphere", "atom_modify map array", "boundary m m p",
                f"region box block -10 {len(pos) + 10} -10 10 -0.5 0.5", "create_box 2 box"]
        cmds += [f"create_atoms 1 single {x!r} {y!r} 0.0" for x, y in pos]
        approach = pos[1][0] - pos[0][0] - 1.0      # grain 1's gap to grain 2
        cmds += ["set type 1 diameter 1.0", "set type 1 density/disc 1.0",
                 f"variable kn index {kn!r}", f"variable e index {e!r}"]
        cmds += [f"variable {k} index {v!r}" for k, v in (law or {}).items()]
        cmds += [
                 f"include {HERE / 'in.contact.lmp'}",
                 "velocity all set 0.0 0.0 0.0", "group g1 id 1", f"velocity g1 set {V0!r} 0.0 0.0",
                 "fix 1 all nve/sphere disc", "fix 2 all enforce2d", "thermo 0",
                 f"variable nrun equal round(({2.0 * (approach + g23) / V0!r}+{wait!r}*${{tc}})/${{dt}})",
                 "run ${nrun}"]
        for k in range(1, len(pos) + 1):
            cmds.append(f'print "STATE {k} $(x[{k}]:%.17g) $(y[{k}]:%.17g) $(vx[{k}]:%.17g) $(vy[{k}]:%.17g)"')
        cmds.append('print "TIMES ${tc} ${dt} ${nrun}"')
        inp = work / "in.impact.lmp"
        inp.write_text("\n".join(cmds) + "\n")
        out = subprocess.run([str(peers.LMP), "-in", str(inp), "-log", "none", "-nocite"],
                             capture_output=True, text=True, check=True, cwd=work).stdout
        r, v = [None] * len(pos), [None] * len(pos)
        for line in out.splitlines():
            f = line.split()
            if f[:1] == ["STATE"]:
                k = int(f[1]) - 1
                r[k], v[k] = (float(f[2]), float(f[3])), (float(f[4]), float(f[5]))
            elif f[:1] == ["TIMES"]:
                tc, dt, steps = float(f[1]), float(f[2]), int(float(f[3]))
        if settled(r, v) or wait > 1e6:
            return {"kn": kn, "tc": tc, "dt": dt, "steps": steps, "v": v, "R": kept(v),
                    "settled": settled(r, v)}
        wait *= 4.0


# ----------------------------------------------------------------------------- report
def fmt_v(v) -> str:
    return ", ".join(f"({a:+.4f}, {b:+.4f})" for a, b in v)


def render(data: dict) -> str:
    st = data["meta"]
    lines = [
        "# An impact on two touching grains: soft contacts against the rigid limits (issue 13, goal 1)",
        "",
        f"Generated by `{st['command']}` on {st['machine']['model']}, {st['machine']['cores']} cores, "
        f"{st['date']}; wall time {st['wall_s']:.0f} s. grainflow: git {st['git']['commit'][:12]}"
        f"{' (working tree dirty)' if st['git']['dirty'] else ''}. {st['lammps']}. Raw data: "
        "[multi_impact.json](multi_impact.json); redraw with `python3 docs/bench/peers/multi_impact.py --from-data`.",
        "",
        "**Why.** At e = 0.01 (the e = 0 scenes) LAMMPS's stiffest runs read T 2–4 % above grainflow's "
        "rigid limit at ν = 0.7 and 0.8, while at e = 0.5 and 0.9 the codes agree within 1–3 % "
        "([performance.md](../performance.md), \"Goal 1, scene by scene\"). This page asks whether a "
        "stiffer LAMMPS can be expected to close that gap, at the level of one impact.",
        "",
        "**The impact.** Three equal disks (d = 1, m = π/4, LAMMPS units), free space. Grain 1 arrives "
        f"at v = {V0:g} along x on grain 2 (initial gap {G12:g} d); grain 3 sits behind grain 2 at angle θ "
        "from the x axis and gap g23. R = K_after / K_before once no pair overlaps or approaches. "
        "*LAMMPS*: peers.py's contact law (`in.contact.lmp`: linear spring-dashpot, damping for "
        "restitution e, Δt = t_c/50), no `limit_damping` (which cannot reach e < 0.136). "
        "*Moreau*: Contact Dynamics' simultaneous impact (the two-contact complementarity problem "
        "with u⁺ = −e u⁻ per contact, solved exactly), what grainflow does when grains 2 and 3 "
        "touch (its test `an_impact_on_a_touching_pair_obeys_moreaus_simultaneous_law` checks "
        "grainflow's velocities against this solution). *Sequential*: rigid binary collisions one at "
        "a time (event-driven), the limit of both codes when g23 > 0. The number in each LAMMPS "
        "cell is R; the column says g23 / (v t_c), the gap over the distance grain 2 moves during "
        "one contact (a linear contact law has no other length or time scale; see the scale check below).",
        "",
    ]
    for th in data["theta"]:
        for e in data["e"]:
            rows = [r for r in data["lammps"] if r["theta"] == th and r["e"] == e]
            m = next(r for r in data["moreau"] if r["theta"] == th and r["e"] == e)
            s = next(r for r in data["sequential"] if r["theta"] == th and r["e"] == e)
            lines += [f"### θ = {th:g}°, e = {e:g}", "",
                      f"Moreau (touching, simultaneous): **R = {m['R']:.4f}**, v = {fmt_v(m['v'])}. "
                      f"Sequential (rigid, one collision at a time): **R = {s['R']:.4f}**, "
                      f"v = {fmt_v(s['v'])}, {s['collisions']} collisions"
                      + (" (stopped: inelastic collapse)" if s["collisions"] >= s["max_collisions"] else "")
                      + ".", "",
                      "| k_n | t_c | " + " | ".join(f"g23 = {g:g}" for g in data["g23"]) + " |",
                      "|---|---|" + "---|" * len(data["g23"])]
            for kn in data["kn"]:
                cells = []
                for g in data["g23"]:
                    r = next(x for x in rows if x["kn"] == kn and x["g23"] == g)
                    ratio = g / (V0 * r["tc"])
                    cells.append(f"{r['R']:.4f} ({ratio:.3g})" + ("" if r["settled"] else " not settled"))
                tc = next(x for x in rows if x["kn"] == kn)["tc"]
                lines.append(f"| {kn:.0e} | {tc:.3g} | " + " | ".join(cells) + " |")
            lines.append("")
    lines += ["![R against g23 / (v t_c)](multi_impact.png)", ""]
    if data.get("scaled"):
        lines += ["**Scale check.** The spread of R over k_n at g23 = 0 above (up to 0.5 %) is the phase of the "
                  "first contact against the step grid: the approach gap is fixed, t_c is not. With the "
                  "approach gap 0.31 v t_c instead, the whole impact is the same in units of t_c, and R at θ = 0 "
                  "over k_n = " + ", ".join(f"{k:.0e}" for k in data["kn"]) + " spans "
                  + "; ".join(f"{max(r['R'] for r in data['scaled'] if r['e'] == e) - min(r['R'] for r in data['scaled'] if r['e'] == e):.1e} at e = {e:g} (R = {next(r['R'] for r in data['scaled'] if r['e'] == e):.6f})" for e in data["e"])
                  + ": a linear contact law gives the same impact on touching grains at every stiffness.", ""]
    if data.get("chain"):
        lines += ["### A collinear chain of touching grains", "",
                  "Grain 1 strikes the end of a straight chain of m − 1 grains in contact (spacing exactly d), "
                  "the rest as above. Moreau: the chain moves as one body (every contact in it pushed with "
                  "u⁺ = 0), struck with restitution e. The LAMMPS cells are R at each k_n and, in parentheses, "
                  "the energy LAMMPS dissipates over Moreau's, (1 − R_LAMMPS)/(1 − R_Moreau) − 1.", "",
                  "| m | e | Moreau R | sequential R (collisions) | " + " | ".join(
                      f"LAMMPS k_n = {kn:.0e}" for kn in [r["kn"] for r in data["chain"][0]["lammps"]]) + " |",
                  "|---|---|---|---|" + "---|" * len(data["chain"][0]["lammps"])]
        for row in data["chain"]:
            seq = f"{row['sequential']:.4f} ({row['collisions']}" + (
                ", stopped: inelastic collapse)" if row["collisions"] >= row["max_collisions"] else ")")
            cells = [f"{r['R']:.4f} ({((1 - r['R']) / (1 - row['moreau']) - 1) * 100:+.1f} %)"
                     + ("" if r["settled"] else " not settled") for r in row["lammps"]]
            lines.append(f"| {row['m']} | {row['e']:g} | {row['moreau']:.4f} | {seq} | " + " | ".join(cells) + " |")
        lines.append("")
    if data.get("hertz"):
        lines += ["### Hertz's law", "",
                  "The same impacts on touching grains with LAMMPS's Hertz contact instead of the linear one "
                  "(`in.contact.lmp` with `hertz 1`: F_n = k_h R_eff^½ δ^{3/2}, `damping tsuji`, its coefficient "
                  "solved on LAMMPS's binary collision for restitution e, `tsuji_coefficient` in peers.py; k_h "
                  "matched to k_n by the largest overlap at speed 1). Its most dissipative contact has e = 0.110, "
                  "so e = 0.01 is not run. Each cell: R at k_n = " + ", ".join(f"{k:.0e}" for k in CHAIN_KN)
                  + "; then the linear law's R at the stiffest k_n and Moreau's, from the tables above. m = 3 is "
                  "θ = 0°.", "",
                  "| impact | e | Hertz R | linear R | Moreau R | Hertz − linear | Hertz − Moreau |",
                  "|---|---|---|---|---|---|---|"]
        for row in data["hertz"]:
            lin, mo = hertz_partners(data, row)
            rh = row["lammps"][-1]["R"]
            what = f"θ = {row['value']:g}°" if row["kind"] == "theta" else f"chain, m = {row['value']}"
            lines.append(f"| {what} | {row['e']:g} | " + ", ".join(f"{r['R']:.4f}" for r in row["lammps"])
                         + (" not settled" if not all(r["settled"] for r in row["lammps"]) else "")
                         + f" | {lin:.4f} | {mo:.4f} | {(rh / lin - 1) * 100:+.1f} % | {(rh / mo - 1) * 100:+.1f} % |")
        lines.append("")
    lines += ["## What the data say", ""]
    lines += summary(data)
    return "\n".join(lines) + "\n"


def hertz_partners(data: dict, row: dict) -> tuple[float, float]:
    """The linear law's R (stiffest k_n) and Moreau's for the impact of a Hertz row."""
    e = row["e"]
    if row["kind"] == "theta":
        lin = max((r for r in data["lammps"] if r["theta"] == row["value"] and r["e"] == e and r["g23"] == 0.0),
                  key=lambda r: r["kn"])["R"]
        mo = next(r for r in data["moreau"] if r["theta"] == row["value"] and r["e"] == e)["R"]
    else:
        ch = next(c for c in data["chain"] if c["m"] == row["value"] and c["e"] == e)
        lin, mo = max(ch["lammps"], key=lambda r: r["kn"])["R"], ch["moreau"]
    return lin, mo


def summary(data: dict) -> list[str]:
    out = []
    for th in data["theta"]:
        for e in data["e"]:
            rows = [r for r in data["lammps"] if r["theta"] == th and r["e"] == e]
            touch = [r["R"] for r in rows if r["g23"] == 0.0]
            m = next(r for r in data["moreau"] if r["theta"] == th and r["e"] == e)["R"]
            s = next(r for r in data["sequential"] if r["theta"] == th and r["e"] == e)["R"]
            widest = [r for r in rows if r["g23"] == max(data["g23"]) and r["kn"] == max(data["kn"])][0]
            lost = [(1.0 - max(touch)) / (1.0 - m) - 1.0, (1.0 - min(touch)) / (1.0 - m) - 1.0]
            out.append(
                f"- θ = {th:g}°, e = {e:g}: touching (g23 = 0), LAMMPS keeps R = {min(touch):.4f}–{max(touch):.4f} "
                f"over k_n = {min(data['kn']):.0e}–{max(data['kn']):.0e}, against Moreau's {m:.4f} "
                f"({(min(touch) / m - 1) * 100:+.1f} … {(max(touch) / m - 1) * 100:+.1f} %), so it dissipates "
                f"{lost[0] * 100:+.1f} … {lost[1] * 100:+.1f} % of what Moreau's law does; with the widest gap at the "
                f"stiffest k_n (g23 / (v t_c) = {widest['g23'] / (V0 * widest['tc']):.3g}) it keeps {widest['R']:.4f}, "
                f"against the sequential {s:.4f}; Moreau against sequential: {(m / s - 1) * 100:+.1f} %.")
    if data.get("hertz"):
        spread = max(max(r["R"] for r in row["lammps"]) - min(r["R"] for r in row["lammps"]) for row in data["hertz"])
        for e in sorted({row["e"] for row in data["hertz"]}):
            rows = [row for row in data["hertz"] if row["e"] == e]
            dl = [row["lammps"][-1]["R"] / hertz_partners(data, row)[0] - 1 for row in rows]
            dm = [row["lammps"][-1]["R"] / hertz_partners(data, row)[1] - 1 for row in rows]
            out.append(f"- Hertz's law, e = {e:g} (touching impacts and chains): R differs from the linear law's by "
                       f"{min(dl) * 100:+.1f} … {max(dl) * 100:+.1f} % and from Moreau's by "
                       f"{min(dm) * 100:+.1f} … {max(dm) * 100:+.1f} %.")
        out.append(f"- Hertz's R is the same at every k_n to {spread:.1e} (a power law has no scale): for impacts on "
                   "touching grains the soft limit k_n → ∞ exists for each law, and it depends on the law.")
    return out


def figure(data: dict, path: Path) -> None:
    import matplotlib  # noqa: PLC0415  (the venv's)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, axes = plt.subplots(1, len(data["theta"]), figsize=(5.2 * len(data["theta"]), 4.2), sharey=True)
    colours = {0.01: "tab:blue", 0.2: "tab:purple", 0.5: "tab:orange", 0.9: "tab:green"}
    for ax, th in zip(axes, data["theta"]):
        for e in data["e"]:
            rows = [r for r in data["lammps"] if r["theta"] == th and r["e"] == e and r["g23"] > 0.0]
            xs = [r["g23"] / (V0 * r["tc"]) for r in rows]
            ax.scatter(xs, [r["R"] for r in rows], s=14, color=colours[e],
                       label=f"LAMMPS, e = {e:g}" if ax is axes[0] else None)
            touch = [r["R"] for r in data["lammps"] if r["theta"] == th and r["e"] == e and r["g23"] == 0.0]
            ax.scatter([3e-4] * len(touch), touch, s=30, marker="<", color=colours[e])
            m = next(r for r in data["moreau"] if r["theta"] == th and r["e"] == e)["R"]
            s = next(r for r in data["sequential"] if r["theta"] == th and r["e"] == e)["R"]
            ax.axhline(m, color=colours[e], ls="--", lw=1)
            ax.axhline(s, color=colours[e], ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlim(2e-4, 3e2)
        ax.set_ylim(0.0, 1.05)
        ax.set_xlabel("g23 / (v t_c)  (gap over compression length; ◄ at left: g23 = 0)")
        ax.set_title(f"θ = {th:g}°")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("R = K_after / K_before")
    # one legend, in the right panel's empty lower half
    axes[-1].plot([], [], "k--", lw=1, label="Moreau (rigid, simultaneous)")
    axes[-1].plot([], [], "k:", lw=1, label="sequential (rigid, binary)")
    handles, labels = axes[0].get_legend_handles_labels()
    more, more_labels = axes[-1].get_legend_handles_labels()
    axes[-1].legend(handles + more, labels + more_labels, fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from-data", action="store_true", help="redraw the page and figure from the JSON")
    ap.add_argument("--out", type=Path, default=OUT, help="output folder (default docs/bench/multi_impact)")
    ap.add_argument("--no-install", action="store_true", help="do not install LAMMPS if missing")
    args = ap.parse_args()
    peers.ensure_env(args.no_install or args.from_data, __file__)   # a redraw needs the venv, not LAMMPS
    args.out.mkdir(parents=True, exist_ok=True)
    js = args.out / "multi_impact.json"
    if args.from_data:
        data = json.loads(js.read_text())
    else:
        t0 = time.time()
        scratch = tempfile.TemporaryDirectory(prefix="multi_impact_")   # LAMMPS's input files
        work = Path(scratch.name)
        head = subprocess.run([str(peers.LMP), "-h"], capture_output=True, text=True).stdout.splitlines()
        version = next((x.strip() for x in head if x.startswith("Large-scale")), "LAMMPS") + ", `lmp` of pip lammps[mpi]"
        data = {"theta": list(THETA), "e": list(E), "kn": list(KN), "g23": list(G23),
                "moreau": [], "sequential": [], "lammps": []}
        for th in THETA:
            for e in E:
                v = moreau(th, e)
                data["moreau"].append({"theta": th, "e": e, "v": v, "R": kept(v)})
                v, n = sequential(th, e, 1e-3)
                data["sequential"].append({"theta": th, "e": e, "v": v, "R": kept(v), "collisions": n,
                                           "max_collisions": MAX_COLLISIONS})
                for kn in KN:
                    for g in G23:
                        r = lammps_impact(th, e, kn, g, work)
                        r.update({"theta": th, "e": e, "g23": g})
                        data["lammps"].append(r)
                        print(f"theta={th:g} e={e:g} kn={kn:.0e} g23={g:g}: R={r['R']:.4f} "
                              f"steps={r['steps']} settled={r['settled']}", flush=True)
        # the scale check: with the approach gap a fixed fraction of t_c the whole impact, the
        # time steps included, is the same in units of t_c, so R must not depend on k_n at all
        # (at 0.3 t_c, exactly 15 steps, round-off chose the first contact's step differently
        # at one k_n, e = 0.5: 0.5294 against 0.5318)
        data["scaled"] = []
        for e in E:
            for kn in KN:
                g12 = 0.31 * V0 * contact_time(kn, e)     # 15.5 steps: off the step grid's rounding
                r = lammps_impact(0.0, e, kn, 0.0, work, pos=positions(0.0, 0.0, g12))
                data["scaled"].append({"e": e, "kn": kn, "g12": g12, "R": r["R"], "tc": r["tc"]})
        data["chain"] = []
        for m in CHAIN:
            for e in E:
                mo = moreau_chain(m, e)
                sq, n = sequential(0.0, e, 0.0, pos=chain_positions(m))
                row = {"m": m, "e": e, "moreau": kept(mo), "sequential": kept(sq), "collisions": n,
                       "max_collisions": MAX_COLLISIONS, "lammps": []}
                for kn in CHAIN_KN:
                    r = lammps_impact(0.0, e, kn, 0.0, work, pos=chain_positions(m))
                    row["lammps"].append(r)
                    print(f"chain m={m} e={e:g} kn={kn:.0e}: R={r['R']:.4f} settled={r['settled']}", flush=True)
                data["chain"].append(row)
        # the same touching impacts with Hertz's law (in.contact.lmp `hertz 1`): a power law has
        # no scale either, so R must not depend on k_n; whether it depends on the law is the question
        data["hertz"] = []
        for e in HERTZ_E:
            law = peers.hertz_vars(e)
            cases = [("theta", th, positions(th, 0.0)) for th in THETA] + \
                    [("chain", m, chain_positions(m)) for m in CHAIN if m > 3]
            for kind, value, pos in cases:
                row = {"kind": kind, "value": value, "e": e, "tsuji_c": law["tsuji_c"], "lammps": []}
                for kn in CHAIN_KN:
                    r = lammps_impact(0.0, e, kn, 0.0, work, pos=pos, law=law)
                    row["lammps"].append(r)
                    print(f"hertz {kind}={value:g} e={e:g} kn={kn:.0e}: R={r['R']:.4f} settled={r['settled']}",
                          flush=True)
                data["hertz"].append(row)
        data["meta"] = {"command": ("python3 docs/bench/peers/multi_impact.py " + shlex.join(sys.argv[1:])).strip(),
                        "machine": peers.machine(), "git": peers.git_info(),
                        "date": peers.now(),
                        "wall_s": time.time() - t0, "lammps": version}
        scratch.cleanup()
        js.write_text(json.dumps(data, indent=1) + "\n")
    figure(data, args.out / "multi_impact.png")
    (args.out / "multi_impact.md").write_text(render(data))
    print(f"multi_impact: wrote {args.out / 'multi_impact.md'}")


if __name__ == "__main__":
    main()
