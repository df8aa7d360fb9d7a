"""Named registries: methods chosen by name, each with the dataclass of its options.

Controllers, avoidance methods and later baselines plug in beside each other by registering a
factory under a name; a scenario names the method and gives its options.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Entry(Generic[F]):
    """A registered method: the dataclass of its options and its factory."""

    options: type
    factory: F


REGISTRIES: dict[str, Registry[Any]] = {}
"""Every registry by its kind, in the order they were created (read by ``mecanav methods``)."""


class Registry(Generic[F]):
    """Factories by name, for one kind of method (e.g. "controller")."""

    def __init__(self, kind: str) -> None:
        if kind in REGISTRIES:
            raise ValueError(f"a registry of kind {kind!r} exists already")
        self.kind = kind
        self._entries: dict[str, Entry[F]] = {}
        REGISTRIES[kind] = self

    def register(self, name: str, options: type) -> Callable[[F], F]:
        """Decorator adding a factory under ``name``, configured by an ``options`` dataclass.

        Raises:
            ValueError: if ``name`` is registered already in this registry.
        """

        def wrap(factory: F) -> F:
            if name in self._entries:
                raise ValueError(f"{self.kind} {name!r} is registered already")
            self._entries[name] = Entry(options, factory)
            return factory

        return wrap

    def unregister(self, name: str) -> None:
        """Remove ``name`` (for tests that register a temporary method)."""
        self._entries.pop(name, None)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def names(self) -> tuple[str, ...]:
        """Registered names, sorted."""
        return tuple(sorted(self._entries))

    def entry(self, name: str) -> Entry[F]:
        """The entry of ``name``.

        Raises:
            ValueError: for an unknown name, listing the registered ones.
        """
        if name not in self._entries:
            import difflib

            near = difflib.get_close_matches(str(name), self.names(), n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ValueError(
                f"method: unknown {self.kind} {name!r}{hint} (available: {', '.join(self.names())})"
            )
        return self._entries[name]

    def make(self, name: str, options: Any, *args: Any) -> Any:
        """Build ``name`` from its options object (or a dict of them) and the factory's arguments."""
        entry = self.entry(name)
        if isinstance(options, Mapping):
            options = entry.options(**options)
        return entry.factory(options, *args)
