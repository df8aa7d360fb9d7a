"""Reproduce the paper's two examples, side by side with its Tables 2 and 3 and Figs. 7-10.

Each example runs four times: without its obstacles (the twin every extra length and time is
measured against), with the paper's priority method (``priority``) and with the improved
variants (``priority_predictive``, and ``priority_active``, which also scans its heading into
the sectors no sonar covers and limits its speed to what it has seen). The report
(``report.md``) puts the paper's rows and ours in adjacent columns; the figures are drawn from
the recorded runs, and ``example1.gif`` and ``example2.gif`` animate the paper's method from its run folder.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.planning.avoidance.base import planner_entry
from mecanav.runner import full_summary, run_writers, simulate, write_json, write_outputs
from mecanav.scenario.build import obstacle_free_twin
from mecanav.scenario.config import AvoidanceConfig, Scenario, load_scenario
from mecanav.scenario.validate import build
from mecanav.sim.recording import Recording
from mecanav.viz.animate import animate
from mecanav.viz.report import plot_paths_side_by_side, plot_tracking_side_by_side

VARIANTS = ("priority", "priority_predictive", "priority_active")
"""The faithful method, the earlier improved variant and the improved method, in report order."""
ANIMATED = "priority"
"""The run of each example drawn into ``exampleN.gif``: the paper's method."""


@dataclass(frozen=True)
class PaperExample:
    """What the paper reports for one example (docs/paper_targets.md)."""

    number: int
    title: str
    scenario_file: str
    desired_length_m: float
    desired_time_s: float
    travelled_length_m: float
    travelled_time_s: float
    rows: tuple[tuple[float, float, float, float], ...]
    """Per obstacle: extra length [m], [%], extra time [s], [%]."""


PAPER = (
    PaperExample(1, "Example 1: two moving obstacles, four crossings", "paper_example1.toml", 10.267, 37.17, 11.625,
                 38.0, ((0.368, 3.58, 0.26, 0.70), (0.146, 1.42, 0.103, 0.28), (0.337, 3.28, 0.239, 0.64),
                        (0.279, 2.72, 0.197, 0.53))),
    PaperExample(2, "Example 2: four static obstacles", "paper_example2.toml", 10.98, 38.88, 12.445, 40.0,
                 ((0.189, 1.72, 0.139, 0.36), (0.203, 1.85, 0.149, 0.38), (0.505, 4.60, 0.371, 0.95),
                  (0.626, 5.52, 0.46, 1.18))),
)  # fmt: skip


def packaged_scenario(name: str) -> Path:
    """Path of a scenario file shipped with the package."""
    return Path(str(resources.files("mecanav") / "scenarios" / name))


def with_method(scenario: Scenario, method: str) -> Scenario:
    """The scenario with another avoidance method (default options)."""
    options = build(planner_entry(method).options, {}, "avoidance")
    return dataclasses.replace(scenario, avoidance=AvoidanceConfig(method, options))


@dataclass
class ExampleResult:
    """The runs and summaries of one example."""

    paper: PaperExample
    twin: Recording
    twin_summary: dict[str, Any]
    runs: dict[str, Recording]
    summaries: dict[str, dict[str, Any]]


def with_fixed_extent(scenario: Scenario) -> Scenario:
    """The scenario with its tracker assuming the one obstacle radius of the paper
    (``extent = "fixed"``, where the tracker has that option): the tables reproduce the
    paper's perception, whatever size estimate the tracker's default makes."""
    perception = scenario.perception
    if not hasattr(perception.options, "extent"):
        return scenario
    options = dataclasses.replace(perception.options, extent="fixed")
    return dataclasses.replace(
        scenario, perception=dataclasses.replace(perception, options=options)
    )


def run_example(paper: PaperExample) -> ExampleResult:
    """Run one example: its obstacle-free twin and both variants."""
    base = with_fixed_extent(load_scenario(packaged_scenario(paper.scenario_file)))
    twin = simulate(obstacle_free_twin(base))
    runs, summaries = {}, {}
    for method in VARIANTS:
        rec = simulate(with_method(base, method))
        runs[method] = rec
        summaries[method] = full_summary(rec, twin)
    return ExampleResult(paper, twin, full_summary(twin, None), runs, summaries)


