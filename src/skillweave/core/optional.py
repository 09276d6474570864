"""Optional dependencies: import a module that belongs to a pip extra, or say which extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType


class MissingExtraError(ImportError):
    """An optional dependency is missing or unusable; the message names the extra that provides it."""


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingExtraError` naming ``pip install 'skillweave[extra]'``.

    Args:
        module: importable name, e.g. ``"pyarrow.parquet"``.
        extra: the pyproject extra that installs it, e.g. ``"data"``.
        purpose: what needs it, for the message ("LeRobot datasets").
    """
    try:
        return importlib.import_module(module)
    except ImportError as e:  # also a wheel that refuses this NumPy (pyarrow >= 26 needs NumPy 2)
        raise MissingExtraError(
            f"{purpose} need the optional package {module.split('.')[0]!r}, which could not be imported ({e}); "
            f"install it with: pip install 'skillweave[{extra}]'"
        ) from e
