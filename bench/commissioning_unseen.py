"""Issue 20's goals on units nothing was tuned on: ``commissioning_quality`` on the families
drawn with other seeds (3, 7 and 11; RESULTS.md's own family is seed 0), the named plants
left out. Every constant of the experiment, the fit, the tuner and the law was chosen
watching family seed 0 and the named plants; these 60 units are what a lab's own bench is
to them.

    .venv/bin/python bench/commissioning_unseen.py [--seeds 10] [--jobs 2]
"""

from __future__ import annotations

import argparse

import commissioning_quality

import _common  # noqa: F401  (the packages on the path)

#: the family seeds drawn here (seed 0 is commissioning_quality's own)
FAMILY_SEEDS = (3, 7, 11)


def run(quick: bool = False, seeds: int | None = None, jobs: int = 2) -> dict:
    family, seeds = (4, 3) if quick else (20, seeds or 10)
    parts = [commissioning_quality.run(family=family, seeds=seeds, jobs=jobs, family_seed=s,
                                       named=False) for s in FAMILY_SEEDS]
    rows = [r for part in parts for r in part["rows"]]
    met = sum(sum(1 for v in r["met"] if v >= 0.9 * seeds) for r in rows if "error" not in r)
    lines = [f"{len(rows)} units of family seeds {', '.join(map(str, FAMILY_SEEDS))}: "
             f"{met} of {5 * len(rows)} steps meet the goals in >= 90 % of seeds."]
    for s, part in zip(FAMILY_SEEDS, parts):
        lines += ["", f"### Family seed {s}", "", part["markdown"]]
    return {"rows": rows, "markdown": "\n".join(lines)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10, help="noise seeds 1..N (default 10)")
    p.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    args = p.parse_args(argv)
    print(run(seeds=args.seeds, jobs=args.jobs)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
