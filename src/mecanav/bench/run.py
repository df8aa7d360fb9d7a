"""Run a benchmark: plan the missing batches, run them where asked, store each as it ends.

Re-running a command computes only the rows its store lacks: each family's episodes are
redrawn (cheap), their keys compared with the store's, and only the missing episodes are
batched. Batches are committed one by one, so an interrupted run keeps every finished batch.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from mecanav import interrupts
from mecanav.bench.config import BenchConfig, BenchError, canonical_json, method_overrides
from mecanav.bench.config import short_hash as _hash
from mecanav.bench.episodes import BatchResult, BatchSpec, method_hash, run_batch
from mecanav.bench.executors import InProcess, make_executor
from mecanav.bench.store import FILENAME, Store
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, with_methods

DEFAULT_BATCH_SIZE = 100
"""Most episodes of one family × method × tracker per batch: a batch steps its worlds together,
so larger batches run faster per episode (``benchmarks/bench_batch_size.py``), while a batch
is stored only when it ends."""


class Progress(Protocol):
    """Where a run reports its progress."""

    def start(self, total: int, done: int) -> None:
        """``total`` rows asked for, ``done`` of them stored already."""
        ...

    def advance(self, n: int) -> None:
        """``n`` more rows stored (or, while a batch runs in this process, done)."""
        ...


class NoProgress:
    """Reports nothing."""

    def start(self, total: int, done: int) -> None:
        """Nothing."""

    def advance(self, n: int) -> None:
        """Nothing."""


class BenchInterruptedError(Exception):
    """Ctrl-C stopped the run; ``stored`` rows are in ``path``."""

    def __init__(self, stored: int, path: Path) -> None:
        super().__init__(f"{stored} rows stored in {path}")
        self.stored, self.path = stored, path


@dataclass(frozen=True)
class BenchOutcome:
    """What a run did."""

    asked: int
    """Rows the command asks for."""
    computed: int
    """Rows computed by this run."""
    stored: int
    """Rows in the store at the end (all commands that wrote to it)."""
    store_path: Path


def setup_facts(config: BenchConfig, index: int) -> str:
    """The setups row of a family: its options, the overrides and what the report draws with."""
    setup = config.families[index]
    episode = make_family(setup.name, setup.options).episode(config.seed, 0)
    method = config.methods[0]
    scenario = with_methods(episode.scenario, method, config.perceptions[0])
    scenario = apply_overrides(scenario, method_overrides(config.overrides, method))
    layout = scenario.sonar.layout
    facts = {
        "family": setup.name,
        "options": dataclasses.asdict(setup.options),
        "set": config.overrides,
        "robot_speed_m_s": float(episode.params["robot_speed_m_s"]),
        "robot_radius_m": scenario.robot.radius_m,
        "sonar": {
            "enabled": scenario.sonar.enabled,
            "fov_deg": scenario.sonar.fov_deg,
            "range_max_m": scenario.sonar.range_max_m,
            "mount_deg": np.degrees(layout.mount_angle_rad).tolist(),
            "pointing_deg": np.degrees(layout.pointing_angle_rad).tolist(),
        },
    }
    return canonical_json(facts)


def plan_batches(
    config: BenchConfig, store: Store, batch_size: int, workers: int = 1
) -> list[BatchSpec]:
    """The batches of the rows ``store`` lacks: each group's (family × method × tracker)
    missing episodes in batches of as equal sizes as can be of at most ``batch_size``
    episodes, and smaller where needed for every one of ``workers`` to get a batch."""
    groups = _missing(config, store)
    total = sum(len(missing) for _, missing in groups)
    size = max(1, min(batch_size, math.ceil(total / max(workers, 1))))
    specs = []
    for probe, missing in groups:
        for part in _split(missing, math.ceil(len(missing) / size)):
            specs.append(dataclasses.replace(probe, indices=tuple(part)))
    return specs


def _split(items: list[int], parts: int) -> list[list[int]]:
    """``items`` in ``parts`` consecutive runs whose lengths differ by at most one."""
    bounds = [round(j * len(items) / parts) for j in range(parts + 1)] if parts else [0]
    return [items[a:b] for a, b in itertools.pairwise(bounds)]


def _missing(config: BenchConfig, store: Store) -> list[tuple[BatchSpec, list[int]]]:
    """Each group's spec (no episodes yet) and the indices of its episodes ``store`` lacks."""
    out = []
    for setup in config.families:
        family = make_family(setup.name, setup.options)
        hashes = [
            _hash(canonical_json(family.episode(config.seed, i).params)) for i in range(config.runs)
        ]
        first = family.episode(config.seed, 0)
        for method in config.methods:
            for perception in config.perceptions:
                probe = BatchSpec(
                    setup.name, setup.options, setup.options_hash, method, perception,
                    config.seed, (), config.overrides,
                )  # fmt: skip
                settings = method_hash(first, probe)
                have = store.stored(
                    setup.name, method, perception, setup.options_hash, config.seed, settings
                )
                missing = [i for i in range(config.runs) if (i, hashes[i]) not in have]
                if missing:
                    out.append((dataclasses.replace(probe, method_hash=settings), missing))
    return out


