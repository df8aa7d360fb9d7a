"""A scripted policy as the ``policy`` avoidance method, ranked by ``mecanav bench``."""

from __future__ import annotations

import re
from pathlib import Path

from bench_helpers import TINY_SET

from cli_helpers import mecanav

POLICY = "mecanav.planning.avoidance.policy:pursue_carrot"


def test_bench_ranks_a_scripted_policy_beside_another_method(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    res = mecanav(
        "bench", "--suite", "quick", "--families", "crossing", "--methods", "none,policy",
        "--perception", "oracle", "--runs", "1", "--workers", "1", "--out", str(out),
        "--set", f"avoidance.path={POLICY}", *(a for item in TINY_SET for a in ("--set", item)),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    report = (out / "report.md").read_text()
    assert re.search(r"\| policy \| oracle \| 1 \|", report), report


def test_an_unloadable_policy_is_one_line_and_exit_2(tmp_path: Path) -> None:
    res = mecanav(
        "bench", "--suite", "quick", "--families", "crossing", "--methods", "policy",
        "--runs", "1", "--workers", "1", "--out", str(tmp_path / "b"),
        "--set", "avoidance.path=no_such_module:act",
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_module" in lines[0], res.stderr
