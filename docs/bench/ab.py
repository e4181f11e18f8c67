#!/usr/bin/env python3
"""Two grainflow builds side by side: CPU time of `grainflow simulate` (simulate + record) on the
same scenes, interleaved, each process pinned to one core, and whether the two recordings are
byte-identical.  Writes a Markdown report (and its JSON) to --out.

  python3 docs/bench/ab.py --old /tmp/gf_old --new target/release/grainflow \\
      --label-old "before" --label-new "after" --out docs/bench/runs/DATE/ab

Every run is `grainflow simulate workflow/template.toml --set ...` with the flow of the row; the
recording is written to a scratch directory and compared with `cmp`.  CPU time is user + system
of the process (its recorder and compression threads included, all on the pinned core), so the
ratio is that of the whole cost of a recorded run.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENES = [
    # (N, nu, e, strain, warm-up strain)
    (1000, 0.8, 0.0, 3.0, 0.5),
    (1000, 0.8, 0.5, 3.0, 0.5),
    (1000, 0.7, 0.92, 3.0, 0.5),
    (1000, 0.82, 0.0, 2.0, 0.5),
    (16000, 0.8, 0.0, 0.3, 0.1),
    (16000, 0.7, 0.92, 0.5, 0.1),
]


def loadavg() -> float:
    return round(os.getloadavg()[0], 2)


def machine() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} logical cores"
    except OSError:
        pass
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical cores"


def run(binary: str, scene: tuple, out: Path, cpu: int, extra: list[str]) -> float:
    n, nu, e, strain, warm = scene
    cmd = [binary, "simulate", str(ROOT / "workflow" / "template.toml"), "--quiet", "--overwrite",
           "--out", str(out), "--set", f"grains.count={n}", "--set", f"flow.packing_fraction={nu}",
           "--set", f"flow.restitution={e}", "--set", f"time.strain={strain}",
           "--set", f"time.warmup_strain={warm}"]
    for kv in extra:
        cmd += ["--set", kv]
    if cpu >= 0:
        cmd = ["taskset", "-c", str(cpu)] + cmd
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", required=True, help="the build to compare against")
    ap.add_argument("--new", required=True, help="the build under test")
    ap.add_argument("--label-old", default="old")
    ap.add_argument("--label-new", default="new")
    ap.add_argument("--old-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene override for the old build's runs only (repeatable), e.g. "
                         "solver.relaxation_rule=fixed to compare against a former default")
    ap.add_argument("--new-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene override for the new build's runs only (repeatable)")
    ap.add_argument("--scenes", default=None,
                    help="N:nu:e:strain:warmup,... instead of the default six")
    ap.add_argument("--reps", type=int, default=5, help="repetitions per build and scene, interleaved")
    ap.add_argument("--cpu", type=int, default=0, help="core every process is pinned to (-1: none)")
    ap.add_argument("--quick", action="store_true", help="one small scene, two repetitions")
    ap.add_argument("--out", required=True, help="directory of ab.md and ab.json")
    args = ap.parse_args()
    scenes = DEFAULT_SCENES
    if args.scenes:
        scenes = [tuple(t(v) for t, v in zip((int, float, float, float, float), s.split(":")))
                  for s in args.scenes.split(",")]
    if args.quick:
        scenes = [(400, 0.8, 0.5, 0.3, 0.1)]
    reps = 2 if args.quick else args.reps
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine(),
              "load_start": loadavg(), "reps": reps, "cpu": args.cpu,
              "old": {"binary": args.old, "label": args.label_old},
              "new": {"binary": args.new, "label": args.label_new},
              "command": "python3 docs/bench/ab.py " + " ".join(
                  f"{k} {v!r}" if " " in str(v) else f"{k} {v}" for k, v in [
                      ("--old", args.old), ("--new", args.new), ("--label-old", args.label_old),
                      ("--label-new", args.label_new), ("--reps", reps), ("--cpu", args.cpu),
                      ("--out", args.out)]
                  + [("--old-set", kv) for kv in args.old_set] + [("--new-set", kv) for kv in args.new_set]
                  + ([("--scenes", args.scenes)] if args.scenes else []))
                  + (" --quick" if args.quick else "")}
    header["old"]["set"] = args.old_set
    header["new"]["set"] = args.new_set
    rows = []
    with tempfile.TemporaryDirectory(prefix="gf-ab-") as tmp:
        for scene in scenes:
            times = {"old": [], "new": []}
            for _ in range(reps):
                for which, binary, extra in (("old", args.old, args.old_set), ("new", args.new, args.new_set)):
                    times[which].append(run(binary, scene, Path(tmp) / f"{which}.mcap", args.cpu, extra))
            identical = subprocess.run(["cmp", "-s", f"{tmp}/old.mcap", f"{tmp}/new.mcap"]).returncode == 0
            rows.append({"scene": scene, "old_s": times["old"], "new_s": times["new"], "identical": identical})
            print(f"ab: {scene}: old {statistics.median(times['old']):.3f} s, new "
                  f"{statistics.median(times['new']):.3f} s, identical {identical}", flush=True)
    header["load_end"] = loadavg()
    (out / "ab.json").write_text(json.dumps({"header": header, "rows": rows}, indent=1))
    md = [f"# {args.label_new} against {args.label_old}: simulate + record", "",
          f"Generated by `{header['command']}` on {header['machine']}, {header['date']}; 1-minute load "
          f"average {header['load_start']} at the start, {header['load_end']} at the end. Each process pinned to "
          f"core {args.cpu}; {reps} repetitions per build, interleaved; CPU time (user + system, the recorder's "
          "threads included) of `grainflow simulate workflow/template.toml` with the row's flow, strain and "
          "warm-up" + "".join(f"; {w} build's runs also `--set {kv}`" for w, sets in (("the old", args.old_set), ("the new", args.new_set)) for kv in sets)
          + ". *Identical*: the two builds' recordings are byte for byte the same (`cmp`).", "",
          f"| N | ν | e | strain (+ warm-up) | {args.label_old}: median (range) s | {args.label_new}: median (range) s "
          f"| {args.label_old} / {args.label_new} | identical |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        n, nu, e, strain, warm = r["scene"]
        mo, mn = statistics.median(r["old_s"]), statistics.median(r["new_s"])
        md.append(f"| {n} | {nu} | {e} | {strain} (+ {warm}) | {mo:.3f} ({min(r['old_s']):.3f}–{max(r['old_s']):.3f}) "
                  f"| {mn:.3f} ({min(r['new_s']):.3f}–{max(r['new_s']):.3f}) | **{mo / mn:.2f}** | "
                  f"{'yes' if r['identical'] else '**no**'} |")
    md += ["", "The times include each run's set-up (random packing, FIRE relaxation), the same in both builds.", ""]
    (out / "ab.md").write_text("\n".join(md))
    print(f"ab: wrote {out / 'ab.md'}")


if __name__ == "__main__":
    main()
