"""The mutation score per module from mutmut's results in mutants/ (`make mutants` prints it).

Usage: python benchmarks/mutation_scores.py [MODULE ...] [--survivors]

Per module: the mutants mutmut made, how many it judged (a run stopped at its time bound leaves
the rest unjudged), killed (a test failed, or timed out: an endless loop is caught too),
survived (every test passed, or no test reached the function) and the score, killed over judged.
`--survivors` lists the surviving mutants by name (`mutmut show NAME` shows the change).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

KILLED = {1, 3, 36, 24, -24, 152, 255, 37}
"""mutmut's exit codes of a killed mutant: a failing test, pytest's internal error, a timeout,
a type check. Any other (a worker stopped by a signal: the run was interrupted) is not judged."""
SURVIVED = {0, 5, 33}
"""Every test passed, or no test covers the function."""


def scores(root: Path, modules: list[str]) -> list[tuple[str, int, int, int, list[str]]]:
    out = []
    for module in modules:
        exits: dict[str, int | None] = {}
        for meta in sorted(root.glob(module.replace(".", "/") + "*.meta")) + sorted(
            root.glob(module.replace(".", "/") + "/**/*.meta")
        ):
            exits.update(json.loads(meta.read_text())["exit_code_by_key"])
        judged = {k: v for k, v in exits.items() if v in KILLED | SURVIVED}
        killed = sum(1 for v in judged.values() if v in KILLED)
        survivors = sorted(k for k, v in judged.items() if v in SURVIVED)
        out.append((module, len(exits), len(judged), killed, survivors))
    return out


def main(argv: list[str]) -> int:
    show = "--survivors" in argv
    modules = [a for a in argv if not a.startswith("--")]
    print(f"{'module':<36} {'mutants':>7} {'judged':>6} {'killed':>6} {'survived':>8} {'score':>6}")
    for module, total, judged, killed, survivors in scores(Path("mutants"), modules):
        score = f"{100.0 * killed / judged:5.1f}%" if judged else "–"
        print(f"{module:<36} {total:>7} {judged:>6} {killed:>6} {len(survivors):>8} {score:>6}")
        if show:
            for name in survivors:
                print(f"    {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
