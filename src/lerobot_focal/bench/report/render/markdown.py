"""results.md of a benchmark from its collected results (`collect`) and their analysis (`analyse`), with
the plots beside it.

results.md: the paper's rows over training seeds (protocol v2), the per-run phase tables (paper Tables
2-4 and 5-6), the rollout curve, efficiency (Table 7), the held-out learning curves and the attention
episodes (Fig. 5), then what has not finished or failed. The tables come from `tables` and
`protocol_tables`, the plots from `plots`; nothing here reads a work dir or computes a statistic.
"""

import json
from collections import Counter
from pathlib import Path

from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import ABLATIONS, DEFAULT_SEED, BenchPreset, RunId, contender_of
from lerobot_focal.bench.provenance import machine_description
from lerobot_focal.bench.report.analyse.analysis import Analysis
from lerobot_focal.bench.report.analyse.curves import RolloutCurves
from lerobot_focal.bench.report.analyse.per_run import rival_pairings
from lerobot_focal.bench.report.analyse.rates import ALPHA
from lerobot_focal.bench.report.collect.collected import Collected
from lerobot_focal.bench.report.render.plots import (
    plot_attention,
    plot_cells,
    plot_learning_curves,
    plot_phase_success,
    plot_robustness,
    plot_rollout_curve,
    plot_severity,
)
from lerobot_focal.bench.report.render.protocol_tables import (
    cells_table,
    registered_comparisons_table,
    severity_table,
)
from lerobot_focal.bench.report.render.record import episodes, incomplete_records, results_json, stage_seconds
from lerobot_focal.bench.report.render.tables import (
    TASK_LABELS,
    attention_table,
    efficiency_table,
    offline_table,
    phase_table,
    rollout_curve_table,
    run_comparisons_table,
    seed_table,
    shift_table,
)
from lerobot_focal.bench.workdir import FRAME_STRIDE


def claim_line(preset: BenchPreset) -> str:
    """Which claim the tables make: learning speed at the declared budget; final success is measured at
    the convergence budget, when the preset declares one."""
    line = (
        f"**Claim: learning speed.** Every rate is success at the declared budget of {preset.steps} "
        "training steps (and the checkpoints just before it), the same for every policy: a policy that "
        "learns more slowly is judged before it has finished learning."
    )
    if preset.convergence_steps is None:
        return line + " This preset declares no convergence budget, so it makes no claim on final success."
    return line + (
        f" Final success is a second claim, at the convergence budget of {preset.convergence_steps} steps "
        "that the preset declares beside it; these tables do not make it."
    )


def protocol_section(protocol: dict, out: Path, task_labels: dict[str, str], claim: str = "") -> list[str]:
    """The Markdown lines of the protocol section, and its plots written to `out`; `claim` says which
    claim its tables make (`claim_line`)."""
    md = [
        "## The paper's rows: rates over training seeds (protocol v2)",
        "",
        *([claim, ""] if claim else []),
        "A policy's rate is the mean over its training seeds of each seed's rate, all its evaluated "
        "checkpoints pooled; in brackets the 95% interval of a hierarchical bootstrap (seeds, then episodes "
        "within them). A comparison pairs the seeds both policies have; the training seed is the "
        "replicate: the difference in points is the mean of the per-seed differences, with its 95% t "
        "interval and the paired t-test's p. The pre-registered comparisons are Holm-adjusted together, "
        f"and at Holm p < {ALPHA} a row gets *the paper's direction and size* (the paper's difference "
        "inside our interval), *the paper's direction only* (outside it) or *the opposite direction*; "
        "otherwise, or with fewer than 2 seeds, too few episodes or no variance, *the data cannot tell*. "
        "The last column counts episodes as replicates (Cochran-Mantel-Haenszel stratified by seed, "
        "Holm-adjusted in brackets): a second view, never the verdict. Every other number is exploratory.",
        "",
    ]
    for task, parts in protocol.items():
        label = task_labels.get(task, task)
        primary = [c for c in parts["cells"] if c["primary"]]
        secondary = [c for c in parts["cells"] if not c["primary"]]
        if parts["comparisons"]:
            md += [
                f"### {label}: pre-registered comparisons",
                "",
                registered_comparisons_table(parts["comparisons"]),
            ]
        if primary:
            md += [
                f"### {label}: primary cells (each run in its training scene)",
                "",
                cells_table(primary, task),
            ]
            name = f"protocol_{task}.png"
            plot_cells(primary, task, out / name, f"{label}: primary cells")
            md += [f"![primary cells]({name})", ""]
        if secondary:
            md += [
                f"### {label}: robustness of normal-trained runs (secondary cells, exploratory)",
                "",
                cells_table(secondary, task),
            ]
            name = f"robustness_{task}.png"
            plot_robustness([c for c in parts["cells"] if c["train_scene"] == "normal"], task, out / name)
            md += [f"![robustness]({name})", ""]
        if parts.get("robustness"):
            md += [
                f"### {label}: success against severity (normal-trained runs, budget checkpoint, exploratory)",
                "",
                "Severity 0 is the normal scene, 1 the scene as named (`--env.severity`); the same episodes' "
                "seeds at every point.",
                "",
                severity_table(parts["robustness"], task),
            ]
            name = f"severity_{task}.png"
            plot_severity(parts["robustness"], task, out / name)
            md += [f"![success against severity]({name})", ""]
    return md


