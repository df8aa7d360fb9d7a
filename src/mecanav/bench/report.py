"""The benchmark report: report.md and its figures, drawn from the store alone.

For every family (and, if a store holds several option sets of one family, for each set) a
table with one row per method × tracker: success, collision and timeout rates with 95 % Wilson
intervals, mean ± 95 % t interval of the time to goal and of the path length ratio (over the
successful episodes), percentiles of the minimum clearance and the mean danger time; split into
all episodes, episodes whose fastest obstacle is slower than the robot, and faster. A headline
table gives every family's success rate side by side. The metrics are defined in
docs/benchmark.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mecanav.bench.config import BenchError
from mecanav.bench.stats import mean_ci, percentiles, wilson
from mecanav.bench.store import FILENAME, GROUP_COLUMNS, Store, StoreError

SPLITS: tuple[tuple[str, Callable[[dict[str, Any]], bool]], ...] = (
    ("all episodes", lambda r: True),
    ("fastest obstacle slower than the robot", lambda r: not r["faster_than_robot"]),
    ("fastest obstacle faster than the robot", lambda r: bool(r["faster_than_robot"])),
)
HEADER = (
    "method", "tracker", "n", "success [95 % CI]", "collision [95 % CI]", "timeout",
    "time to goal [s]", "path length ratio", "min clearance p5 / p50 / p95 [m]", "danger [s]",
)  # fmt: skip


def _rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return "—" if n == 0 else f"{100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _mean(values: Sequence[Any], digits: int) -> str:
    mean, half, n = mean_ci(values)
    if n == 0:
        return "—"
    if not math.isfinite(half):
        return f"{mean:.{digits}f} (n = 1)"
    return f"{mean:.{digits}f} ± {half:.{digits}f} (n = {n})"


def _num(value: float, digits: int = 3) -> str:
    if not math.isfinite(value):
        return "—"
    return f"{0.0 if abs(value) < 0.5 * 10**-digits else value:.{digits}f}"


def table_row(method: str, perception: str, rows: Sequence[dict[str, Any]]) -> list[str]:
    """One method × tracker line of a family table."""
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    clear = percentiles([r["min_clearance_m"] for r in rows], (5, 50, 95))
    danger, _, _ = mean_ci([r["danger_time_s"] for r in rows])
    return [
        method,
        perception,
        str(n),
        _rate(len(ok), n),
        _rate(sum(bool(r["collided"]) for r in rows), n),
        _rate(sum(bool(r["timeout"]) for r in rows), n),
        _mean([r["time_to_goal_s"] for r in ok], 2),
        _mean([r["path_length_ratio"] for r in ok], 3),
        " / ".join(_num(c) for c in clear),
        _num(danger, 2),
    ]


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A GitHub-flavoured markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _combos(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str]]:
    return sorted({(r["method"], r["perception"]) for r in rows})


def family_tables(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The split tables of one family's rows."""
    lines: list[str] = []
    for label, keep in SPLITS:
        part = [r for r in rows if keep(r)]
        if not part or (label != SPLITS[0][0] and len(part) == len(rows)):
            continue
        lines += ["", f"**{label}**", ""]
        body = [
            table_row(m, p, [r for r in part if (r["method"], r["perception"]) == (m, p)])
            for m, p in _combos(part)
        ]
        lines += markdown_table(HEADER, body)
    return lines


def headline(groups: dict[tuple[str, str], list[dict[str, Any]]], labels: dict) -> list[str]:
    """Success rate of every method × tracker in every family, and over all of them."""
    all_rows = [r for rows in groups.values() for r in rows]
    header = ["method", "tracker", *(labels[g] for g in groups), "all"]
    body = []
    for m, p in _combos(all_rows):
        cells = [m, p]
        for rows in [*groups.values(), all_rows]:
            sel = [r for r in rows if (r["method"], r["perception"]) == (m, p)]
            k = sum(bool(r["success"]) for r in sel)
            lo, hi = wilson(k, len(sel))
            cells.append(
                "—" if not sel else f"{100 * k / len(sel):.0f} [{100 * lo:.0f}–{100 * hi:.0f}]"
            )
        body.append(cells)
    return markdown_table(header, body)


