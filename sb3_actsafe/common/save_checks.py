"""Which algorithm saved a zip: a clear error before SB3's ``load`` fails inside another class's constructor."""

from __future__ import annotations

import io
import json
import pathlib
import zipfile
from typing import Any

#: the policy modules of the zips saved before :data:`SAVED_BY` was written, and the algorithms they belong to
_POLICY_MODULES = {"sb3_actsafe.actsafe.policies": "ActSafe"}
#: the data entry that names the class that saved a zip
SAVED_BY = "saved_by"


def saved_data(path: str | pathlib.Path | io.BufferedIOBase) -> dict[str, Any] | None:
    """The ``data`` entry of the SB3 zip at ``path`` as JSON, or None when it cannot be read (a path that is not a
    readable zip is left for SB3's ``load`` to report)."""
    try:
        if isinstance(path, str | pathlib.Path):
            path = pathlib.Path(path)
            if not path.exists() and path.with_suffix(".zip").exists():
                path = path.with_suffix(".zip")
        with zipfile.ZipFile(path) as archive:
            data: dict[str, Any] = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    finally:
        if hasattr(path, "seek"):
            path.seek(0)
    return data


def saved_algorithm(path: str | pathlib.Path | io.BufferedIOBase) -> str | None:
    """The name of the algorithm class that saved the SB3 zip at ``path``, or None when it cannot be told.

    Zips of this package name it in their data (:data:`SAVED_BY`). For older ones it is inferred: ActSafe from its
    policy's module, PPOLagrangian from its ``lagrangian``, CPO from its conjugate-gradient settings; any other zip is
    named by its policy's module.
    """
    data = saved_data(path)
    if data is None:
        return None
    if isinstance(data.get(SAVED_BY), str):
        return data[SAVED_BY]
    module = data.get("policy_class", {}).get("__module__") if isinstance(data.get("policy_class"), dict) else None
    if module in _POLICY_MODULES:
        return _POLICY_MODULES[module]
    if module == "sb3_actsafe.common.policies":
        return "PPOLagrangian" if "lagrangian" in data else "CPO" if "cg_max_steps" in data else None
    return f"an algorithm whose policy is in {module}" if module else None


def check_saved_by(cls: type, path: str | pathlib.Path | io.BufferedIOBase) -> None:
    """Raise a ``ValueError`` naming the class that saved ``path`` when it is not ``cls``.

    :param cls: the class whose ``load`` was called
    :param path: the zip
    """
    saved = saved_algorithm(path)
    if saved is not None and saved != cls.__name__:
        hint = f" Load it with {saved}.load(...)." if saved.isidentifier() else ""
        raise ValueError(f"{path} was saved by {saved}, not by {cls.__name__}, so {cls.__name__}.load cannot read it.{hint}")