def _pct(value: float | None, pct: float | None, unit: str) -> str:
    if value is None:
        return "—"
    if abs(value) < 5e-4:  # no "-0.000" for a float that is zero but for rounding
        value, pct = 0.0, 0.0
    return f"{value:.3f} {unit} ({pct:.2f} %)"


def encounter_rows(result: ExampleResult) -> list[list[str]]:
    """Rows of Table 2/3: the paper's encounters beside ours, in order of time."""
    ours = {m: result.summaries[m]["encounters"] for m in VARIANTS}
    n = max(len(result.paper.rows), *(len(e) for e in ours.values()))
    rows = []
    for i in range(n):
        p = result.paper.rows[i] if i < len(result.paper.rows) else None
        row = [str(i + 1), _pct(p[0], p[1], "m") if p else "—"]
        row += [_encounter_cell(ours[m], i, "length") for m in VARIANTS]
        row += [_pct(p[2], p[3], "s") if p else "—"]
        row += [_encounter_cell(ours[m], i, "time") for m in VARIANTS]
        rows.append(row)
    return rows


def _encounter_cell(encounters: list[dict[str, Any]], i: int, what: str) -> str:
    if i >= len(encounters):
        return "—"
    e = encounters[i]
    unit = "m" if what == "length" else "s"
    cell = _pct(
        e[f"extra_{what}_m" if what == "length" else "extra_time_s"], e[f"extra_{what}_pct"], unit
    )
    return f"{cell} [obst. {e['obstacle']}]"


ENCOUNTER_HEADER = [
    "#", "paper Δlength", "priority Δlength", "predictive Δlength", "active Δlength", "paper Δtime",
    "priority Δtime", "predictive Δtime", "active Δtime",
]  # fmt: skip


def total_rows(result: ExampleResult) -> list[list[str]]:
    """Totals: desired and travelled length and time, collisions, clearances."""
    p, twin = result.paper, result.twin_summary
    s = [result.summaries[m] for m in VARIANTS]

    def each(fmt: str, key: str) -> list[str]:
        return [fmt.format(x[key]) if x[key] is not None else "—" for x in s]

    min_centre = [f"{x['min_clearance_m'] + _radii(result):.3f} m" for x in s]
    k = len(VARIANTS)
    return [
        ["desired path length", f"{p.desired_length_m:.3f} m", *[f"{twin['reference_length_m']:.3f} m"] * k],
        ["time without obstacles", f"{p.desired_time_s:.2f} s", *[f"{twin['duration_s']:.2f} s"] * k],
        ["length travelled without obstacles", f"{p.desired_length_m:.3f} m", *[f"{twin['path_length_m']:.3f} m"] * k],
        ["length travelled with obstacles", f"{p.travelled_length_m:.3f} m", *each("{:.3f} m", "path_length_m")],
        ["time with obstacles", f"{p.travelled_time_s:.2f} s", *each("{:.2f} s", "duration_s")],
        ["total extra length", f"{p.travelled_length_m - p.desired_length_m:.3f} m",
         *each("{:.3f} m", "extra_length_m")],
        ["total extra time", f"{p.travelled_time_s - p.desired_time_s:.2f} s", *each("{:.2f} s", "extra_time_s")],
        ["encounters", str(len(p.rows)), *[str(len(x["encounters"])) for x in s]],
        ["collisions (contact episodes)", "0", *each("{}", "collisions")],
        ["min centre distance (target ≥ 0.5 m)", "> 0.5 m", *min_centre],
        ["min edge-to-edge clearance", "—", *each("{:.3f} m", "min_clearance_m")],
        ["goal reached", "yes", *["yes" if x["reached_goal"] else "no" for x in s]],
        ["time stopped", "—", *[f"{x['mode_time_s'].get('stopped', 0.0):.2f} s" for x in s]],
    ]  # fmt: skip


TOTAL_HEADER = ["", "paper", "priority", "priority_predictive", "priority_active"]


