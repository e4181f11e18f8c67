"""Markdown tables of docs/reproduction.md's full grid, from the committed point table.

Usage: python docs/reproduction/full_grid/tables.py [points.csv]
One table per quantity: rows ν, columns e, cells "value ± error (runs)"; "—" where the
analysis left the value undefined, blank where the grid point has no finished run.
"""

import csv
import math
import sys
from pathlib import Path

QUANTITIES = [
    ("p_s_over_p_bc", "p^s/p^bc"),
    ("s_s_over_s_bc", "s^s/s^bc"),
    ("p_kt_over_p_bc", "p^kt/p^bc"),
    ("vcorr", "pre-collisional correlation ⟨Δv₁·Δv₂⟩ term (vcorr)"),
    ("vcorr_thermal", "vcorr about the layers' mean flow (vcorr_thermal; ν ≥ 0.75: — , their summaries "
                      "predate it)"),
    ("n_c", "N_c (W = 0.03)"),
    ("cluster_mean_w", "weighted mean contact-network size ⟨N_cl⟩_w (one step)"),
    ("mean_l", "⟨ℓ⟩ of Eq. 7 (W = 0.03), in σ"),
    ("tail_length", "decay length λ of the exponential tail of |C(ℓ)| (W = 0.03), in σ"),
    ("dt", "Δt·γ̇"),
]


def sig(x: float, n: int = 3) -> str:
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.{min(max(n - 1 - int(math.floor(math.log10(abs(x)))), 0), 8)}f}"


def cell(row, name):
    v = row.get(name, "")
    if v in ("", "nan", "NaN", None):
        return "—"
    v = float(v)
    e = row.get(f"{name}_err", "")
    if name == "dt" or e in ("", "nan", "NaN"):
        return sig(v)
    return f"{sig(v)} ± {sig(float(e), 2)}"


def main() -> None:
    path = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "points.csv")
    rows = list(csv.DictReader(open(path)))
    nus = sorted({float(r["packing_fraction"]) for r in rows})
    es = sorted({float(r["restitution"]) for r in rows})
    at = {(round(float(r["packing_fraction"]), 6), round(float(r["restitution"]), 6)): r for r in rows}
    for name, label in QUANTITIES:
        print(f"**{label}**\n")
        print("| ν | " + " | ".join(f"e = {e:g}" for e in es) + " |")
        print("|---|" + "---|" * len(es))
        for nu in nus:
            cells = []
            for e in es:
                r = at.get((round(nu, 6), round(e, 6)))
                if r is None:
                    cells.append("")
                else:
                    runs = int(float(r["runs"]))
                    c = cell(r, name)
                    cells.append(c if name == "dt" or runs == 2 else f"{c} ({runs})")
            print(f"| {nu:.2f} | " + " | ".join(cells) + " |")
        print()


if __name__ == "__main__":
    main()
