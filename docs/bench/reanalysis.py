#!/usr/bin/env python3
"""Re-analysis against simulate + record (issue 13, goal 6): regenerates docs/bench/reanalysis.md
and docs/bench/reanalysis.json.

    python3 docs/bench/reanalysis.py [--baseline OLD_GRAINFLOW] [--reps 5] [--core 0]
    python3 docs/bench/reanalysis.py --from-data    # redraw the .md from the .json

For each flow (N = 1000, ν = 0.8 e = 0, ν = 0.8 e = 0.5, ν = 0.7 e = 0.92; 1 strain of warm-up
+ 2 strain, 3 001 steps, the template scene of the workflow), each repetition simulates and
records once, then analyses the recording with all observables, with `--observables stress` and
with `--observables temperature` (which reads no contact: the reader skips them), and the same
with a baseline binary, if given, one process after the other, pinned to one core
(`taskset -c CORE`) so that the CPU time of every stage is comparable: the simulator's writer
thread and the analysis's two threads share that core. Timed: whole processes, wall and CPU
(user + sys from wait4), `--no-figures`. The ratios are medians over the repetitions of the
per-repetition ratio to that repetition's simulate + record. ≈ 1 min per repetition.
"""

import argparse
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

# the passes timed: every observable, then one observable alone
PASSES = ("all", "stress", "temperature")
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FLOWS = [(0.8, 0.0), (0.8, 0.5), (0.7, 0.92)]


def timed(cmd, core):
    """Runs cmd (pinned to `core` when given); returns (wall s, CPU s)."""
    if core is not None:
        cmd = ["taskset", "-c", str(core)] + cmd
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace")
    p.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed ({status}): {' '.join(cmd)}\n{err}")
    return wall, ru.ru_utime + ru.ru_stime


def machine():
    model = platform.processor() or "unknown CPU"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical cores"


def measure(args):
    gf = os.path.abspath(args.grainflow)
    binaries = [("new", gf)] + ([("baseline", os.path.abspath(args.baseline))] if args.baseline else [])
    work = args.work or tempfile.mkdtemp(prefix="grainflow-reanalysis-")
    os.makedirs(work, exist_ok=True)
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    data = {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "load_start": os.getloadavg()[0],
        "commit": commit,
        "command": "python3 docs/bench/reanalysis.py " + " ".join(sys.argv[1:]),
        "core": args.core,
        "strain": args.strain,
        "warmup": args.warmup,
        "binaries": [name for name, _ in binaries],
        "baseline_label": args.baseline_label,
        "runs": [],
    }
    for rep in range(args.reps):
        for nu, e in FLOWS:
            rec = os.path.join(work, f"nu{nu}_e{e}.mcap")
            sim = timed([gf, "simulate", os.path.join(ROOT, "workflow/template.toml"),
                         "--set", f"flow.packing_fraction={nu}", "--set", f"flow.restitution={e}",
                         "--set", f"time.strain={args.strain + args.warmup}",
                         "--set", f"time.warmup_strain={args.warmup}",
                         "--out", rec, "--quiet", "--overwrite"], args.core)
            row = {"nu": nu, "e": e, "rep": rep, "bytes": os.path.getsize(rec),
                   "simulate_record": sim}
            for name, b in binaries:
                for obs in PASSES:
                    out = os.path.join(work, "out")
                    shutil.rmtree(out, ignore_errors=True)
                    extra = [] if obs == "all" else ["--observables", obs]
                    row[f"{name}/{obs}"] = timed([b, "analyze", rec, "--out", out,
                                                  "--no-figures"] + extra, args.core)
            data["runs"].append(row)
            print(f"rep {rep} ν={nu} e={e}: " + ", ".join(
                f"{k} {v[0]:.2f}/{v[1]:.2f} s" for k, v in row.items() if isinstance(v, tuple)),
                flush=True)
    data["load_end"] = os.getloadavg()[0]
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)
    return data


