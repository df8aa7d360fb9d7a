"""What one call of a compiled kernel costs besides its arithmetic: numba's dispatch.

Run: ``python benchmarks/bench_dispatch.py [--repeats 5]``

Trivial ``@njit`` functions (compiled at the start, not cached) are called from Python with
small float arrays: one argument or 28 (as many as the priority planner's kernel takes), a
scalar result, or one or ten freshly allocated arrays returned (the planner's kernel returns
ten). Each figure is the best of ``--repeats`` passes of 20,000 calls, µs per call; the
difference between two rows is the cost of the arguments, or of the results, alone.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np


def kernels() -> dict[str, tuple]:
    """The trivial kernels and their arguments, by row label."""
    import numba

    @numba.njit
    def first(a: np.ndarray) -> float:
        return a[0]

    @numba.njit
    def first_of_many(*a: np.ndarray) -> float:
        return a[0][0]

    @numba.njit
    def one_out(a: np.ndarray) -> np.ndarray:
        return np.empty(1)

    @numba.njit
    def ten_out(a: np.ndarray) -> tuple:
        e = np.empty
        return e(1), e(1), e(1), e(1), e(1), e(1), e(1), e(1), e(1), e(1)

    x = [np.zeros(3) for _ in range(28)]
    return {
        "1 array argument, a float back": (first, x[:1]),
        "28 array arguments, a float back": (first_of_many, x),
        "1 array argument, 1 new array back": (one_out, x[:1]),
        "1 array argument, 10 new arrays back": (ten_out, x[:1]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="passes per row (best taken)")
    args = ap.parse_args()
    n = 20_000
    for label, (kernel, kargs) in kernels().items():
        kernel(*kargs)  # compile
        best = min(timeit.repeat(lambda k=kernel, a=kargs: k(*a), number=n, repeat=args.repeats))
        print(f"  {label:<40}{best / n * 1e6:>8.2f} µs per call")


if __name__ == "__main__":
    main()