def rollout_curve_section(rollout: RolloutCurves, preset: BenchPreset, out: Path) -> list[str]:
    """results.md's budget section from the analysed rollout curves (`analyse_rollout_curves`): the curve
    contender's curve and target step, each other curve with Fisher p against its rival, the curves
    pooled over training seeds, and rollout_curve.png."""
    curves = rollout.curves
    compared = {p: c for p, c in curves.items() if p != rollout.contender}
    curve = curves.get(rollout.contender, {})
    md = [
        "## The rollout curve (a diagnostic)",
        "",
        f"The budget is the preset's, declared before its runs: every contender trains for {preset.steps} "
        f"steps and is evaluated there. The curve is a diagnostic of learning speed, not a budget rule: "
        f"LeRobot `{rollout.contender}` trained on normal-scene demos, its checkpoint at each "
        f"step rolled out in {preset.rollout_curve_episodes} normal-scene episodes (seeds from 100000); the "
        f"table names the smallest step at which it transfers in at least "
        f"{100 * preset.rollout_curve_target:.0f}% of them, or the best step if none does.",
        "",
        rollout_curve_table(curve, preset, target_step=rollout.target_step),
    ]
    for other, points in compared.items():
        rival = rollout.rivals[other]
        against = f"; Fisher p against `{rival}`" if rival in curves else f" (`{rival}` has no curve here)"
        md += [
            f"`{other}` ({_run_title(other)}) trained on the same demos, its checkpoints at "
            f"the same steps up to the budget, the same episodes{against}:",
            "",
            rollout_curve_table(points, preset, tests=rollout.tests[other], against_label=rival),
        ]
    for policy, points in rollout.pooled.items():
        rival = rollout.rivals[policy]
        tests = rollout.pooled_tests[policy]
        seeds = next(iter(points.values()))[0]["seeds"]
        md += [
            f"`{policy}` pooled over its {seeds} training seeds (the episodes of every seed added up at "
            "the steps all of them reached; a rate over seeds and episodes alike)"
            + (f", Fisher p against `{rival}` pooled likewise:" if tests else ":"),
            "",
            rollout_curve_table(points, preset, tests=tests, against_label=f"{rival}, pooled"),
        ]
    if curve:
        plot_rollout_curve(
            curve,
            preset.rollout_curve_target,
            out / "rollout_curve.png",
            policy=rollout.contender,
            compared={c: p for c, p in compared.items() if p.keys() <= curve.keys()},
        )
        md += ["![rollout curve](rollout_curve.png)", ""]
    return md


def _run_title(label: str) -> str:
    """A run's contender as the paper names it, and its training seed when not the default one."""
    run = RunId.parse(label)
    title = get_contender(run.contender).paper_row
    return title if run.seed == DEFAULT_SEED else f"{title}, training seed {run.seed}"


