"""Make safety-gymnasium 1.0.0 importable on Python >= 3.11, for OmniSafe's peer venv (no sb3_actsafe here).

safety-gymnasium 1.0.0 declares dataclass fields such as ``color: np.array = COLOR['goal']``
(``safety_gymnasium/assets/geoms/*.py``, ``free_geoms``, ``mocaps``). From Python 3.11 on, :mod:`dataclasses` rejects a
default whose class is unhashable, so ``import safety_gymnasium`` (and with it ``import omnisafe``) fails with
``ValueError: mutable default <class 'numpy.ndarray'> for field color is not allowed: use default_factory``.

:func:`install` puts a :data:`sys.meta_path` finder in front of the import system. It wraps the loader of
``safety_gymnasium.assets.color`` and ``safety_gymnasium.assets.group``: right after such a module has run, the
ndarray values of its module-level dicts (``COLOR``) are replaced by views of :class:`HashableArray`, an ndarray
subclass hashed by identity. Data, dtype and every array operation stay the same, and the defaults are shared by all
instances exactly as on Python 3.10, where the import works unchanged. Nothing of safety-gymnasium or OmniSafe is
edited on disk. It is the same fix as the project's ``sb3_actsafe/envs/safety_gymnasium.py``, written again here
because the peer venv must not import sb3_actsafe. Call :func:`install` before the first ``import omnisafe``
(``run.py`` does). Delete this file once a safety-gymnasium release fixes its dataclass defaults and the peer pins it.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np

TARGETS = frozenset({"safety_gymnasium.assets.color", "safety_gymnasium.assets.group"})


class HashableArray(np.ndarray):
    """An ndarray hashed by identity, so Python >= 3.11 accepts it as a dataclass field default."""

    def __hash__(self) -> int:  # type: ignore[override]
        return id(self)


def make_hashable(module: ModuleType) -> None:
    """Replace the ndarray values of ``module``'s module-level dicts by :class:`HashableArray` views, in place."""
    for value in list(vars(module).values()):
        if isinstance(value, dict):
            for key, item in value.items():
                if isinstance(item, np.ndarray) and not isinstance(item, HashableArray):
                    value[key] = item.view(HashableArray)


class _Loader(importlib.abc.Loader):
    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        make_hashable(module)

    def __getattr__(self, name: str) -> Any:  # get_source, get_filename, ... for tracebacks
        return getattr(self._loader, name)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in TARGETS:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _Loader(spec.loader)  # type: ignore[arg-type]
        return spec


def install() -> bool:
    """Install the finder if this Python needs it and safety_gymnasium is not imported yet (idempotent).

    :return: whether the finder is active after the call
    """
    if any(isinstance(finder, _Finder) for finder in sys.meta_path):
        return True
    if sys.version_info < (3, 11) or "safety_gymnasium" in sys.modules:
        return False
    for name in TARGETS:  # left behind by an earlier, failed import: patch them so a retry works
        if name in sys.modules:
            make_hashable(sys.modules[name])
    sys.meta_path.insert(0, _Finder())
    return True
