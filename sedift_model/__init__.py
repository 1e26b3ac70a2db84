"""sedift_model: the Se-DIFT network, training, prediction and evaluation (torch).

Reads shards only through ``sedift_data``'s public reader. Public names are re-exported lazily,
so that ``import sedift_model`` does not import torch until a name that needs it is used.
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> module that defines it
_LAZY: dict[str, str] = {
    # evaluation and prediction (the function is sedift_model.evaluate.evaluate: the name
    # sedift_model.evaluate is the sub-package)
    "EvaluationConfig": "sedift_model.evaluate.evaluate",
    "EvaluationReport": "sedift_model.evaluate.report",
    "MatchingConfig": "sedift_model.evaluate.matching",
    "auc": "sedift_model.evaluate.roc",
    "compare_reports": "sedift_model.evaluate.compare",
    "eer": "sedift_model.evaluate.roc",
    "match_features": "sedift_model.evaluate.matching",
    "match_images": "sedift_model.evaluate.matching",
    "read_report": "sedift_model.evaluate.report",
    "roc_curve": "sedift_model.evaluate.roc",
}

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
