"""Resolving a benchmark command: defaults, names, overrides, one-line errors."""

from __future__ import annotations

import pytest

from mecanav.bench.config import BenchError, default_perceptions, resolve
from mecanav.perception import available_trackers
from mecanav.planning.avoidance import available_planners
from mecanav.scenario.families import SUITES, available_families
from mecanav.scenario.overrides import parse_overrides


def test_defaults_take_every_registered_method_and_family() -> None:
    cfg = resolve(families=["crossing"], runs=3)
    assert cfg.methods == available_planners()
    assert cfg.perceptions == default_perceptions()
    assert "kalman" in cfg.perceptions and set(cfg.perceptions) <= set(available_trackers())
    assert cfg.n_episodes == 3 * len(cfg.methods) * len(cfg.perceptions)
    quick = resolve(suite="quick", methods=["none"], perceptions=["kalman"])
    assert [f.name for f in quick.families] == list(available_families())
    assert quick.runs == SUITES["quick"].runs
    lengths = {f.name: getattr(f.options, "length_m", None) for f in quick.families}
    assert lengths["crossing"] == 4.0 and lengths["paper"] is None


def test_family_options_and_their_hash() -> None:
    base = resolve(families=["crossing", "circle_crossing"], methods=["none"], runs=1)
    over = resolve(
        families=["crossing", "circle_crossing"],
        methods=["none"],
        runs=1,
        overrides=parse_overrides(["family.length_m=3", "crossing.speed_m_s=[0.2, 0.3]"]),
    )
    crossing, circle = over.families
    assert crossing.options.length_m == 3.0 and crossing.options.speed_m_s == (0.2, 0.3)
    assert circle.options == base.families[1].options  # no length_m: untouched
    assert crossing.options_hash != base.families[0].options_hash
    again = resolve(families=["crossing"], methods=["none"], runs=5, seed=4,
                    overrides=parse_overrides(["crossing.speed_m_s=[0.2,0.3]", "family.length_m=3.0"]))  # fmt: skip
    assert again.families[0].options_hash == crossing.options_hash


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"families": ["crosing"]}, "did you mean 'crossing'"),
        ({"methods": ["priorty"]}, "did you mean 'priority'"),
        ({"perceptions": ["kalmann"]}, "did you mean 'kalman'"),
        ({"suite": "quik"}, "did you mean 'quick'"),
        ({"runs": 0}, "--runs: must be >= 1"),
        ({"seed": -1}, "--seed"),
        ({"set": ["avoidance.method=none"]}, "with --methods"),
        ({"set": ["perception.method=kalman"]}, "with --perception"),
        ({"set": ["crossng.length_m=3"]}, "did you mean 'crossing'"),
        ({"set": ["crossing.lenght_m=3"]}, "did you mean 'length_m'"),
        ({"set": ["family.lenght_m=3"]}, "family.lenght_m: unknown key; did you mean 'length_m'"),
        ({"set": ["oblique.length_m=3"]}, "the family 'oblique' is not selected"),
        ({"set": ["crossing.length_m=0.5"]}, "length_m: must be >= 1 m"),
        ({"set": ["sonar.fov_deg=200"]}, "sonar.fov_deg"),
        ({"set": ["avoidance.no_such_option=1"]}, "avoidance.no_such_option"),
        ({"set": ["static_clutter.spread_m=0", "static_clutter.length_m=1",
                  "static_clutter.radius_m=[0.5,0.5]", "static_clutter.n_obstacles=[1,1]"]},
         "no episode fits"),
    ],
)  # fmt: skip
def test_bad_commands_fail_with_one_line(kwargs: dict, message: str) -> None:
    args = {"families": ["crossing", "static_clutter"], "methods": ["none"], "runs": 1}
    items = kwargs.pop("set", [])
    args |= kwargs
    with pytest.raises(BenchError, match=message) as info:
        resolve(**args, overrides=parse_overrides(items))
    assert "\n" not in str(info.value)


def test_avoidance_options_apply_to_the_methods_that_have_them() -> None:
    import dataclasses

    from mecanav.bench.config import method_overrides
    from mecanav.planning.avoidance.base import planner_entry

    with_options = [m for m in available_planners() if dataclasses.fields(planner_entry(m).options)]
    assert with_options, "a registered method with options is needed for this test"
    method = with_options[0]
    field = dataclasses.fields(planner_entry(method).options)[0]
    value = getattr(planner_entry(method).options(), field.name)
    cfg = resolve(
        families=["crossing"],
        methods=["none", method],
        runs=1,
        overrides={"avoidance": {field.name: value}},
    )
    assert method_overrides(cfg.overrides, "none") == {}
    assert method_overrides(cfg.overrides, method) == {"avoidance": {field.name: value}}