def _radii(result: ExampleResult) -> float:
    rec = result.runs[VARIANTS[0]]
    return float(rec.meta["robot_radius_m"] + np.asarray(rec.meta["obstacle_radius_m"])[0].max())


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def report_markdown(results: list[ExampleResult], figures: dict[int, tuple[str, str]]) -> str:
    """The whole report."""
    parts = [
        "# mecanav reproduction of the paper's two examples",
        "",
        "Generated by `mecanav reproduce`. The paper's figures are not in its text, so the path shapes"
        " and obstacle layouts are ours, built to the paper's lengths and durations (see"
        " `scenarios/paper_example1.toml` and `paper_example2.toml`). *priority* is the paper's"
        " Table 1 method as published; *priority_predictive* is the earlier improved variant (trigger"
        " on predicted closest approach, directions in 22.5° steps, standing clear of raw sonar"
        " echoes, backing off from an obstacle first seen close ahead); *priority_active* is the"
        " improved method: priority_predictive that also turns its heading into the sectors no"
        " sonar covers and drives no faster than the free space it has verified ahead allows."
        " An encounter is a window of non-tracking modes, attributed to the obstacle nearest to"
        " the robot in it; extra length and time are measured against the obstacle-free run of the same path.",
    ]
    table_no = {1: 2, 2: 3}
    for r in results:
        n = r.paper.number
        err_fig, path_fig = figures[n]
        parts += [
            "", f"## {r.paper.title}", "",
            f"### Table {table_no[n]}: path length and time increase per encounter", "",
            markdown_table(ENCOUNTER_HEADER, encounter_rows(r)), "",
            "### Totals", "", markdown_table(TOTAL_HEADER, total_rows(r)), "",
            f"![tracking error]({err_fig})", "", f"![paths]({path_fig})",
        ]  # fmt: skip
    return "\n".join(parts) + "\n"


def reproduce(out_dir: Path) -> tuple[list[ExampleResult], list[Path]]:
    """Run both examples and write the report, figures and every run's files into ``out_dir``."""
    results = [run_example(p) for p in PAPER]
    fig_names = {1: ("fig7_example1_tracking_error.png", "fig8_example1_paths.png"),
                 2: ("fig9_example2_tracking_error.png", "fig10_example2_paths.png")}  # fmt: skip
    writers = []
    for r in results:
        n = r.paper.number
        runs = {"free": r.twin, **r.runs}
        err_name, path_name = fig_names[n]
        writers.append(
            lambda d, runs=runs, n=n, f=err_name: plot_tracking_side_by_side(
                {k: v for k, v in runs.items() if k != "free"},
                d / f,
                f"Example {n}: tracking error",
            )
        )
        writers.append(
            lambda d, runs=runs, n=n, f=path_name: plot_paths_side_by_side(
                runs, d / f, f"Example {n}: desired, actual and obstacle paths"
            )
        )
        writers += _run_folder(f"example{n}/free", r.twin, r.twin_summary, f"example{n}_free")
        for m in VARIANTS:
            writers += _run_folder(f"example{n}/{m}", r.runs[m], r.summaries[m], f"example{n}_{m}")
    for r in results:  # drawn from the run folders just written, as `mecanav animate` would
        n = r.paper.number
        writers.append(lambda d, n=n: animate(d / f"example{n}" / ANIMATED, d / f"example{n}.gif"))
    writers.append(lambda d: (d / "report.md").write_text(report_markdown(results, fig_names)))
    writers.append(lambda d: write_json(d / "reproduce.json", _json(results)))
    return results, write_outputs(out_dir, writers)


def _run_folder(sub: str, rec: Recording, summary: dict[str, Any], name: str) -> list:
    def nest(writer):
        def inner(d: Path):
            (d / sub).mkdir(parents=True, exist_ok=True)
            return writer(d / sub)

        return inner

    return [nest(w) for w in run_writers(rec, summary, name)]


def _json(results: list[ExampleResult]) -> dict[str, Any]:
    return {
        f"example{r.paper.number}": {"paper": dataclasses.asdict(r.paper), "free": r.twin_summary,
                                     **{m: r.summaries[m] for m in VARIANTS}}
        for r in results
    }  # fmt: skip
