"""Record the calls a run makes to one function, to replay them alone afterwards.

Several benchmarks time one stage of a tick on the inputs it received during a whole run:
:func:`recorded_calls` replaces ``owner.attr`` by a wrapper that keeps each call's positional
arguments and passes the call on, and puts the original back when the block ends.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def recorded_calls(owner: Any, attr: str) -> Iterator[list[tuple[Any, ...]]]:
    """The positional arguments of every call of ``owner.attr`` made inside the block, in
    order (the calls themselves go through unchanged); ``owner.attr`` is restored after,
    also when the block raises."""
    fn = getattr(owner, attr)
    calls: list[tuple[Any, ...]] = []

    def recording(*args: Any) -> Any:
        calls.append(args)
        return fn(*args)

    setattr(owner, attr, recording)
    try:
        yield calls
    finally:
        setattr(owner, attr, fn)
