"""Phase success rates of one run's episodes: counts -> percent with a 95% Wilson interval, the
per-run phase rows (one per run and scene, paper Tables 2-4), and the two-sided Fisher exact test of two
rates. `ALPHA` is the one significance threshold of every test in the reports.
"""

from dataclasses import asdict, dataclass

from lerobot_focal.bench.report.collect.evals import Counts
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS

# p below this is called a difference, in every test of the reports (after Holm's adjustment for the
# pre-registered comparisons); the p-values themselves are always printed.
ALPHA = 0.05


@dataclass(frozen=True)
class PhaseRate:
    """Success rate of one phase: `successes` of `episodes`, in percent, with a 95% Wilson interval."""

    successes: int
    episodes: int
    percent: float
    ci_low: float
    ci_high: float


def wilson_interval(successes: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1] (scipy's `binomtest`).

    Unlike the normal approximation it stays inside [0, 1] and is informative at 0% or 100% with the
    small episode counts of simulated evaluation.
    """
    from scipy.stats import binomtest

    if episodes < 1:
        raise ValueError(f"`episodes` must be positive. Got {episodes!r}.")
    if not 0 <= successes <= episodes:
        raise ValueError(f"`successes` must be in [0, {episodes}]. Got {successes!r}.")
    interval = binomtest(successes, episodes).proportion_ci(confidence_level=confidence, method="wilson")
    return float(interval.low), float(interval.high)


def phase_rate(successes: int, episodes: int) -> PhaseRate:
    low, high = wilson_interval(successes, episodes)
    return PhaseRate(successes, episodes, 100 * successes / episodes, 100 * low, 100 * high)


def rates_of(counts: dict[str, dict[str, int]]) -> dict[str, dict]:
    """{phase: PhaseRate dict} of {phase: {"successes", "episodes"}} (`evals.phase_counts`)."""
    return {name: asdict(phase_rate(c["successes"], c["episodes"])) for name, c in counts.items()}


def phase_rows(counts: Counts) -> list[dict]:
    """Rows (one per policy x scene, sorted) with each task's phase rates, or None where not evaluated,
    from the phase counts of each (policy, task, scene) (`evals.count_phases`)."""
    rows = []
    for policy, scene in sorted({(p, s) for p, _, s in counts}, key=lambda k: (k[0], SCENES.index(k[1]))):
        row = {"policy": policy, "scene": scene, "tasks": {}}
        for task in TASKS:
            found = counts.get((policy, task, scene))
            row["tasks"][task] = rates_of(found) if found else None
        rows.append(row)
    return rows


def fisher_p(a: dict, b: dict) -> float:
    """Two-sided Fisher exact p-value of two PhaseRate dicts (successes of episodes)."""
    from scipy.stats import fisher_exact

    table = [
        [a["successes"], a["episodes"] - a["successes"]],
        [b["successes"], b["episodes"] - b["successes"]],
    ]
    return float(fisher_exact(table, alternative="two-sided").pvalue)
