"""``sedift predict``: apply a trained network to captures, plain images or a dataset split.

``predict(config)`` (module ``run``, which documents the inputs and outputs) takes a
:class:`PredictConfig` and returns a :class:`PredictResult`; ``inputs`` resolves the inputs,
``outputs`` writes the files. (``sedift_model.predict`` is the sub-package; the function is
``sedift_model.predict.predict``.)
"""

from sedift_model.predict.config import PredictConfig, Predicted, PredictResult
from sedift_model.predict.outputs import CSV_NAME
from sedift_model.predict.run import predict

__all__ = ["CSV_NAME", "PredictConfig", "PredictResult", "Predicted", "predict"]
