"""How the benchmark cuts its episodes into batches, and the progress a batch shows as it runs."""

from __future__ import annotations

from pathlib import Path

from bench_helpers import TINY_SET

from mecanav.bench import Store, resolve, run_bench
from mecanav.bench.run import NoProgress, _split, plan_batches
from mecanav.scenario.overrides import parse_overrides


def config(runs: int, methods: list[str] | None = None):
    return resolve(
        families=["head_on"],
        methods=methods or ["none"],
        perceptions=["kalman"],
        runs=runs,
        seed=3,
        overrides=parse_overrides(TINY_SET),
    )


def sizes(specs: list) -> list[int]:
    return [len(s.indices) for s in specs]


def test_split_gives_consecutive_runs_of_near_equal_length() -> None:
    items = list(range(10))
    parts = _split(items, 3)
    assert [len(p) for p in parts] == [3, 4, 3]
    assert [i for p in parts for i in p] == items
    assert _split(items, 1) == [items] and _split([], 0) == []


def test_batches_are_near_equal_and_every_worker_gets_one(tmp_path: Path) -> None:
    with Store(tmp_path / "results.sqlite") as store:
        assert sizes(plan_batches(config(10), store, 4)) == [3, 4, 3]
        assert sizes(plan_batches(config(10), store, 100)) == [10]
        assert sizes(plan_batches(config(10), store, 100, workers=2)) == [5, 5]
        assert sizes(plan_batches(config(10), store, 100, workers=3)) == [3, 4, 3]
        specs = plan_batches(config(5, ["none", "priority"]), store, 100, workers=2)
        assert sizes(specs) == [5, 5] and {s.method for s in specs} == {"none", "priority"}
        for s in plan_batches(config(7), store, 2, workers=2):
            assert s.method_hash and s.family == "head_on"
        indices = [i for s in plan_batches(config(9), store, 4) for i in s.indices]
        assert indices == list(range(9))


class Recorded(NoProgress):
    """Every advance of the bar."""

    def __init__(self) -> None:
        self.steps: list[int] = []

    def advance(self, n: int) -> None:
        self.steps.append(n)


def test_a_batch_run_in_this_process_shows_its_progress_as_it_goes(tmp_path: Path) -> None:
    progress = Recorded()
    outcome = run_bench(config(4), tmp_path, workers=1, batch_size=4, progress=progress)
    assert outcome.computed == 4
    assert sum(progress.steps) == 4 and all(isinstance(n, int) and n > 0 for n in progress.steps)
    assert len(progress.steps) > 1  # one batch, shown in more than one step


def test_the_command_s_default_batch_size_is_the_library_s() -> None:
    import inspect

    from mecanav.bench.run import DEFAULT_BATCH_SIZE
    from mecanav.cli import bench

    assert inspect.signature(bench).parameters["batch_size"].default == DEFAULT_BATCH_SIZE
