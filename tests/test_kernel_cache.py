"""mecanav.kernel_cache: a change to any kernel's source deletes the cached kernels, nothing else."""

from __future__ import annotations

import os
import re
from pathlib import Path

from mecanav import kernel_cache

PACKAGE = Path(kernel_cache.__file__).resolve().parent


def _kernel_sources() -> set[str]:
    """The files that define a numba kernel, and the package modules they import."""
    kernels = [
        p for p in PACKAGE.rglob("*.py") if re.search(r"\bnjit\b|numba\.jit\b", p.read_text())
    ]
    found = {p.relative_to(PACKAGE).as_posix() for p in kernels}
    pattern = re.compile(r"^\s*(?:from (mecanav[\w.]*) import|import (mecanav[\w.]*))", re.M)
    for p in kernels:
        for a, b in pattern.findall(p.read_text()):
            rel = (a or b).removeprefix("mecanav").strip(".").replace(".", "/")
            module, package = PACKAGE / f"{rel}.py", PACKAGE / rel / "__init__.py"
            target = module if module.exists() else package
            if target.exists() and target != PACKAGE / "__init__.py":
                found.add(target.relative_to(PACKAGE).as_posix())
    return found - {"warmup.py"}  # (it calls the kernels; it defines none)


def test_the_kernel_sources_are_complete() -> None:
    assert set(kernel_cache.KERNEL_SOURCES) == _kernel_sources()


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    for rel in kernel_cache.KERNEL_SOURCES[:3]:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(f"# {rel}\n")
    return root


def _cached(root: Path) -> Path:
    cache = root / "control" / "__pycache__" / "compiled.kernel-1.py311.nbi"
    cache.parent.mkdir(exist_ok=True)
    cache.write_bytes(b"index")
    return cache


def test_a_changed_source_deletes_the_cached_kernels_and_nothing_else_does(
    tmp_path: Path,
) -> None:
    root = _tree(tmp_path)
    cache = _cached(root)
    assert kernel_cache.check(root) and not cache.exists()  # no stamp: unknown sources
    cache = _cached(root)
    assert not kernel_cache.check(root) and cache.exists()
    source = root / kernel_cache.KERNEL_SOURCES[0]
    st = source.stat()
    os.utime(source, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched, same contents
    assert not kernel_cache.check(root) and cache.exists()
    source.write_text("# changed\n")
    assert kernel_cache.check(root) and not cache.exists()
    other = root / "cli.py"  # not a kernel source
    cache = _cached(root)
    other.write_text("# edited\n")
    assert not kernel_cache.check(root) and cache.exists()


def test_a_folder_that_cannot_be_written_is_left_alone(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    cache = _cached(root)
    root.chmod(0o555)
    try:
        if os.access(root, os.W_OK):  # (as root every folder can be written)
            return
        assert not kernel_cache.check(root) and cache.exists()
    finally:
        root.chmod(0o755)