def _provenance_lines(provenance: dict[str, dict | None], notes: list[str]) -> list[str]:
    """The report's provenance lines: the demos and preset the work dir's runs share, or what differs,
    and always the machines, precisions and commits that trained the runs (from their own records)."""
    known = [r for r in provenance.values() if r is not None]
    if not known:
        return []
    trained = Counter(
        (
            r.get("machine") or "machine not recorded",
            r.get("precision") or "precision not recorded",
            r.get("commit") or "commit not recorded",
        )
        for r in known
    )
    trained_line = "- trained by: " + "; ".join(
        f"{machine}, {precision}, commit `{commit}` ({n} run(s))"
        for (machine, precision, commit), n in sorted(trained.items())
    )
    if notes:
        return [*(f"- **mixed provenance**, marked as asked: {note}" for note in notes), trained_line]
    first = known[0]
    return [
        f"- provenance of the {len(known)} trained run(s): demo fingerprint `{first['demo_fingerprint']}`, "
        f"preset hash `{first['preset_hash']}`, "
        f"lerobot {first['versions'].get('lerobot')}, torch {first['versions'].get('torch')}, "
        f"mujoco {first['versions'].get('mujoco')}",
        trained_line,
    ]


def results_markdown(
    preset: BenchPreset, results: Collected, analysis: Analysis, out: Path, *, command: str
) -> str:
    """results.md's text; its plots are written to `out`."""
    md = _header(preset, results, analysis, command)
    md += protocol_section(analysis.protocol, out, TASK_LABELS, claim_line(preset))
    md += _attempts_section(preset, analysis)
    md += _per_run_sections(preset, results, analysis, out)
    md += _heldout_section(preset, results, analysis, out)
    md += _attention_section(results.measurements.get("attention", []), out)
    md += _records_section(results)
    md += _unfinished_section(results)
    return "\n".join(md)


def _header(preset: BenchPreset, results: Collected, analysis: Analysis, command: str) -> list[str]:
    """The title, the command, the machine, provenance, stage time, what came from included reports and
    the preset's data and budget."""
    wall_s = stage_seconds(results.status)
    return [
        f"# Benchmark `{preset.name}`",
        "",
        f"{preset.description}.",
        "",
        f"- command: `{command}`",
        f"- report written on: {machine_description()} (the machines that trained the runs: below)",
        *_provenance_lines(results.provenance, analysis.provenance_differences),
        f"- stage time (sum of all stages, across invocations): {wall_s / 60:.1f} min",
        *(
            f"- {n} finished stage(s) taken from `{path}` (an earlier run of this preset in another work dir)"
            for path, n in results.from_reports.items()
        ),
        *(
            f"- run(s) taken whole from `{path}`: {', '.join(f'`{label}`' for label in sorted(labels))}"
            for report in results.included
            if (labels := results.taken_from.get(path := report["path"]))
        ),
        f"- data: {preset.num_demos} scripted demos per task and training scene, {preset.height}x{preset.width} top "
        f"camera RGB-D; {preset.steps} training steps at batch {preset.batch_size} for every contender; "
        f"{preset.eval_episodes} evaluation episodes per cell (seeds from 100000), episodes of "
        f"{preset.episode_length} steps",
        "",
    ]


