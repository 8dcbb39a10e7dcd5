"""The controllers the graph can run, by name: the registry.

The controller node's ``form`` parameter picks one of these; the experiment, ``tune`` and the
benchmarks look controllers up here too, so none of them names a law directly. Each entry is
``name: "module:Class"`` (imported when first used), a subclass of
:class:`~.base.Controller`, which says what it supports: its parameters (its config's fields),
whether it is tunable and with which tuner (``tuner``; ``tune --form`` offers only those).
Other packages add laws through the ``pt326_control.controllers`` entry-point group
(``setup.py``: ``entry_points={"pt326_control.controllers": ["mpc = my_pkg.mpc:MPC"]}``),
and a running process (a test, a notebook) with :func:`register`.
"""

from __future__ import annotations

import importlib
from dataclasses import replace
from importlib.metadata import entry_points

from pt326_control.controllers.base import ConfigError, Controller, ControlStep
from pt326_sim.parameter_schema import Schema

#: The built-in laws. A new law: one module, one line here.
BUILTIN = {
    "positional": "pt326_control.controllers.positional_pi:PositionalSwitchingPI",
    "velocity": "pt326_control.controllers.velocity_pi:VelocitySwitchingPI",
    "predictive": "pt326_control.controllers.predictive_pi:PredictiveSwitchingPI",
}
#: The law the controller node runs unless told otherwise: the main job's (params/pt326.yaml
#: names it too, as a deployed file should)
DEFAULT_FORM = "predictive"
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


def _declaration_order() -> list[str]:
    """The default law first, then the others as registered: the order in which laws declare
    the parameters they share."""
    return list(dict.fromkeys([DEFAULT_FORM, *forms()]))


def _declarations(reserved) -> tuple[dict, list[str]]:
    params: dict = {}
    conflicts = []
    for name in _declaration_order():
        for p in controller_class(name).parameters:
            if p.name in reserved:
                conflicts.append(f"controller {name!r} declares {p.name}, which the loop "
                                 "declares: the loop's declaration holds")
            elif p.name not in params:
                params[p.name] = (name, p)
            elif replace(p, default=params[p.name][1].default) != params[p.name][1]:
                first = params[p.name][0]
                conflicts.append(f"controller {name!r} declares {p.name} differently from "
                                 f"{first!r}: the declaration of {first!r} holds")
    return {n: p for n, (_, p) in params.items()}, conflicts


def all_parameters(reserved=()) -> Schema:
    """The parameters of every known law, once each: what the controller node declares, so
    ``form`` can change at run time. The rule for a name several declare: the loop's
    ``reserved`` names (``output_limits``, ``sample_time``) are the loop's alone; among the
    laws, the first declaration holds, the default law's first, then in registry order (so a
    default two laws give differently is the default law's). A law whose declaration differs
    (another type, description or bounds) is still checked by its own config on construction
    when it runs, so it refuses, with its reason, a value it cannot use;
    :func:`parameter_conflicts` lists every such difference."""
    params, _ = _declarations(set(reserved))
    return Schema(tuple(params.values()), "controller")


def parameter_conflicts(reserved=()) -> list[str]:
    """Where a law's declaration of a parameter is not the one the node uses (see
    :func:`all_parameters`), one line each."""
    return _declarations(set(reserved))[1]


def summary(name: str) -> str:
    """What law ``name`` is, in a few words (its class's ``summary``, else its docstring's
    first line)."""
    cls = controller_class(name)
    text = cls.summary or (cls.__doc__ or name).strip().splitlines()[0]
    return text.rstrip(".")


def tunable_forms() -> tuple[str, ...]:
    """The laws with a tuner: what ``tune --form`` offers."""
    return tuple(n for n in forms() if controller_class(n).tuner)


def tuner_of(name: str):
    """The tuner of law ``name`` (see ``pt326_identification.tuning.tuner``), or
    :class:`ConfigError` saying why there is none."""
    cls = controller_class(name)
    if not cls.tuner:
        raise ConfigError(f"form {name!r} has no tuner (not tunable); tunable forms: "
                          f"{', '.join(tunable_forms())}")
    module, _, attr = cls.tuner.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"form {name!r}: its tuner {cls.tuner} cannot be loaded: {exc}") \
            from None


__all__ = ["BUILTIN", "DEFAULT_FORM", "ConfigError", "ControlStep", "Controller",
           "all_parameters", "controller_class", "forms", "make_controller",
           "parameter_conflicts", "register", "summary", "tunable_forms", "tuner_of",
           "unregister"]
