"""What the stages of batch results did: the joint stage's acceptance and budget, stage seconds, held parts.

    python benchmarks/stage_stats.py RESULTS [RESULTS ...] [--held DATASET OTHER]

For each results folder of ``sqfit batch``, from the result files alone:
how many fits ran the joint stage, how many of those its acceptance rule
kept, how many ended at their budget (scipy's "maximum number of function
evaluations" message), the median seconds of the object and joint stages,
and how many fits the parts' evidence gate held (``part_evidence_min``;
``stages["object"]["part_evidence"]``).  The seconds are those of the
batch as it ran: compare folders only when their batches ran alike.

With ``--held DATASET OTHER``, the scenes whose parts the gate held in the
first folder are listed with their agreement and their mean part-state
error (as ``benchmarks/part_scores.py`` scores it) in that folder and in
``OTHER`` (the same scenes fitted another way, e.g. without the gate).
"""

import argparse

import numpy as np
from part_scores import scores

from sqfit.evaluation.report import read_results

AT_BUDGET = "The maximum number of function evaluations"


def stage_rows(folder):
    """``{id: stages}`` of the successful fits of ``folder``."""
    return {r["id"]: r["data"].get("stages", {}) for r in read_results(folder)
            if r["ok"] and r["data"].get("success")}


def summary(stages):
    """The counts and medians of one folder's ``{id: stages}``."""
    joint = [s["joint"] for s in stages.values() if "joint" in s]
    obj = [s["object"] for s in stages.values() if "object" in s]
    gated = [o["part_evidence"] for o in obj if o.get("part_evidence")]
    median = lambda xs: f"{np.median(xs):.2f}" if xs else ""  # noqa: E731
    return [len(stages), len(joint), sum(bool(j.get("accepted")) for j in joint),
            sum(j.get("message", "").startswith(AT_BUDGET) for j in joint),
            median([o["seconds"] for o in obj]), median([j["seconds"] for j in joint]),
            f"{sum(g['held'] for g in gated)} of {len(gated)}" if gated else ""]


def held(dataset, folder, other, stages):
    """Print the scenes whose parts the gate held in ``folder``."""
    errors = [{k: float(np.mean(v[0])) for k, v in scores(dataset, f)[0].items() if v[0]} for f in (folder, other)]
    rows = sorted((s["object"]["part_evidence"]["agreement"], k) for k, s in stages.items()
                  if s.get("object", {}).get("part_evidence", {}).get("held"))
    print(f"\nparts held in {folder}: scene, agreement, mean part error there / in {other}")
    for a, k in rows:
        print(f"  {k:24s} {a:.3f}  " + " / ".join(f"{e[k]:.1f}" if k in e else "-" for e in errors))
    both = [k for _, k in rows if all(k in e for e in errors)]
    if both:
        print("  mean: " + " / ".join(f"{np.mean([e[k] for k in both]):.1f}" for e in errors))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="+")
    ap.add_argument("--held", nargs=2, metavar=("DATASET", "OTHER"), help="list the first folder's held scenes")
    args = ap.parse_args()
    print("| results | fits | joint ran | accepted | at budget | object s (median) | joint s (median) | parts held |\n"
          "|---|---|---|---|---|---|---|---|")
    rows = {f: stage_rows(f) for f in args.results}
    for f, stages in rows.items():
        print(f"| {f} | " + " | ".join(str(x) for x in summary(stages)) + " |")
    if args.held:
        held(args.held[0], args.results[0], args.held[1], rows[args.results[0]])


if __name__ == "__main__":
    main()
