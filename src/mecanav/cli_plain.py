"""The plainest ``mecanav run`` command lines, read without the command-line library.

``mecanav run SCENARIO.toml [--out DIR | -o DIR] [--plots LIST]`` is the command's most common
form. The command-line library (typer) builds a pydantic validator for every parameter of
the command before it calls it: pydantic's import and those validators took about 0.1 s of
each ``mecanav run``'s start. :func:`plain_run_args` reads exactly that form — the scenario
first, then each of those two options at most once, as separate words, with a value that
does not start with ``-`` — and gives the same arguments typer would (a test compares them);
any other command line (another command, ``--help``, ``--seed``, ``--set``, ``--animate``,
``--out=DIR``, an option twice or before the scenario, a shell's request for completions,
...) gives None and is left to typer, errors and all. :func:`call_plain` calls the command
as typer's command line does, so that exit codes and messages are the same either way.
"""

from __future__ import annotations

import errno
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

OPTIONS = {"--out": "out", "-o": "out", "--plots": "plots"}
"""The options read here, by spelling, and the parameter each sets."""


def plain_run_args(argv: list[str]) -> dict[str, Any] | None:
    """The keyword arguments of the ``run`` command for ``argv`` (the words after the
    program's name) when it is in the plain form, else None (also when a shell asks for
    completions through a ``_..._COMPLETE`` variable, which typer answers)."""
    if any(k.startswith("_") and k.endswith("_COMPLETE") for k in os.environ):
        return None
    if len(argv) < 2 or argv[0] != "run" or not argv[1] or argv[1].startswith("-"):
        return None
    rest, given = argv[2:], {}
    if len(rest) % 2:
        return None
    for flag, value in zip(rest[::2], rest[1::2], strict=True):
        key = OPTIONS.get(flag)
        if key is None or key in given or not value or value.startswith("-"):
            return None
        given[key] = value
    return {
        "scenario": Path(argv[1]),
        "out": Path(given["out"]) if "out" in given else None,
        "seed": None,
        "animate": False,
        "set_": None,
        "plots": given.get("plots", "all"),
    }


def call_plain(command: Callable[..., Any], kwargs: dict[str, Any]) -> Any:
    """``command(**kwargs)`` as typer's command line calls it (``standalone_mode=False``):
    its value, or the exit code of the ``Exit`` it raised; an interrupt gives 130; an end of
    input ends the line on stderr and becomes ``Abort``; a closed output pipe exits 1."""
    import typer

    try:
        return command(**kwargs)
    except typer.Exit as exc:
        return exc.exit_code
    except EOFError as exc:
        sys.stderr.write("\n")
        sys.stderr.flush()
        raise typer.Abort() from exc
    except KeyboardInterrupt:
        return 130
    except OSError as exc:
        if exc.errno != errno.EPIPE:
            raise
        sys.exit(1)  # the exit flushes nothing more: mecanav.entry.end_process
