"""sedift_model: the Se-DIFT network, training, prediction and evaluation (torch).

Reads shards only through ``sedift_data``'s public reader. Public names are re-exported lazily,
so that ``import sedift_model`` does not import torch until a name that needs it is used.
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> module that defines it
_LAZY: dict[str, str] = {}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sedift_model' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
