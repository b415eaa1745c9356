"""Names of a package imported from its submodules on first use (PEP 562), so that a command that does not need
them (`amarlc explain`) does not load what they import (numpy, the search engine)."""

from __future__ import annotations

import importlib
from typing import Any, Callable, MutableMapping


def lazy_names(package: str, namespace: MutableMapping[str, Any],
               modules: dict[str, tuple[str, ...]]) -> Callable[[str], Any]:
    """The package's module `__getattr__`: `modules` maps a submodule of `package` to the names it provides; a
    name is imported once, then kept in `namespace` (the package's globals) like any other."""
    where = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module '{package}' has no attribute '{name}'")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    return __getattr__