def _per_run_sections(preset: BenchPreset, results: Collected, analysis: Analysis, out: Path) -> list[str]:
    """One row per run and scene (paper Tables 2-4), the exploratory per-run comparisons, the rollout
    curve, the ablations (Tables 5-6), efficiency (Table 7) and phase_success.png."""
    rows = analysis.rows
    md = [
        "## Phase success per run and scene (paper Tables 2-4)",
        "",
        "One row per run (a contender trained with one seed): `contender` (trained on normal-scene demos) "
        "or `contender@scene` (trained on that scene's demos, as in the paper's Table 3), `~seed<N>` for a "
        "seed other than the first; its evaluated checkpoints pooled. Cells: success % [95% Wilson "
        "interval over that run's episodes].",
        "",
        phase_table(rows) if rows else "_No evaluation finished._\n",
    ]
    if cells := analysis.run_comparisons:
        md += [
            "## Per run, cell by cell (exploratory)",
            "",
            "Uncorrected tests of one training run against one other, so not verdicts (those are the "
            "pre-registered comparisons above, over seeds). Each run against the rivals its contender "
            "names ("
            + "; ".join(
                f"`{name}`: " + ", ".join(f"`{r}`" for r in rivals)
                for name, rivals in rival_pairings().items()
            )
            + ").",
            "",
            "Same training demonstrations (`x` against `act`, `x@scene` against `act@scene`), same "
            "evaluation scene and seeds. Two-sided Fisher exact test per phase; a phase is called different "
            f"at p < {ALPHA}.",
            "",
            run_comparisons_table(cells),
        ]
    if preset.rollout_curve_steps:
        md += rollout_curve_section(analysis.rollout, preset, out)
    ablation_rows = [r for r in rows if contender_of(r["policy"]) in ABLATIONS]
    if len({contender_of(r["policy"]) for r in ablation_rows}) > 1:
        md += ["## Ablations (paper Tables 5-6)", "", phase_table(ablation_rows)]
    md += [
        "## Efficiency (paper Table 7)",
        "",
        "Measured in this run on the trained checkpoints, CPU, at the benchmark's image size.",
        "",
        efficiency_table(results.measurements.get("cost", {})),
    ]
    if rows:
        plot_phase_success(rows, out / "phase_success.png")
        md += ["![phase success](phase_success.png)", ""]
    return md


def _heldout_section(preset: BenchPreset, results: Collected, analysis: Analysis, out: Path) -> list[str]:
    """The held-out action error of every run, in its training scene, in the other scenes and pooled over
    training seeds, per task; learning_curves.png."""
    offline = results.offline
    md = [
        "## Held-out action error (learning curves)",
        "",
        f"Normalised action L1 (training stats; mean over non-padded chunk entries, z = 0) of every saved "
        f"checkpoint on {preset.heldout_demos} held-out demos per task and training scene (seeds from "
        f"{preset.heldout_seed}, never trained on), every {FRAME_STRIDE}th frame"
        + (f" ({preset.offline_frames} of them, spread evenly)" if preset.offline_frames else "")
        + ". Depth blanked: every depth pixel set to no measurement; a ratio above 1 means the actions "
        "depend on depth. RGB blanked: every colour frame black; a ratio near 1 means the policy does "
        "not read its colour camera (its L1 can still be low: the proprioception continues a "
        "demonstration, but cannot find the object; rollouts show it).",
        "",
    ]
    for task in offline if len(preset.tasks) > 1 else list(offline)[:1]:
        if len(preset.tasks) > 1:
            md += [f"### {task}", ""]
        md.append(offline_table(offline[task]))
        if shifted := shift_table(offline[task], results.offline_shift.get(task, {})):
            md += [
                "In other scenes: the same held-out demonstrations re-recorded in each evaluation scene "
                "(same seeds, so the same trajectories and depth; only the light and colours change), "
                "scored at checkpoints every "
                f"{preset.shifted_heldout_every} steps; in brackets the ratio to the training scene's "
                "error at that step. A cheap signal of robustness to perception deficiency, to be "
                "confirmed by the rollouts.",
                "",
                shifted,
            ]
        if seeds := seed_table(analysis.offline_seeds.get(task, {})):
            md += [
                "Runs that differ only in training seed (`<run>~seed<N>` under `<run>`), pooled: mean "
                "[min, max] over seeds, and against LeRobot ACT the ratio of the means [range over every "
                "pairing of one seed of each]. A single-seed ratio inside that range says nothing the seeds "
                "do not.",
                "",
                seeds,
            ]
    if not offline:
        md.append(offline_table({}))
    else:
        plot_learning_curves(offline, out / "learning_curves.png")
        md += ["![learning curves](learning_curves.png)", ""]
    return md


