#!/usr/bin/env python3
"""Convergence table of docs/bench/stepping.md from the TSV lines of
`cargo run --release -p grainflow-sim --example stepping` (one line per run).

usage: stepping_table.py [--fit-max-dt DT] [--degree 1|2] [--n N] RUNS.tsv [RUNS.tsv ...]

Per (ν, e, law, Δt): mean over independent seeds and its standard error (scatter of the seeds
/ sqrt(count)). The Δt → 0 limit X0 of each observable is the weighted least-squares fit of
X = X0 + a_law Δt (+ b_law Δt² with --degree 2) over the points with Δt ≤ --fit-max-dt
(default: all) of both laws, with X0 common to the laws (both must converge to the same flow);
its error is the fit's, scaled by sqrt(χ²/dof) when that is above 1. The deviation of a point
is (X − X0)/X0 with the errors of X and X0 combined. --n keeps only runs with that N.
"""
import math
import sys
from collections import defaultdict


OBS = [("T", "T = δv²"), ("p_s", "p^s"), ("s_s", "s^s")]


def inverse(m):
    """Gauss–Jordan inverse of a small square matrix (lists)."""
    n = len(m)
    a = [row[:] + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(m)]
    for c in range(n):
        piv = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[piv] = a[piv], a[c]
        d = a[c][c]
        a[c] = [v / d for v in a[c]]
        for r in range(n):
            if r != c:
                f = a[r][c]
                a[r] = [v - f * w for v, w in zip(a[r], a[c])]
    return [row[n:] for row in a]


def load(paths):
    rows = []
    for p in paths:
        with open(p) as f:
            head = None
            for line in f:
                parts = line.rstrip("\n").split("\t")
                if parts[0] == "n":
                    head = parts
                    continue
                if head is None or len(parts) != len(head):
                    continue
                rows.append(dict(zip(head, parts)))
    return rows


def main():
    args = sys.argv[1:]
    fit_max_dt, degree, only_n = float("inf"), 1, None
    while args and args[0].startswith("--"):
        flag, val = args[0], args[1]
        args = args[2:]
        if flag == "--fit-max-dt":
            fit_max_dt = float(val)
        elif flag == "--degree":
            degree = int(val)
        elif flag == "--n":
            only_n = val
        else:
            sys.exit(f"unknown option {flag}")
    rows = [r for r in load(args) if only_n is None or r["n"] == only_n]
    groups = defaultdict(list)
    for r in rows:
        key = (float(r["nu"]), float(r["e"]), r["law"], float(r["dt"]))
        groups[key].append(r)
    scenes = sorted({(k[0], k[1]) for k in groups})
    laws = sorted({k[2] for k in groups})
    dts = sorted({k[3] for k in groups}, reverse=True)

    def stat(key, obs):
        v = [float(r[obs]) for r in groups[key]]
        m = sum(v) / len(v)
        if len(v) > 1:
            s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1) / len(v))
        else:
            s = float("nan")
        return m, s, len(v)

    def limit(nu, e, obs):
        xs, ys, ws, lab = [], [], [], []
        for li, law in enumerate(laws):
            for dt in dts:
                k = (nu, e, law, dt)
                if k not in groups or dt > fit_max_dt:
                    continue
                m, s, n = stat(k, obs)
                if not (s > 0):
                    continue
                xs.append(dt)
                ys.append(m)
                ws.append(1.0 / s)
                lab.append(li)
        if len(ys) < degree * len(laws) + 2:
            return float("nan"), float("nan"), float("nan")
        # Design matrix rows: [1, Δt (law 0), Δt² (law 0), Δt (law 1), ...], weighted.
        a = []
        for x, l, w in zip(xs, lab, ws):
            row = [1.0]
            for li in range(len(laws)):
                row += [x**pw if l == li else 0.0 for pw in range(1, degree + 1)]
            a.append([w * c for c in row])
        b = [w * y for y, w in zip(ys, ws)]
        p = len(a[0])
        ata = [[sum(r[i] * r[j] for r in a) for j in range(p)] for i in range(p)]
        atb = [sum(r[i] * y for r, y in zip(a, b)) for i in range(p)]
        cov = inverse(ata)
        coef = [sum(cov[i][j] * atb[j] for j in range(p)) for i in range(p)]
        dof = len(ys) - p
        chi2 = sum((sum(c * r[i] for i, c in enumerate(coef)) - y) ** 2 for r, y in zip(a, b))
        err = math.sqrt(cov[0][0]) * (max(1.0, math.sqrt(chi2 / dof)) if dof > 0 else 1.0)
        return coef[0], err, chi2 / dof if dof > 0 else float("nan")

    for obs, name in OBS:
        print(f"\n### {name}: deviation from the Δt → 0 limit, % (± 1 s.e.)\n")
        hdr = "| ν | e | limit X0 | χ²/dof |"
        sep = "|---|---|---|---|"
        for law in laws:
            for dt in dts:
                hdr += f" {law} {dt:g} |"
                sep += "---|"
        print(hdr)
        print(sep)
        for nu, e in scenes:
            x0, ex0, c2 = limit(nu, e, obs)
            line = f"| {nu:g} | {e:g} | {x0:.4g} ± {ex0:.2g} | {c2:.2f} |"
            for law in laws:
                for dt in dts:
                    k = (nu, e, law, dt)
                    if k not in groups:
                        line += " – |"
                        continue
                    m, s, n = stat(k, obs)
                    d = 100 * (m - x0) / x0
                    ed = 100 * math.sqrt(s**2 + ex0**2) / abs(x0)
                    line += f" {d:+.1f} ± {ed:.1f} |"
            print(line)
    print("\n### cost: steps/s and sweeps per step (mean over seeds)\n")
    hdr = "| ν | e | Δt·γ̇ |"
    sep = "|---|---|---|"
    for law in laws:
        hdr += f" {law} steps/s | {law} sweeps/step | {law} contacts/step |"
        sep += "---|---|---|"
    print(hdr)
    print(sep)
    for nu, e in scenes:
        for dt in dts:
            line = f"| {nu:g} | {e:g} | {dt:g} |"
            for law in laws:
                k = (nu, e, law, dt)
                if k not in groups:
                    line += " – | – | – |"
                    continue
                g = groups[k]
                sp = sum(float(r["steps_per_s"]) for r in g) / len(g)
                sw = sum(float(r["sweeps_per_step"]) for r in g) / len(g)
                ct = sum(float(r["contacts_per_step"]) for r in g) / len(g)
                line += f" {sp:.0f} | {sw:.1f} | {ct:.0f} |"
            print(line)
    print("\nseeds per point: " + ", ".join(sorted({str(len(g)) for g in groups.values()})))


if __name__ == "__main__":
    main()
