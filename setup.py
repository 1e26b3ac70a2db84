"""Package discovery only (everything else is in pyproject.toml).

The ``cli/`` and ``calib/`` folders install under other import names (``sedift_cli``,
``sedift_calib``; see ``[tool.setuptools.package-dir]``), which pyproject's ``find`` cannot
express together with the sub-packages of ``sedift_data`` and ``sedift_model``.
"""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["sedift_data", "sedift_data.*", "sedift_model", "sedift_model.*"]),
        "sedift_cli",
        "sedift_calib",
    ]
)
