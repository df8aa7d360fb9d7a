"""Work done beside the main process in forked children that die with it.

``mecanav run`` draws its plots while it simulates, and simulates the obstacle-free twin
beside the main run: a :class:`Forked` child is a copy of the process made by ``os.fork`` at
the moment it is started (so it has every module and every loaded kernel of its parent), runs
one job sent to it, and sends its result (or the exception it raised) back through a pipe.

The rules every child follows, so that nothing is left behind and nothing is printed:

* it dies with its parent: ``PR_SET_PDEATHSIG`` (SIGKILL) makes the kernel kill it when the
  process that forked it ends, however it ends (even by SIGKILL);
* it ignores SIGINT (a Ctrl-C reaches the whole process group: the parent handles it and ends
  its children) and takes SIGTERM's default action;
* its stdout and stderr are ``/dev/null``: an error travels back as the exception, and the
  parent reports it in one line;
* it leaves through ``os._exit``: no ``finally`` block, ``atexit`` hook or buffer of the parent
  runs twice, and no temporary folder of the parent is removed by the child;
* it writes no file: results come back as data, and the parent writes them.

The parent ends a child with :meth:`Forked.close` (SIGKILL, then waits for it), always in a
``finally`` block. A child may fork children of its own (:meth:`Forked.start` in the child);
the parent becomes a sub-reaper (``PR_SET_CHILD_SUBREAPER``) so that such a grandchild, whose
own parent was killed, is handed to it and waited for too.

Forking is used only on Linux with two CPUs or more, and not with ``MECANAV_FORK=never``
(:func:`available`); otherwise the same work runs in turn in the process itself.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import pickle
import signal
import sys
from collections.abc import Callable
from typing import Any

from mecanav import interrupts

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36


FORK_ENV = "MECANAV_FORK"
"""Environment variable: "never" makes :func:`available` false (the work runs in turn)."""


def available() -> bool:
    """Whether jobs may run in forked children: on Linux (fork and the parent-death signal),
    with at least two CPUs to run on, unless ``MECANAV_FORK=never``."""
    if os.environ.get(FORK_ENV, "").strip().lower() == "never":
        return False
    if not (sys.platform.startswith("linux") and hasattr(os, "fork")):
        return False
    return len(os.sched_getaffinity(0)) >= 2


def _prctl(option: int, value: int) -> None:
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(option, value, 0, 0, 0)


def _become_child(parent: int) -> None:
    """Set up a freshly forked child: die with ``parent``, ignore SIGINT, print nothing."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent ended before the line above
        os._exit(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)


class ChildError(RuntimeError):
    """A child process ended without sending a result."""


_upstream: list[Any] = []
"""In a child: the pipe to its parent (a grandchild's pid is reported through it)."""


class Forked:
    """One job in a forked child: ``prepare()`` runs first, then the job sent by :meth:`send`.

    Use as a context manager (or call :meth:`close`), so that the child is always ended.
    """

    def __init__(
        self, prepare: Callable[[], Any] | None = None, job: Callable[[], Any] | None = None
    ) -> None:
        """Fork now; the child runs ``prepare()`` (e.g. an import), then ``job()`` if given
        (it has its data already: nothing is sent), else waits for the job :meth:`send` gives."""
        self.pid: int | None = None
        self._grandchildren: list[int] = []
        self._job: Any = None
        self._result: Any = None
        try:
            self._start(prepare, job)
        except BaseException:
            self.close()
            raise

    def _start(self, prepare: Callable[[], Any] | None, job: Callable[[], Any] | None) -> None:
        job_r, job_w = os.pipe()
        res_r, res_w = os.pipe()
        self._job = os.fdopen(job_w, "wb")
        self._result = os.fdopen(res_r, "rb")
        parent = os.getpid()
        with interrupts.deferred():
            _prctl(_PR_SET_CHILD_SUBREAPER, 1)
            pid = os.fork()
            if pid == 0:  # the child: never returns
                _serve(parent, (prepare, job), (job_r, res_w), (job_w, res_r))
            self.pid = pid
            os.close(job_r)
            os.close(res_w)
            if _upstream:  # this process is a child itself: its parent must know the pid
                pickle.dump(("pid", pid), _upstream[0])
                _upstream[0].flush()

    def send(self, fn: Callable[..., Any], *args: Any) -> None:
        """Give the child its job: ``fn(*args)``, whose value :meth:`result` returns."""
        pickle.dump((fn, args), self._job, protocol=pickle.HIGHEST_PROTOCOL)
        self._job.close()

    def result(self) -> Any:
        """Wait for the job's value; raise the exception the job raised, or :class:`ChildError`."""
        try:
            while True:
                kind, value = pickle.load(self._result)
                if kind != "pid":
                    break
                self._grandchildren.append(value)
        except (EOFError, pickle.UnpicklingError) as exc:
            interrupts.check()  # a signal to the whole group ended the child: that is the news
            raise ChildError("a worker process ended without a result") from exc
        if kind == "error":
            raise value
        return value

    def close(self) -> None:
        """End the child (SIGKILL) and wait for it, and for its children handed to us."""
        with interrupts.deferred():
            if self._job is not None and not self._job.closed:
                with contextlib.suppress(OSError):
                    self._job.close()
            if self.pid is not None:
                _kill(self.pid)
                self.pid = None
            if self._result is not None and not self._result.closed:
                self._grandchildren += _pids_left(self._result)  # the child is dead: EOF
                self._result.close()
            for g in self._grandchildren:  # killed by their parent-death signal
                with contextlib.suppress(ChildProcessError):  # their own parent waited for them
                    os.waitpid(g, 0)

    def __enter__(self) -> Forked:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _kill(pid: int) -> None:
    """Kill child ``pid`` and wait for it."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)


def _pids_left(pipe: Any) -> list[int]:
    """The grandchildren's pids still unread in a dead child's result pipe."""
    try:
        data = pipe.read()
    except OSError:
        return []
    stream, pids = io.BytesIO(data), []
    while stream.tell() < len(data):
        try:
            kind, value = pickle.load(stream)
        except Exception:  # a message cut short by the kill
            break
        if kind == "pid":
            pids.append(value)
    return pids


def _serve(
    parent: int,
    work: tuple[Callable[[], Any] | None, Callable[[], Any] | None],
    ends: tuple[int, int],
    parent_ends: tuple[int, int],
) -> None:
    """The child's life: prepare, run its job (or read it first), send the result, exit."""
    (prepare, job), (job_r, res_w) = work, ends
    code = 0
    try:
        _become_child(parent)
        for fd in parent_ends:
            os.close(fd)
        for up in _upstream:  # a grandchild: its parent's pipe to its own parent is not its
            os.close(up.fileno())
        out = os.fdopen(res_w, "wb")
        _upstream[:] = [out]
        try:
            if prepare is not None:
                prepare()
            if job is None:
                with os.fdopen(job_r, "rb") as jobs:
                    fn, args = pickle.load(jobs)
                job = functools.partial(fn, *args)
            reply: tuple[str, Any] = ("ok", job())
        except BaseException as exc:  # sent to the parent, which raises it
            reply = ("error", exc)
        try:
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # an exception that does not pickle
            data = pickle.dumps(("error", ChildError(f"{type(exc).__name__}: {exc}")))
        out.write(data)
        out.close()
    except BaseException:  # the parent sees the closed pipe
        code = 1
    finally:
        os._exit(code)