def _options_line(facts: dict[str, Any]) -> str:
    opts = ", ".join(f"{k} = {_fmt(v)}" for k, v in facts.get("options", {}).items())
    sets = facts.get("set") or {}
    extra = "; ".join(f"{s}.{k} = {_fmt(v)}" for s, t in sets.items() for k, v in t.items())
    return f"Options: {opts}" + (f". Overrides: {extra}" if extra else "")


def _fmt(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def write_report(out_dir: Path) -> list[Path]:
    """Write ``out_dir``/report.md and ``out_dir``/figures/ from ``out_dir``'s store.

    Nothing is written unless the whole report could be drawn.

    Raises:
        BenchError: if the folder has no store, or the store has no rows.
    """
    from mecanav.runner import write_outputs

    try:
        with Store(Path(out_dir) / FILENAME, create=False) as store:
            rows, setups = store.rows(latest=True), store.setups()
            last = store.latest_settings()
            trajectories = [
                t for t in store.trajectories()
                if last.get(tuple(t[c] for c in GROUP_COLUMNS)) == t["method_hash"]
            ]  # fmt: skip
    except StoreError as exc:
        raise BenchError(str(exc)) from exc
    if not rows:
        raise BenchError(f"{Path(out_dir) / FILENAME}: no rows to report")
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["family"], r["options_hash"]), []).append(r)
    facts = {h: json.loads(d) for h, d in setups.items()}
    families = [f for f, _ in groups]
    labels = {g: g[0] if families.count(g[0]) == 1 else f"{g[0]} ({g[1][:6]})" for g in groups}
    return write_outputs(
        Path(out_dir), [lambda d: _write(d, rows, trajectories, groups, facts, labels)]
    )


def _write(
    d: Path,
    rows: list[dict[str, Any]],
    trajectories: list[dict[str, Any]],
    groups: dict[tuple[str, str], list[dict[str, Any]]],
    facts: dict[str, dict[str, Any]],
    labels: dict,
) -> None:
    from mecanav.bench.figures import (
        plot_examples,
        plot_success_vs_bearing,
        plot_success_vs_speed,
    )

    (d / "figures").mkdir()
    success = {
        (r["family"], r["episode"], r["method"], r["perception"]): bool(r["success"]) for r in rows
    }
    lines = [
        "# Benchmark report",
        "",
        f"{len(rows)} episodes from `{FILENAME}`: {len(groups)} families, methods "
        f"{', '.join(sorted({r['method'] for r in rows}))}, trackers "
        f"{', '.join(sorted({r['perception'] for r in rows}))}. Metrics and families are "
        "defined in docs/benchmark.md; rates carry 95 % Wilson intervals, means 95 % t "
        "intervals; time to goal and path length ratio are over the successful episodes.",
        "",
        "## Success rate [95 % CI], %",
        "",
        *headline(groups, labels),
    ]
    for key, group in groups.items():
        options_hash = key[1]
        fact = facts.get(options_hash, {})
        stem = labels[key].replace(" ", "_").replace("(", "").replace(")", "")
        title = f"{labels[key]}: {len(group)} episodes"
        lines += ["", f"## {labels[key]}", "", _options_line(fact)]
        lines += family_tables(group)
        figs = [
            plot_success_vs_speed(
                group,
                float(fact.get("robot_speed_m_s", 0.28)),
                title,
                d / "figures" / f"{stem}_speed.png",
            ),
            plot_success_vs_bearing(
                group, fact.get("sonar"), title, d / "figures" / f"{stem}_bearing.png"
            ),
            plot_examples(
                [t for t in trajectories if (t["family"], t["options_hash"]) == key],
                success,
                f"{labels[key]}: example episodes",
                d / "figures" / f"{stem}_examples.png",
            ),
        ]
        lines += [""] + [f"![{f.stem}](figures/{f.name})" for f in figs if f is not None]
    sonar = next((f.get("sonar") for f in facts.values() if f.get("sonar")), None)
    overall = plot_success_vs_bearing(
        rows, sonar, "all families", d / "figures" / "bearing_all.png"
    )
    if overall is not None:
        lines += [
            "",
            "## Every family by approach bearing",
            "",
            "![bearing](figures/bearing_all.png)",
        ]
    (d / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
