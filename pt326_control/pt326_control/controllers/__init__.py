"""The controllers the graph can run, by name: the registry.

The controller node's ``form`` parameter picks one of these; the experiment, ``tune`` and the
benchmarks look controllers up here too, so none of them names a law directly. Each entry is
``name: "module:Class"`` (imported when first used), a subclass of
:class:`~.base.Controller`. Other packages add laws through the ``pt326_control.controllers``
entry-point group (``setup.py``: ``entry_points={"pt326_control.controllers":
["mpc = my_pkg.mpc:MPC"]}``), and a running process (a test, a notebook) with :func:`register`.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from pt326_control.controllers.base import ConfigError, Controller, ControlStep
from pt326_sim.parameter_schema import Schema

#: The built-in laws. A new law: one module, one line here.
BUILTIN = {
    "positional": "pt326_control.controllers.positional_pi:PositionalSwitchingPI",
    "velocity": "pt326_control.controllers.velocity_pi:VelocitySwitchingPI",
    "predictive": "pt326_control.controllers.predictive_pi:PredictiveSwitchingPI",
}
DEFAULT_FORM = "positional"
ENTRY_POINT_GROUP = "pt326_control.controllers"

_registered: dict[str, type[Controller]] = {}


def register(name: str, cls: type[Controller]) -> None:
    """Make ``cls`` available as ``form: name`` in this process."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f"{cls!r} is not a Controller subclass")
    _registered[name] = cls


def unregister(name: str) -> None:
    _registered.pop(name, None)


def _entries() -> dict[str, str]:
    found = {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}
    return {**found, **BUILTIN}


def forms() -> tuple[str, ...]:
    """Every controller name known in this process."""
    return tuple(dict.fromkeys([*BUILTIN, *_entries(), *_registered]))


def controller_class(name: str) -> type[Controller]:
    if name in _registered:
        return _registered[name]
    target = _entries().get(name)
    if target is None:
        raise ConfigError(f"unknown controller form {name!r}; known: {', '.join(forms())}")
    module, _, attr = target.partition(":")
    cls = getattr(importlib.import_module(module), attr)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(f"{target} (form {name!r}) is not a Controller")
    return cls


def make_controller(name: str, values: dict):
    """The controller ``name`` built from parameter values (raises ConfigError)."""
    cls = controller_class(name)
    return cls(cls.config_from_parameters(values))


def all_parameters() -> Schema:
    """The parameters of every known law, once each (a name two laws share must be declared
    the same way by both): what the controller node declares, so ``form`` can change at run
    time."""
    params: dict = {}
    for name in forms():
        for p in controller_class(name).parameters:
            if p.name in params and params[p.name] != p:
                raise TypeError(f"controller {name!r} declares parameter {p.name} differently "
                                "from another controller")
            params.setdefault(p.name, p)
    return Schema(tuple(params.values()), "controller")


__all__ = ["BUILTIN", "DEFAULT_FORM", "ConfigError", "ControlStep", "Controller",
           "all_parameters", "controller_class", "forms", "make_controller", "register",
           "unregister"]
