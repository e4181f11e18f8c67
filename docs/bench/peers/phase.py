#!/usr/bin/env python3
"""Where the secondary flow sits: the mean δv_x profile of grainflow runs, seed by seed.

For each seed: `grainflow simulate` (ν = 0.7, e = 0.5, Δt·γ̇ = 10⁻³, N grains, --strain from the
start), `grainflow export` of single steps, and the number mean of δv_x = v_x − γ̇ (y − L_y/2) in
10 horizontal layers, averaged over the exported steps. A secondary flow tied to the sheared
(Lees–Edwards) boundary would put the same sign in the bottom layer of every seed; Lees–Edwards
boundaries are not a place in the flow, so in a correct code the phase is random across seeds.
Also prints the mass-weighted mean δv_x (the peculiar momentum per mass: zero, as collisions
and the boundary conserve it).

  python3 docs/bench/peers/phase.py --n 4000 --seeds 1,2,3,4,5,6 --strain 12 --steps 3000,5000,7000,9000,11000
"""
import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--strain", type=float, default=12.0)
    ap.add_argument("--steps", default="3000,5000,7000,9000,11000")
    ap.add_argument("--layers", type=int, default=10)
    ap.add_argument("--gf", default=str(ROOT / "target" / "release" / "grainflow"))
    args = ap.parse_args()
    import numpy as np  # noqa: PLC0415  (the project venv's, tests/requirements.txt)
    import pyarrow.parquet as pq  # noqa: PLC0415
    steps = [int(s) for s in args.steps.split(",")]
    print(f"N = {args.n}, layers of the box height bottom to top, mean δv_x over steps {steps} (σγ̇)")
    with tempfile.TemporaryDirectory() as tmp:
        for seed in (int(s) for s in args.seeds.split(",")):
            rec = Path(tmp) / f"s{seed}.mcap"
            subprocess.run([args.gf, "simulate", str(ROOT / "workflow" / "template.toml"),
                            "--set", "flow.packing_fraction=0.7", "--set", "flow.restitution=0.5",
                            "--set", "time.dt=1e-3", "--set", f"time.strain={args.strain:g}",
                            "--set", "time.warmup_strain=0", "--set", f"grains.count={args.n}",
                            "--set", f"seed={seed}", "--out", str(rec), "--quiet"], check=True)
            prof, mom = np.zeros(args.layers), []
            for st in steps:
                out = Path(tmp) / f"f{seed}_{st}"
                subprocess.run([args.gf, "export", str(rec), "--steps", f"{st}..{st + 1}", "--parquet", str(out)],
                               check=True, stdout=subprocess.DEVNULL)
                t = pq.read_table(out / "grains.parquet").to_pydict()
                d, y, vx, m = (np.array(t[k]) for k in ("diameter", "y", "vx", "mass"))
                ly = math.sqrt((math.pi * d ** 2 / 4).sum() / 0.7)      # square box at ν = 0.7
                ux = vx - (y - ly / 2)
                b = np.minimum((np.mod(y, ly) / ly * args.layers).astype(int), args.layers - 1)
                prof += np.bincount(b, ux, args.layers) / np.maximum(np.bincount(b, None, args.layers), 1)
                mom.append(float((m * ux).sum() / m.sum()))
            rec.unlink()
            prof /= len(steps)
            print(f"seed {seed}: " + " ".join(f"{v:+.2f}" for v in prof)
                  + f"   mass-weighted mean δv_x: {max(abs(x) for x in mom):.1e} at most")


if __name__ == "__main__":
    sys.exit(main())
