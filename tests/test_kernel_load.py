"""Loading the kernels in ``mecanav run``: numba's BLAS probe is skipped, which is safe only
because no kernel uses a BLAS routine; scipy.linalg stays importable afterwards."""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
from pathlib import Path

import mecanav

SRC = Path(mecanav.__file__).parent
BLAS = re.compile(
    r"np\.(dot|vdot|inner|outer|matmul|kron|linalg)\b"  # numpy's BLAS/LAPACK-backed calls
    r"|[\w\)\]]\s*@=?\s*[\w\(]"  # the matrix product operator (not a decorator)
)


def _kernel_modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if "njit" in p.read_text())


def test_no_kernel_uses_blas() -> None:
    modules = _kernel_modules()
    assert len(modules) >= 10  # every kernel module is found
    for path in modules:
        code = [
            line.split("#", 1)[0]
            for line in path.read_text().splitlines()
            if not line.lstrip().startswith("@")
        ]
        hits = [line for line in code if BLAS.search(line)]
        assert not hits, f"{path.relative_to(SRC)} uses BLAS: {hits}"


def test_the_blas_regex_finds_what_it_looks_for() -> None:
    assert BLAS.search("c = a @ b") and BLAS.search("c = np.dot(a, b)")
    assert BLAS.search("n = np.linalg.norm(v)") and not BLAS.search("x = a * b")


def test_first_dispatch_skips_the_probe_and_leaves_scipy_linalg_importable() -> None:
    code = (
        "import sys\n"
        "from mecanav.warmup import first_dispatch\n"
        "first_dispatch()\n"
        "assert 'scipy.linalg' not in sys.modules\n"
        "assert 'scipy.linalg.cython_blas' not in sys.modules\n"
        "import scipy.linalg.cython_blas, scipy.linalg\n"
        "print(scipy.linalg.norm([3.0, 4.0]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "5.0"


def test_first_dispatch_drops_numbas_llvm_lock_events_and_kernels_still_load() -> None:
    code = (
        "from llvmlite.binding import ffi\n"
        "import numba.core.base\n"
        "assert len(ffi.lib._lock._cblist) == 1\n"
        "from mecanav.warmup import _no_llvm_lock_events, first_dispatch\n"
        "first_dispatch()\n"
        "assert not ffi.lib._lock._cblist\n"
        "from mecanav.world import compiled\n"
        "compiled.warm()\n"
        "print(_no_llvm_lock_events(), len(compiled.states_at.signatures) > 0)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["0", "True"]


def test_numbas_import_skips_scipy_and_yaml_unless_its_config_file_is_there(
    tmp_path: Path,
) -> None:
    code = (
        "import sys\n"
        "from mecanav.warmup import first_dispatch\n"
        "first_dispatch()\n"
        "print('scipy' in sys.modules, 'yaml' in sys.modules)\n"
        "import scipy, yaml\n"
        "print(scipy.__name__, yaml.__name__)\n"
    )
    env = os.environ | {"PYTHONPATH": str(Path(mecanav.__file__).parents[1])}
    run = functools.partial(
        subprocess.run, [sys.executable, "-c", code], capture_output=True, text=True, env=env
    )
    res = run(cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["False", "False", "scipy", "yaml"]
    (tmp_path / ".numba_config.yaml").write_text("disable_performance_warnings: 1\n")
    res = run(cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[:2] == ["False", "True"]  # numba reads its file with yaml
