"""Lazy package attributes (PEP 562): a public name loads its module when first used.

A package ``__init__`` that re-exports names from heavy modules (Pinocchio, cvxpy, scipy.stats)
lists them once as ``{submodule: names}`` and binds the two hooks this module makes::

    __getattr__, __dir__ = lazy_exports(__name__, {"model": ("Device", "Setting"), ...})

``from exodesign.device import Device`` then works as before, but ``import exodesign`` and the
command line's ``--help`` do not pay for modules they never touch. Type checkers see the
names through an ``if TYPE_CHECKING:`` block of ordinary imports beside the mapping.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, Iterable[str]]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package`` for its lazy ``exports``.

    Args:
        package: the package's ``__name__``.
        exports: submodule (relative to ``package``) → the public names it defines.

    Returns:
        ``(__getattr__, __dir__)``; a loaded name is cached in the package's namespace.
    """
    table = {name: module for module, names in exports.items() for name in names}

    def getattr_(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def dir_() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(table))

    return getattr_, dir_
