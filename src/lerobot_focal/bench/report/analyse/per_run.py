"""Exploratory per-run comparisons: each run against the rivals its contender names (`Contender.rivals`),
trained on the same demonstrations and rolled out in the same scene, with a two-sided Fisher exact test
per phase. Uncorrected tests of one training against one other, so never verdicts (those are the
pre-registered comparisons over seeds, `protocol`).
"""

from lerobot_focal.bench.contenders import known_contenders
from lerobot_focal.bench.presets import contender_of, same_demos_label
from lerobot_focal.bench.report.analyse.rates import ALPHA, fisher_p
from lerobot_focal.envs.phases import TASKS, phase_names


def compare_cells(rows: list[dict], contender: str, rivals: tuple[str, ...]) -> list[dict]:
    """`contender` against each rival trained on the same demonstrations (same `@scene` tag), in every
    evaluation scene both were run in: per task and phase, both rates, the Fisher p-value and whether it is
    called a difference (p < ALPHA)."""
    by_key = {(r["policy"], r["scene"]): r for r in rows}
    cells = []
    for row in rows:
        if contender_of(row["policy"]) != contender:
            continue
        for rival in rivals:
            rival_label = same_demos_label(rival, row["policy"])
            other = by_key.get((rival_label, row["scene"]))
            if other is None:
                continue
            for task in TASKS:
                mine, theirs = row["tasks"].get(task), other["tasks"].get(task)
                if mine is None or theirs is None:
                    continue
                phases = {
                    name: {
                        "contender": mine[name]["percent"],
                        "rival": theirs[name]["percent"],
                        "p": (p := fisher_p(mine[name], theirs[name])),
                        "differs": p < ALPHA,
                    }
                    for name in phase_names(task)
                }
                cells.append(
                    {
                        "contender": row["policy"],
                        "rival": rival_label,
                        "scene": row["scene"],
                        "task": task,
                        "episodes": (
                            next(iter(mine.values()))["episodes"],
                            next(iter(theirs.values()))["episodes"],
                        ),
                        "phases": phases,
                    }
                )
    return cells


def rival_pairings() -> dict[str, tuple[str, ...]]:
    """Contender -> the rivals it names (`Contender.rivals`), for every library or pilot contender that names
    some."""
    return {name: c.rivals for name, c in known_contenders().items() if c.rivals}


def compare_with_rivals(rows: list[dict]) -> list[dict]:
    """`compare_cells` for every contender that names its rivals, in `rival_pairings()` order."""
    return [cell for name, rivals in rival_pairings().items() for cell in compare_cells(rows, name, rivals)]