def render(data):
    core = data["core"]
    pin = (f"pinned to core {core} (`taskset`)" if core is not None else "not pinned")
    lines = [
        "# Re-analysis against simulate + record (issue 13, goal 6)",
        "",
        f"Generated by `{data['command']}` on {data['machine']}, {data['date']}, commit "
        f"{data['commit']}; 1-minute load average {data['load_start']:.2f} at the start, "
        f"{data['load_end']:.2f} at the end. Every process {pin}. N = 1000, "
        f"{data['warmup']:g} strain of warm-up + {data['strain']:g} strain "
        "(Δt·γ̇ = 10⁻³, the workflow's template scene, compact recording, zstd 1), "
        f"{len({r['rep'] for r in data['runs']})} repetitions. Whole processes, "
        "`analyze --no-figures`; CPU = user + sys. Ratios: median over the repetitions of "
        "(analysis time) / (that repetition's simulate + record time).",
        "",
        "| flow | bytes/step | simulate + record: wall, CPU (s) | analysis | wall (s) | CPU (s) "
        "| × simulate + record (wall) | × (CPU) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    med = statistics.median
    for nu, e in FLOWS:
        runs = [r for r in data["runs"] if r["nu"] == nu and r["e"] == e]
        if not runs:
            continue
        steps = round((data["strain"] + data["warmup"]) * 1000) + 1
        sim_w = med(r["simulate_record"][0] for r in runs)
        sim_c = med(r["simulate_record"][1] for r in runs)
        first = True
        for name in data["binaries"]:
            for obs in PASSES:
                key = f"{name}/{obs}"
                if key not in runs[0]:      # a report from before the pass was timed
                    continue
                w = med(r[key][0] for r in runs)
                c = med(r[key][1] for r in runs)
                rw = med(r[key][0] / r["simulate_record"][0] for r in runs)
                rc = med(r[key][1] / r["simulate_record"][1] for r in runs)
                label = ("all observables" if obs == "all" else f"`--observables {obs}`")
                if len(data["binaries"]) > 1:
                    what = data.get("baseline_label", "baseline") if name == "baseline" else (
                        f"{data['commit']}")
                    label += f" ({what})"
                flow = f"ν = {nu}, e = {e:g}" if first else ""
                bps = f"{med(r['bytes'] for r in runs) / steps:.0f}" if first else ""
                simc = f"{sim_w:.2f}, {sim_c:.2f}" if first else ""
                lines.append(f"| {flow} | {bps} | {simc} | {label} | {w:.3f} | {c:.3f} | "
                             f"{rw:.3f} | {rc:.3f} |")
                first = False
    lines += ["", "Raw data: [reanalysis.json](reanalysis.json).", ""]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grainflow", default=os.path.join(ROOT, "target/release/grainflow"))
    ap.add_argument("--baseline", help="an older grainflow binary to time beside it")
    ap.add_argument("--baseline-label", default="baseline",
                    help="what the baseline is, for the report (e.g. its commit)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--core", type=int, default=0, help="CPU to pin to (-1: not pinned)")
    ap.add_argument("--strain", type=float, default=2.0)
    ap.add_argument("--warmup", type=float, default=1.0)
    ap.add_argument("--work", help="keep the recordings here (default: a temporary directory)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs/bench/reanalysis"),
                    help="report path without extension (.md and .json are written)")
    ap.add_argument("--from-data", action="store_true", help="redraw the .md from the .json")
    args = ap.parse_args()
    if args.reps < 1:
        sys.exit(f"--reps must be at least 1 (got {args.reps})")
    if args.core is not None and args.core < 0:
        args.core = None
    if args.from_data:
        with open(args.out + ".json") as f:
            data = json.load(f)
    else:
        if not os.access(args.grainflow, os.X_OK):
            sys.exit(f"--grainflow {args.grainflow}: not an executable "
                     "(build it with `cargo build --release -p grainflow`)")
        data = measure(args)
        tmp = args.out + ".json.tmp"
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1)
        os.replace(tmp, args.out + ".json")
    tmp = args.out + ".md.tmp"
    with open(tmp, "w") as f:
        f.write(render(data))
    os.replace(tmp, args.out + ".md")
    print(f"wrote {args.out}.md")


if __name__ == "__main__":
    main()
