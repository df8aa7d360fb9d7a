"""Run a benchmark: plan the missing batches, run them where asked, store each as it ends.

Re-running a command computes only the rows its store lacks: each family's episodes are
redrawn (cheap), their keys compared with the store's, and only the missing episodes are
batched. Batches are committed one by one, so an interrupted run keeps every finished batch.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from mecanav import interrupts
from mecanav.bench.config import BenchConfig, BenchError, canonical_json, method_overrides
from mecanav.bench.config import short_hash as _hash
from mecanav.bench.episodes import BatchSpec, method_hash, run_batch
from mecanav.bench.executors import make_executor
from mecanav.bench.store import FILENAME, Store
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, with_methods

DEFAULT_BATCH_SIZE = 25
"""Episodes of one family × method × tracker per batch."""


class Progress(Protocol):
    """Where a run reports its progress."""

    def start(self, total: int, done: int) -> None:
        """``total`` rows asked for, ``done`` of them stored already."""
        ...

    def advance(self, n: int) -> None:
        """``n`` more rows stored."""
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


def plan_batches(config: BenchConfig, store: Store, batch_size: int) -> list[BatchSpec]:
    """The batches of the rows ``store`` lacks, each of up to ``batch_size`` episodes."""
    specs = []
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
                for k in range(0, len(missing), batch_size):
                    specs.append(
                        BatchSpec(
                            family=setup.name,
                            options=setup.options,
                            options_hash=setup.options_hash,
                            method=method,
                            perception=perception,
                            seed=config.seed,
                            indices=tuple(missing[k : k + batch_size]),
                            overrides=config.overrides,
                            method_hash=settings,
                        )
                    )
    return specs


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
        specs = plan_batches(config, store, batch_size)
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
        try:
            for result in executor.results(run_batch, specs) if executor else ():
                computed += store.add(result)
                progress.advance(len(result.rows))
                interrupts.check()  # a signal that came while a kernel compiled stops here
        except KeyboardInterrupt:
            if executor is not None:
                executor.abort()
            raise BenchInterruptedError(store.count(), path) from None
        finally:
            if executor is not None:
                executor.close()
        return BenchOutcome(config.n_episodes, computed, store.count(), path)


def parse_list(text: str | None) -> Sequence[str] | None:
    """A comma-separated flag value as names (None or empty: None)."""
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    return names or None