def run_bench(
    config: BenchConfig,
    out_dir: Path,
    workers: int = 1,
    scheduler: str | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
    progress: Progress | None = None,
) -> BenchOutcome:
    """Compute the rows of ``config`` that ``out_dir``'s store lacks.

    Raises:
        BenchError: for a bad batch size, worker count, scheduler or output folder.
        BenchInterruptedError: on Ctrl-C, after the finished batches are stored.
    """
    if batch_size < 1:
        raise BenchError(f"--batch-size: must be >= 1 (got {batch_size})")
    progress = progress or NoProgress()
    if out_dir.exists() and not out_dir.is_dir():
        raise BenchError(f"--out {out_dir}: exists and is not a folder")
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / FILENAME
    with Store(path) as store:
        for i, setup in enumerate(config.families):
            store.add_setup(setup.options_hash, setup_facts(config, i))
        specs = plan_batches(config, store, batch_size, workers)
        todo = sum(len(s.indices) for s in specs)
        computed = 0
        try:
            executor = make_executor(workers, scheduler, len(specs)) if specs else None
        except BenchError:
            if created:  # nothing was computed: leave no folder behind
                store.close()
                shutil.rmtree(out_dir, ignore_errors=True)
            raise
        progress.start(config.n_episodes, config.n_episodes - todo)
        shown = _Shown(progress)
        task = shown.run if isinstance(executor, InProcess) else run_batch
        try:
            for result in executor.results(task, specs) if executor else ():
                computed += store.add(result)
                shown.done(len(result.rows))
                interrupts.check()  # a signal that came while a kernel compiled stops here
        except KeyboardInterrupt:
            if executor is not None:
                executor.abort()
            raise BenchInterruptedError(store.count(), path) from None
        finally:
            if executor is not None:
                executor.close()
        return BenchOutcome(config.n_episodes, computed, store.count(), path)


class _Shown:
    """The progress shown of the batch running in this process, in whole episodes: the
    share of its work done as it goes (:func:`mecanav.bench.episodes.run_batch`), made up to
    its rows when it ends."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.shown = 0
        """Episodes of the running batch shown so far."""
        self.size = 0
        """Episodes of the running batch."""

    def run(self, spec: BatchSpec) -> BatchResult:
        """:func:`~mecanav.bench.episodes.run_batch` of ``spec`` here, showing its progress."""
        self.size, self.shown = len(spec.indices), 0
        return run_batch(spec, progress=self.part)

    def part(self, share: float) -> None:
        """The running batch has done ``share`` of its work (short of its last episode)."""
        target = min(int(share * self.size), self.size - 1)
        if target > self.shown:
            self.progress.advance(target - self.shown)
            self.shown = target

    def done(self, rows: int) -> None:
        """The running batch ended with ``rows`` rows stored."""
        self.progress.advance(rows - self.shown)
        self.shown = 0


def parse_list(text: str | None) -> Sequence[str] | None:
    """A comma-separated flag value as names (None or empty: None)."""
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    return names or None
