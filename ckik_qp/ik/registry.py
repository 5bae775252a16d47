"""Strategy names -> classes: registered ones, ``"module:Class"`` plugins, and the entry-point group.

A name resolves, in this order, to

1. a class registered with :meth:`StrategyRegistry.register` (the package's own
   strategies: one line each in ``solvers/__init__.py``);
2. ``"module:Class"``: ``Class`` imported from ``module`` (importable on
   ``PYTHONPATH``), which must subclass :class:`~ckik_qp.ik.strategy.Strategy`;
3. an entry point of the group :data:`ENTRY_POINT_GROUP` (``ckik_qp.strategies``)
   with that name, declared by an installed distribution, e.g. in its
   ``pyproject.toml``::

       [project.entry-points."ckik_qp.strategies"]
       my_strategy = "my_package.strategies:MyStrategy"

A resolved plugin class is registered under its own :attr:`Strategy.name`, so
records name it as they name the package's strategies.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Mapping
from typing import Any

from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.ik.strategy import Strategy

#: The entry-point group strategies of other distributions are declared in.
ENTRY_POINT_GROUP = "ckik_qp.strategies"
#: The package whose ``REGISTRY`` builds the strategies named by a spec where the core takes
#: "a strategy instance or spec" (:func:`ckik_qp.step`, :class:`ckik_qp.Controller`).
DEFAULT_REGISTRY_MODULE = "solvers"


def entry_point_names() -> list[str]:
    """Names declared in the :data:`ENTRY_POINT_GROUP` group by installed distributions."""
    return sorted({ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)})


def _check_class(cls: Any, spec: str, field: str) -> type[Strategy]:
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise InvalidInput(field, spec, "a subclass of ckik_qp.Strategy")
    if not cls.name:
        raise InvalidInput(field, spec, "a Strategy subclass with a non-empty `name`")
    if cls.compiled_step is Strategy.compiled_step and cls.compute is Strategy.compute:
        raise InvalidInput(field, spec, "a Strategy subclass that defines compiled_step() or compute()")
    return cls


def import_class(spec: str, field: str = "strategy") -> type[Strategy]:
    """The class named by ``"module:Class"``."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise InvalidInput(field, spec, "'module:Class' with both parts non-empty")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise InvalidInput(field, spec, f"an importable module (importing {module_name!r} failed: {e})") from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise InvalidInput(field, spec, f"a class defined in module {module_name!r} (it has no {part!r})")
        obj = getattr(obj, part)
    return _check_class(obj, spec, field)


def load_entry_point(name: str, field: str = "strategy") -> type[Strategy] | None:
    """The class the entry point ``name`` of :data:`ENTRY_POINT_GROUP` names, or ``None`` if none does."""
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            try:
                cls = ep.load()
            except (ImportError, AttributeError) as e:
                raise InvalidInput(field, name, f"a loadable entry point ({ep.value!r} failed: {e})") from None
            return _check_class(cls, name, field)
    return None


class StrategyRegistry:
    """Name -> strategy class, with plugin resolution and construction from config mappings."""

    def __init__(self) -> None:
        self._classes: dict[str, type[Strategy]] = {}
        self._builtin: list[str] = []

    def register(self, cls: type[Strategy]) -> type[Strategy]:
        """Add a strategy class under ``cls.name`` (usable as a decorator)."""
        _check_class(cls, getattr(cls, "__name__", repr(cls)), "Strategy")
        self._classes[cls.name] = cls
        if cls.name not in self._builtin:  # registering a name again replaces its class, listed once
            self._builtin.append(cls.name)
        return cls

    def names(self) -> list[str]:
        """The package's registered names, in registration order (plugins are not listed)."""
        return list(self._builtin)

    def known(self) -> list[str]:
        """Registered names, then plugin names resolved so far and entry-point names."""
        extra = [n for n in self._classes if n not in self._builtin]
        extra += [n for n in entry_point_names() if n not in self._classes]
        return self.names() + extra

    def get(self, name: Any, field: str = "strategy") -> type[Strategy]:
        """The class ``name`` resolves to (module docstring); plugins are registered on first use."""
        if isinstance(name, str):
            cls = self._classes.get(name)
            if cls is not None:
                return cls
            cls = import_class(name, field) if ":" in name else load_entry_point(name, field)
            if cls is not None:
                known = self._classes.get(cls.name)
                if known is not None and known is not cls:
                    raise InvalidInput(field, name, f"a strategy whose name is not already taken ({cls.name!r} is)")
                self._classes[cls.name] = cls
                return cls
        raise UnknownName(field, name, self.known(), "registered strategies, 'module:Class' or an entry point")

    def create(self, spec: Any, *, defaults: Mapping[str, Any] | None = None, field: str = "strategy") -> Strategy:
        """Build a strategy from a name or a mapping ``{name: ..., <parameter>: ...}``.

        Args:
            spec: ``"drm"``, ``"my_module:MyStrategy"`` or ``{"name": "drm", "damping": 1e-4}``.
            defaults: Parameter values used where ``spec`` gives none and the
                strategy accepts them (e.g. the settings' ``damping``).
            field: Name used in error messages.
        """
        if isinstance(spec, str):
            name, params = spec, {}
        elif isinstance(spec, Mapping):
            params = dict(spec)
            if "name" not in params:
                raise InvalidInput(
                    f"{field}.name", None, "the name of a registered strategy: " + ", ".join(self.names())
                )
            name = params.pop("name")
        else:
            raise InvalidInput(field, spec, "a strategy name or a mapping {name: ..., <parameter>: ...}")
        cls = self.get(name, f"{field}.name" if isinstance(spec, Mapping) else field)
        valid = cls.parameter_names()
        for key in params:
            if key not in valid:
                raise UnknownName(f"{field}.{key}", key, list(valid), f"parameters of {name!r}")
        merged = {k: v for k, v in (defaults or {}).items() if k in valid}
        merged.update(params)
        try:
            return cls(**merged)
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field}", e.value, e.expected) from None


def default_registry() -> StrategyRegistry:
    """The registry of :data:`DEFAULT_REGISTRY_MODULE` (the package's strategies and every plugin)."""
    registry = getattr(importlib.import_module(DEFAULT_REGISTRY_MODULE), "REGISTRY", None)
    if not isinstance(registry, StrategyRegistry):
        raise TypeError(f"{DEFAULT_REGISTRY_MODULE}.REGISTRY is not a StrategyRegistry")
    return registry
