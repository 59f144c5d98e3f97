"""Compass-gait bipedal walker driven by the IPMC linear actuator (chapter §8.4).

* :class:`WalkerParams` — geometry and masses, presets ``chapter()``,
  ``chapter_experimental()``, ``goswami()``.
* Drives: :class:`SquareWave` (clock), :class:`StanceAngleSwitch` (state-switched),
  :class:`Passive`, or a callable ``(t, state) -> V``.
* :func:`simulate_walk` → :class:`WalkResult` (time series, per-step table, falls, summary).
* :func:`walk_study` → :class:`WalkStudy`: a walk and (optionally) its gait, the quantities of
  each named apart (what ``ipmc walk`` prints).
* :class:`StrideMap` — the post-impact return map; :func:`find_gait` → :class:`Gait`.
* :func:`entrainment_map` — period × amplitude map of stable gaits.
* :func:`doping_effect` → :class:`DopingEffect` — does the counterion change the walker?
  :func:`design_for_doping` → :class:`DesignSearch` — search designs on which it does;
  :class:`WalkerDesign` — a design file (params + actuator units).

Examples
--------
>>> from ipmc.walker import WalkerParams, SquareWave, simulate_walk
>>> from ipmc.actuator import LinearActuator
>>> r = simulate_walk(WalkerParams.chapter(), LinearActuator(n_parallel=4, n_series=3),
...                   SquareWave(period=0.44, amplitude=2.5), n_steps=10)
>>> r.fell
False
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ipmc.walker.coupling import COUPLINGS, build_coupling
    from ipmc.walker.design import DesignSearch, WalkerDesign, design_for_doping
    from ipmc.walker.doping_effect import DopingEffect, doping_effect
    from ipmc.walker.drives import Passive, SquareWave, StanceAngleSwitch
    from ipmc.walker.gait import Gait, find_gait, jacobian
    from ipmc.walker.map import CHAPTER_SLICE, StrideMap
    from ipmc.walker.params import WalkerParams
    from ipmc.walker.simulate import WalkResult, default_x0, simulate_walk
    from ipmc.walker.study import WalkStudy, walk_study

#: Where each public name lives. The submodules load on first use of one of their names
#: (PEP 562), so ``import ipmc.walker`` costs nothing and ``ipmc walk`` never loads pandas
#: or the design search (start-up, issue 15).
_HOME: dict[str, str] = {
    "COUPLINGS": "coupling",
    "build_coupling": "coupling",
    "DesignSearch": "design",
    "WalkerDesign": "design",
    "design_for_doping": "design",
    "DopingEffect": "doping_effect",
    "doping_effect": "doping_effect",
    "Passive": "drives",
    "SquareWave": "drives",
    "StanceAngleSwitch": "drives",
    "Gait": "gait",
    "find_gait": "gait",
    "jacobian": "gait",
    "CHAPTER_SLICE": "map",
    "StrideMap": "map",
    "WalkerParams": "params",
    "WalkResult": "simulate",
    "default_x0": "simulate",
    "simulate_walk": "simulate",
    "WalkStudy": "study",
    "walk_study": "study",
}

__all__ = [
    "CHAPTER_SLICE",
    "COUPLINGS",
    "DesignSearch",
    "DopingEffect",
    "Gait",
    "Passive",
    "SquareWave",
    "StanceAngleSwitch",
    "StrideMap",
    "WalkResult",
    "WalkStudy",
    "WalkerDesign",
    "WalkerParams",
    "build_coupling",
    "default_x0",
    "design_for_doping",
    "doping_effect",
    "find_gait",
    "jacobian",
    "simulate_walk",
    "walk_study",
]


def __getattr__(name: str) -> object:
    home = _HOME.get(name)
    if home is None:
        try:  # a submodule not imported yet (``ipmc.walker.design`` as an attribute)
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


#: Public names that are also the name of a submodule: the name means the function.
_SHADOWED = frozenset({"doping_effect"})


class _Package(types.ModuleType):
    """This package; loading the submodule ``doping_effect`` keeps the name the function.

    The import system binds every submodule it loads on its package (``setattr``); with the
    names loaded lazily, loading :mod:`ipmc.walker.doping_effect` (e.g. through the design
    module) would otherwise turn ``ipmc.walker.doping_effect`` into the module.
    """

    def __setattr__(self, name: str, value: object) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            if value.__name__ == f"{__name__}.{name}":
                return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
