"""sedift_data: calibrate an RGB-thermal rig, read radiometric captures, build HDF5 shards.

Public names are re-exported lazily (``lazy_loader``, the scikit-image pattern), so that
``import sedift_data`` stays cheap (no OpenCV, pandas or h5py until a name that needs them is
used). ``__init__.pyi`` lists every public name with the submodule that defines it: it is both
what type checkers read (real signatures, not ``Any``) and what the lazy loader imports from.
These names are the package's face: the CLI imports sedift_data only from here (and
``sedift_model`` from here and the kernel modules ``errors``, ``atomic``, ``serde``,
``progress``; tests/test_boundaries.py checks both).
This package never imports torch or click.
"""

from importlib.metadata import PackageNotFoundError, version

import lazy_loader

try:
    __version__ = version("sedift")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__getattr__, __dir__, _lazy_all = lazy_loader.attach_stub(__name__, __file__)
__all__ = sorted([*_lazy_all, "__version__"])
