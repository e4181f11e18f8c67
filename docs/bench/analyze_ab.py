#!/usr/bin/env python3
"""Two (or more) grainflow builds analysing the same recordings: CPU time of `grainflow analyze
--no-figures`, interleaved, each process pinned to one core, medians over the repetitions, and
whether every output file is byte-identical to the first build's.

  python3 docs/bench/analyze_ab.py --bins /tmp/gf_old,target/release/grainflow \\
      --recordings a.mcap,b.mcap --observables vcorr,temperature --reps 7 -- --vcorr-stride 1

Recordings come from `grainflow simulate workflow/template.toml --set ...` (the re-analysis
bench, docs/bench/reanalysis.py, makes the same three flows). Arguments after `--` go to every
`analyze`. CPU time is user + system of the whole process (`timed` of docs/bench/reanalysis.py,
the re-analysis bench's own timer).
"""

import argparse
import filecmp
import shutil
import statistics
import tempfile
from pathlib import Path

from reanalysis import timed  # docs/bench/reanalysis.py, beside this script


def same_tree(a: Path, b: Path) -> bool:
    cmp = filecmp.dircmp(a, b)
    if cmp.left_only or cmp.right_only or cmp.funny_files:
        return False
    _, mismatch, errors = filecmp.cmpfiles(a, b, cmp.common_files, shallow=False)
    return not mismatch and not errors and all(same_tree(a / d, b / d) for d in cmp.common_dirs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bins", required=True, help="comma-separated grainflow binaries; the first is the baseline")
    ap.add_argument("--recordings", required=True, help="comma-separated recordings")
    ap.add_argument("--observables", default="all", help="comma-separated; 'all' = no --observables")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--cpu", type=int, default=0, help="core to pin to (taskset); -1 = none")
    ap.add_argument("extra", nargs="*", help="after --: arguments for every analyze")
    args = ap.parse_args()
    bins = args.bins.split(",")
    recs = [Path(r) for r in args.recordings.split(",")]
    obs = args.observables.split(",")
    core = None if args.cpu < 0 else args.cpu
    scratch = Path(tempfile.mkdtemp(prefix="analyze_ab."))
    times: dict = {}
    for _ in range(args.reps):
        for rec in recs:
            for o in obs:
                for b, binary in enumerate(bins):
                    sel = [] if o == "all" else ["--observables", o]
                    out = scratch / f"{b}_{rec.stem}_{o}"
                    _, cpu = timed([binary, "analyze", str(rec), "--no-figures", *sel, *args.extra,
                                    "--out", str(out)], core)
                    times.setdefault((rec, o, b), []).append(cpu)
    print(f"| recording | observables | " + " | ".join(f"{Path(x).name} CPU s (× faster than the first)" for x in bins)
          + " | outputs identical |")
    print("|---|---|" + "---|" * len(bins) + "---|")
    for rec in recs:
        for o in obs:
            base = statistics.median(times[(rec, o, 0)])
            cells = []
            for b in range(len(bins)):
                m = statistics.median(times[(rec, o, b)])
                cells.append(f"{m:.3f} ({base / m:.2f} ×)")
            same = all(same_tree(scratch / f"0_{rec.stem}_{o}", scratch / f"{b}_{rec.stem}_{o}")
                       for b in range(1, len(bins)))
            print(f"| {rec.name} | {o} | " + " | ".join(cells) + f" | {'yes' if same else 'NO'} |")
    shutil.rmtree(scratch)


if __name__ == "__main__":
    main()