def _attention_section(episodes: list[dict], out: Path) -> list[str]:
    """The modality attention episodes (paper Fig. 5) and attention_share.png; nothing without episodes."""
    if not episodes:
        return []
    plot_attention(episodes, out / "attention_share.png")
    return [
        "## Modality attention over an episode (paper Fig. 5)",
        "",
        "focal_cvae trained on normal-scene demos, queried every step, in a successful and a failed "
        "episode per scene (the first of each among the evaluation seeds; a scene where every seed "
        "tried ended one way shows that one); share of the decoder's "
        "cross-attention on depth vs RGB tokens, averaged over heads, layers and action queries. "
        "Inactive saliency rows are exactly uniform, so the share over active rows is also given, "
        "and the uniform share (depth tokens / visual tokens) is the level that means no preference.",
        "",
        attention_table(episodes),
        "![attention share](attention_share.png)",
        "",
    ]


def _attempts_section(preset: BenchPreset, analysis: Analysis) -> list[str]:
    """Every earlier attempt of a run trained again, and the pre-registered rows it touches computed with
    it in place of the attempt the analysis uses (the preset's `attempt_rule`)."""
    if not analysis.attempts:
        return []
    md = [
        "## Every attempt",
        "",
        f"Runs trained more than once. The pre-registered analysis above uses the {preset.attempt_rule} "
        "attempt of each, a rule declared before the campaign; the earlier attempts, and the rows with "
        "them in its place, are shown here.",
        "",
        "| run | attempt | status | rolled out in | checkpoints | episodes | phases reached | source |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a in analysis.attempts:
        phases = ", ".join(f"{name} {n}" for name, n in a["phases"].items())
        md.append(
            f"| {a['run']} | {a['attempt']} | {a['status']} | {a['scene']} | "
            f"{', '.join(map(str, a['checkpoints']))} | {a['episodes']} | {phases} | {a['source']} |"
        )
    for task, entries in analysis.attempt_comparisons.items():
        md += [
            "",
            f"{TASK_LABELS.get(task, task)}, the rows with the earlier attempt in place (exploratory, no "
            "Holm step):",
            "",
            registered_comparisons_table(entries).rstrip("\n"),
        ]
    return [*md, ""]


def _records_section(results: Collected) -> list[str]:
    """Which runs' episode records are complete (checkpoint, environment seed and highest reward of
    every episode), and what the others lack: they are reported as they are, never rebuilt."""
    lacking = incomplete_records(episodes(results))
    runs = sorted({label for label, _, _ in results.rewards})
    if not runs:
        return []
    md = ["## Episode records", ""]
    complete = [r for r in runs if r not in lacking]
    md.append(
        f"{len(complete)} of {len(runs)} run(s) have complete records: every episode's checkpoint, "
        'environment seed and highest reward (its phases follow from it), in results.json\'s "episodes".'
    )
    if lacking:
        md += ["", "| run | its records lack |", "|---|---|"]
        names = {"checkpoints": "each episode's checkpoint", "env_seeds": "each episode's environment seed"}
        md += [
            f"| {label} | {', '.join(names.get(f, f) for f in fields)} |" for label, fields in lacking.items()
        ]
    return [*md, ""]


def _unfinished_section(results: Collected) -> list[str]:
    """The stages still pending, and those that failed or were skipped."""
    md = []
    failed = {n: s for n, s in results.status.items() if s.get("status") in ("failed", "skipped")}
    if pending := results.pending:
        md += [
            "## Not finished yet",
            "",
            f"{len(pending)} stage(s) have not run yet; started again, the command continues with them:",
            "",
        ]
        md += [f"- {name}" for name in pending]
        md.append("")
    if failed:
        md += ["## Failed or skipped stages", "", "| stage | status | log / reason |", "|---|---|---|"]
        md += [f"| {n} | {s['status']} | {s.get('log') or s.get('reason', '')} |" for n, s in failed.items()]
        md.append("")
    return md


def render_report(
    preset: BenchPreset, results: Collected, analysis: Analysis, out: Path, *, command: str
) -> Path:
    """Write results.md, its plots and results.json to `out` (created if missing); returns the Markdown path."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.md"
    path.write_text(results_markdown(preset, results, analysis, out, command=command))
    (out / "results.json").write_text(
        json.dumps(results_json(preset, results, analysis, command=command), indent=2)
    )
    return path
