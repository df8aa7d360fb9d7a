"""mecanav.two_sets: the output sets a compiled stage writes in turn."""

from __future__ import annotations

import itertools

from mecanav.two_sets import TwoSets


def _counter():
    count = itertools.count()
    return lambda: [next(count)]


def test_continuing_ticks_alternate_two_sets() -> None:
    sets, new = TwoSets(), _counter()
    first = sets.take(False, new)
    second = sets.take(True, new)  # no spare yet: a new set
    assert first == [0] and second == [1] and sets.written is second
    taken = [sets.take(True, new) for _ in range(4)]
    assert [t is first for t in taken] == [True, False, True, False]
    assert [t is second for t in taken] == [False, True, False, True]


def test_a_tick_that_does_not_continue_gets_a_new_set_and_drops_the_spare() -> None:
    sets, new = TwoSets(), _counter()
    a, b = sets.take(False, new), sets.take(True, new)
    c = sets.take(False, new)
    assert c not in (a, b) and sets.written is c
    d = sets.take(True, new)  # the spare was dropped with the break
    assert d not in (a, b, c)
    assert sets.take(True, new) is c


def test_a_spare_that_does_not_fit_is_replaced() -> None:
    sets, new = TwoSets(), _counter()
    a = sets.take(False, new)
    sets.take(True, new)
    replaced = sets.take(True, new, fits=lambda spare: spare is not a)
    assert replaced is not a and replaced == [2]
