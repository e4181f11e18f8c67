#!/usr/bin/env python3
"""Merges the runs of a supplementary peers.py invocation into an earlier one's data: for an
invocation some of whose runs failed (peers.py has no resume: a failed run is run again by a new
invocation with the same N, scene, seed and level, which gives the same grainflow bits and the
same LAMMPS initial packing), or to add seeds to a scene (the supplement runs other seeds; the
page then averages every seed of a level).

  python3 docs/bench/peers/merge.py BASE.json SUPP.json OUT.json --note "why" [--codes grainflow]
  python3 docs/bench/peers/peers.py --from-data OUT.json --out DIR     # then redraw the page

For every scene of SUPP (matched on N, ν, e), BASE's failed runs are dropped and SUPP's
successful runs of the given codes added (numbered after BASE's, marked `from_supplement`).
The header keeps BASE's, with the command extended by SUPP's and the note, SUPP's header kept
whole under `supplement`, and, if LAMMPS runs are taken, SUPP's stiffnesses added to the
settings. A level whose runs then come from both invocations is still one set of seeds: the
page's seed means do not know which invocation a run came from, and the costs of the two
invocations are CPU seconds of runs hours apart.
"""

import argparse
import json


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("base")
    ap.add_argument("supp")
    ap.add_argument("out")
    ap.add_argument("--note", required=True, help="appended to the header's command: what was merged and why")
    ap.add_argument("--codes", default="grainflow,lammps", help="which codes' runs to take from SUPP")
    args = ap.parse_args()
    codes = args.codes.split(",")
    base = json.load(open(args.base))
    supp = json.load(open(args.supp))
    for ss in supp["scenes"]:
        key = (ss["n"], ss["nu"], ss["e"])
        matches = [s for s in base["scenes"] if (s["n"], s["nu"], s["e"]) == key]
        if not matches:
            raise SystemExit(f"merge: scene N = {key[0]}, ν = {key[1]}, e = {key[2]} of {args.supp} is not in {args.base}")
        bs = matches[0]
        dropped = [r for r in bs["runs"] if "error" in r]
        bs["runs"] = [r for r in bs["runs"] if "error" not in r]
        added = [r for r in ss["runs"] if r["code"] in codes and "error" not in r]
        n0 = max((r["order"] for r in bs["runs"]), default=0)
        for k, r in enumerate(added):
            bs["runs"].append({**r, "order": n0 + k + 1, "from_supplement": True})
        print(f"merge: N = {key[0]}, ν = {key[1]}, e = {key[2]}: dropped "
              f"{[(r['code'], r['level'], r['seed']) for r in dropped]}, added "
              f"{[(r['code'], r['level'], r['seed']) for r in added]}")
    h = base["header"]
    h["command"] = f"{h['command'].strip()}; then {supp['header']['command'].strip()} {args.note}"
    h["load_end"] = supp["header"]["load_end"]
    h["wall_s"] = round(h.get("wall_s", 0) + supp["header"]["wall_s"], 1)
    h["complete"] = True
    h["supplement"] = supp["header"]
    if "lammps" in codes:
        h["settings"]["kn"] = sorted(set(h["settings"]["kn"]) | set(supp["header"]["settings"]["kn"]))
    # a supplement of more seeds: the page names every seed it averages
    h["settings"]["seeds"] = sorted(set(h["settings"]["seeds"]) | set(supp["header"]["settings"]["seeds"]))
    json.dump(base, open(args.out, "w"), indent=1)


if __name__ == "__main__":
    main()
