"""One registry mechanism for skills, planners and robots.

Each registry is filled from an entry-point group (``skillgraph.skills``, ``skillgraph.planners``,
``skillgraph.robots``) the first time it is read, then by explicit ``register`` calls. The built-ins
register through entry points exactly as a third-party package does. A duplicate name raises; a
miss lists the valid names; a plugin that fails to import is skipped with a log line and kept in
``failures`` so ``skillgraph skills`` can show it.

Besides entry points there is a search path: ``SKILLGRAPH_PLUGINS`` lists modules or ``.py`` files
(separated by ``os.pathsep``) that are imported before the first lookup, for plugins that are not
installed as packages (a skill in a script, a robot in a lab folder).
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
from collections.abc import Callable, Iterator
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Generic, TypeVar

from skillgraph.errors import DuplicateNameError, RegistryError, UnknownNameError

log = logging.getLogger(__name__)
T = TypeVar("T")


class Registry(Generic[T]):
    """Name -> object, filled lazily from an entry-point group.

    Args:
        kind: what is registered, for messages ("skill").
        group: the entry-point group to load from.
        adapt: turns a loaded entry-point object into the registered value (and checks it).
    """

    def __init__(self, kind: str, group: str, adapt: Callable[[str, Any], T] = lambda n, o: o):
        self.kind, self.group, self._adapt = kind, group, adapt
        self._items: dict[str, T] = {}
        self._origins: dict[str, str] = {}
        self.failures: dict[str, str] = {}
        self._loaded = False

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        _import_search_path()
        for ep in sorted(entry_points(group=self.group), key=lambda e: e.name):
            try:
                obj = self._adapt(ep.name, ep.load())
            except Exception as e:  # a broken plugin must not take the others down
                self.failures[ep.name] = f"{type(e).__name__}: {e}"
                log.warning("skipping %s %r from %s: %s", self.kind, ep.name, ep.value, e)
                continue
            self._add(ep.name, obj, f"entry point {ep.value}")

    def _add(self, name: str, obj: T, origin: str) -> None:
        if name in self._items:
            raise DuplicateNameError(self.kind, name, self._origins[name], origin)
        self._items[name], self._origins[name] = obj, origin

    def register(self, name: str, obj: Any, origin: str | None = None) -> T:
        """Register ``obj`` under ``name``; raises DuplicateNameError if the name is taken."""
        self._load()
        origin = origin or _origin_of(obj)
        if name in self._items:
            raise DuplicateNameError(self.kind, name, self._origins[name], origin)
        value = self._adapt(name, obj)
        self._add(name, value, origin)
        return value

    def unregister(self, name: str) -> None:
        self._load()
        if name not in self._items:
            raise UnknownNameError(self.kind, name, self._items)
        del self._items[name], self._origins[name]

    def get(self, name: str) -> T:
        self._load()
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, self._items) from None

    def origin(self, name: str) -> str:
        self.get(name)
        return self._origins[name]

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._items

    def names(self) -> list[str]:
        self._load()
        return sorted(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        self._load()
        return len(self._items)


_search_path_done = False


def _import_search_path() -> None:
    """Import each module or file named in SKILLGRAPH_PLUGINS once; failures are logged."""
    global _search_path_done
    if _search_path_done:
        return
    _search_path_done = True
    for item in filter(None, os.environ.get("SKILLGRAPH_PLUGINS", "").split(os.pathsep)):
        try:
            if item.endswith(".py"):
                path = Path(item).resolve()
                spec = importlib.util.spec_from_file_location(f"skillgraph_plugin_{path.stem}", path)
                if spec is None or spec.loader is None:
                    raise ImportError(f"cannot load {path}")
                spec.loader.exec_module(importlib.util.module_from_spec(spec))
            else:
                importlib.import_module(item)
        except Exception as e:
            log.warning("skipping plugin %s from SKILLGRAPH_PLUGINS: %s", item, e)


def _origin_of(obj: Any) -> str:
    mod = getattr(obj, "__module__", None) or type(obj).__module__
    return f"{mod}.{getattr(obj, '__qualname__', type(obj).__qualname__)}"


def _adapt_skill(name: str, obj: Any):
    from skillgraph.skill import Skill

    inst = obj() if isinstance(obj, type) else obj
    if not isinstance(inst, Skill):
        raise RegistryError(f"skill {name!r} must be a Skill subclass or instance, got {obj!r}")
    if getattr(inst, "name", None) != name:
        raise RegistryError(
            f"skill registered as {name!r} declares name {getattr(inst, 'name', None)!r}"
        )
    return inst


def _adapt_planner(name: str, obj: Any):
    if not callable(obj):
        raise RegistryError(f"planner {name!r} must be a class or factory, got {obj!r}")
    return obj


def _adapt_robot(name: str, obj: Any) -> Path:
    path = Path(obj() if callable(obj) else obj)
    if path.is_dir():
        path = path / "profile.toml"
    return path


skills: Registry = Registry("skill", "skillgraph.skills", _adapt_skill)
planners: Registry = Registry("planner", "skillgraph.planners", _adapt_planner)
robots: Registry[Path] = Registry("robot", "skillgraph.robots", _adapt_robot)


def register_skill(cls: type[T]) -> type[T]:
    """Class decorator: register a Skill subclass under its ``name``."""
    skills.register(cls.name, cls)
    return cls


def register_planner(name: str) -> Callable[[type[T]], type[T]]:
    """Class decorator: register a planner class under ``name``."""

    def deco(cls: type[T]) -> type[T]:
        planners.register(name, cls)
        return cls

    return deco


def load_robot(name_or_path: str | Path):
    """A registered robot by name, or a ``profile.toml`` (or its folder) by path."""
    from skillgraph.robot import load_profile

    text = str(name_or_path)
    if text in robots:
        return load_profile(robots.get(text))
    p = Path(text)
    if p.suffix == ".toml" or p.is_dir() or p.exists():
        return load_profile(p)
    raise UnknownNameError("robot", text, robots.names())
