"""The RGB-thermal rig: two pinhole cameras, their relative pose, homographies, the rig file.

Frames and conventions (design.md section 4):

* ``X_thermal = R @ X_rgb + t``: ``R`` is the thermal_from_rgb rotation, ``t`` in metres.
* Cameras are kept in the images' STORED orientation (a FLIR One Pro stores portrait images:
  visible 1080x1440, thermal 480x640 W x H). :meth:`Rig.rotated` gives the rig of the images
  rotated by quarter turns (``np.rot90`` convention) and :meth:`Rig.scaled` the rig for other
  image sizes.
* Pixel-centre convention of OpenCV: integer pixel coordinates are pixel centres, so the
  image spans ``[-0.5, w - 0.5]``. Scaling an image of width ``w`` to ``w'`` (``s = w'/w``)
  maps ``x -> s * (x + 0.5) - 0.5``; :meth:`Camera.scaled` applies exactly that to ``K``.
* Distortion is OpenCV's ``(k1, k2, p1, p2, k3)`` on normalised coordinates; homographies act
  on UNDISTORTED pixel coordinates.
* ``rgb_from_thermal`` is the paper's infinite homography ``H = M1 R M2^-1`` (eq. projcorrectiona)
  with ``M1`` the RGB and ``M2`` the thermal intrinsics and ``R`` the rgb_from_thermal rotation
  (``R.T`` here). It is exact for points at infinity; :func:`sedift_data.parallax.parallax_bound_px`
  bounds the error for near points and :meth:`Rig.thermal_from_rgb_plane` is exact on a plane.

Rig file (JSON, schema 1)::

    {"schema": 1, "rgb": {"K": 3x3, "dist": [k1,k2,p1,p2,k3], "size": [w, h]},
     "thermal": {same}, "R": 3x3, "t": [x, y, z], "rms": {...}, "std": {...}, "board": {...},
     "views": {"used": [...], "rejected": {name: reason}}, "parallax": {...},
     "source": "board" | "factory-pip" | "nominal" | "truth", "opencv": version, ...}
"""

from __future__ import annotations

import importlib.resources
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.atomic import atomic_write_text
from sedift_data.camera import Array, Camera, frozen_array
from sedift_data.errors import RigFileError

__all__ = [
    "RIG_SCHEMA_VERSION",
    "Camera",
    "Rig",
    "available_rigs",
    "read_rig",
    "write_rig",
]

RIG_SCHEMA_VERSION = 1
RigSource = Literal["board", "factory-pip", "nominal", "truth"]
_SOURCES = ("board", "factory-pip", "nominal", "truth")
_CALIB_PACKAGE = "sedift_calib"


def _check_rotation(R: Array) -> None:
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"R must be a rotation matrix (orthonormal, det +1), got {R.tolist()}")


@dataclass(frozen=True, kw_only=True, eq=False)
class Rig:
    """An RGB camera and a thermal camera with their relative pose and provenance.

    Attributes:
        rgb: the visible camera.
        thermal: the thermal camera.
        R: (3, 3) thermal_from_rgb rotation: ``X_thermal = R @ X_rgb + t``.
        t: (3,) thermal_from_rgb translation in metres.
        source: how the rig was obtained.
        rms: reprojection RMS values in px (``rgb``, ``thermal``, ``stereo``).
        std: standard deviations of estimated parameters (same units as the parameters).
        board: the calibration board description.
        views: ``{"used": [...], "rejected": {name: reason}}``.
        parallax: the parallax table (see :func:`sedift_data.parallax.parallax_table`).
        opencv: OpenCV version that computed it, if any.
        notes: free text (assumptions, provenance details).
        extra: any further JSON-ready fields, written as they are.
    """

    rgb: Camera
    thermal: Camera
    R: Array = field(default_factory=lambda: np.eye(3))
    t: Array = field(default_factory=lambda: np.zeros(3))
    source: RigSource = "nominal"
    rms: dict[str, float] = field(default_factory=dict)
    std: dict[str, Any] = field(default_factory=dict)
    board: dict[str, Any] = field(default_factory=dict)
    views: dict[str, Any] = field(default_factory=lambda: {"used": [], "rejected": {}})
    parallax: dict[str, Any] = field(default_factory=dict)
    opencv: str | None = None
    notes: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.rgb, Camera) or not isinstance(self.thermal, Camera):
            raise ValueError("rgb and thermal must be Camera objects")
        R = frozen_array(self.R, (3, 3), "R")
        _check_rotation(R)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", frozen_array(self.t, (3,), "t"))
        if self.source not in _SOURCES:
            raise ValueError(f"source must be one of {_SOURCES}, got {self.source!r}")

    # -- geometry --------------------------------------------------------------------------
    @property
    def baseline_m(self) -> float:
        """Distance between the two optical centres, metres."""
        return float(np.linalg.norm(self.t))

    def scaled(
        self,
        *,
        rgb_size_wh: tuple[int, int] | None = None,
        thermal_size_wh: tuple[int, int] | None = None,
    ) -> Rig:
        """The rig for resized images (pose unchanged, intrinsics scaled)."""
        return replace(
            self,
            rgb=self.rgb if rgb_size_wh is None else self.rgb.scaled(rgb_size_wh),
            thermal=self.thermal
            if thermal_size_wh is None
            else self.thermal.scaled(thermal_size_wh),
        )

    def rotated(self, quarter_turns: int) -> Rig:
        """The rig of both images rotated like ``np.rot90(image, quarter_turns)``.

        E.g. ``rig.rotated(1)`` turns a FLIR One Pro's stored portrait images into landscape.
        """
        rgb, Q_rgb = self.rgb.rotated(quarter_turns)
        thermal, Q_th = self.thermal.rotated(quarter_turns)
        return replace(self, rgb=rgb, thermal=thermal, R=Q_th @ self.R @ Q_rgb.T, t=Q_th @ self.t)

    def _cameras(
        self, rgb_size_wh: tuple[int, int] | None, thermal_size_wh: tuple[int, int] | None
    ) -> tuple[Camera, Camera]:
        rgb = self.rgb if rgb_size_wh is None else self.rgb.scaled(rgb_size_wh)
        th = self.thermal if thermal_size_wh is None else self.thermal.scaled(thermal_size_wh)
        return rgb, th

    def rgb_from_thermal(
        self,
        *,
        rgb_size_wh: tuple[int, int] | None = None,
        thermal_size_wh: tuple[int, int] | None = None,
    ) -> Array:
        """The infinite homography, thermal pixels -> RGB pixels (paper eq. projcorrectiona).

        ``H = K_rgb @ R.T @ inv(K_thermal)`` on undistorted pixel coordinates.

        Args:
            rgb_size_wh: RGB image size the result maps into (default: the calibrated size);
                intrinsics are scaled by :meth:`Camera.scaled`.
            thermal_size_wh: thermal image size the result maps from (default: calibrated).

        Returns:
            (3, 3) float64, normalised so that ``H[2, 2] == 1``.
        """
        rgb, th = self._cameras(rgb_size_wh, thermal_size_wh)
        H = rgb.K @ self.R.T @ np.linalg.inv(th.K)
        return np.asarray(H / H[2, 2], dtype=np.float64)

    def thermal_from_rgb(
        self,
        *,
        rgb_size_wh: tuple[int, int] | None = None,
        thermal_size_wh: tuple[int, int] | None = None,
    ) -> Array:
        """The infinite homography, RGB pixels -> thermal pixels (inverse of rgb_from_thermal)."""
        rgb, th = self._cameras(rgb_size_wh, thermal_size_wh)
        H = th.K @ self.R @ np.linalg.inv(rgb.K)
        return np.asarray(H / H[2, 2], dtype=np.float64)

    def thermal_from_rgb_plane(
        self,
        depth_m: float,
        *,
        normal: npt.ArrayLike = (0.0, 0.0, 1.0),
        rgb_size_wh: tuple[int, int] | None = None,
        thermal_size_wh: tuple[int, int] | None = None,
    ) -> Array:
        """The homography induced by a scene plane, RGB pixels -> thermal pixels.

        The plane is ``n . X_rgb = depth_m`` in the RGB camera frame (``n`` a unit normal;
        the default is a fronto-parallel plane at depth ``depth_m``). Then
        ``X_thermal = (R + t n^T / d) X_rgb`` and ``H = K_th (R + t n^T / d) K_rgb^-1``, exact
        for points on the plane (design.md section 5 writes the same with the opposite signs of
        the rgb_from_thermal pose).

        Raises:
            ValueError: If ``depth_m`` is not > 0 or ``normal`` is zero.
        """
        if not depth_m > 0:
            raise ValueError(f"depth_m must be > 0, got {depth_m}")
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        norm = np.linalg.norm(n)
        if norm == 0:
            raise ValueError("normal must be non-zero")
        n = n / norm
        rgb, th = self._cameras(rgb_size_wh, thermal_size_wh)
        H = th.K @ (self.R + np.outer(self.t, n) / depth_m) @ np.linalg.inv(rgb.K)
        return np.asarray(H / H[2, 2], dtype=np.float64)

    def rgb_from_thermal_plane(
        self,
        depth_m: float,
        *,
        normal: npt.ArrayLike = (0.0, 0.0, 1.0),
        rgb_size_wh: tuple[int, int] | None = None,
        thermal_size_wh: tuple[int, int] | None = None,
    ) -> Array:
        """Inverse of :meth:`thermal_from_rgb_plane` (thermal pixels -> RGB pixels)."""
        H = np.linalg.inv(
            self.thermal_from_rgb_plane(
                depth_m, normal=normal, rgb_size_wh=rgb_size_wh, thermal_size_wh=thermal_size_wh
            )
        )
        return np.asarray(H / H[2, 2], dtype=np.float64)

    # -- serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The rig-file JSON object (schema 1); homographies are written for information."""
        # hand-written: a schema tag, values derived for readers (baseline, homography), extras
        out: dict[str, Any] = {
            "schema": RIG_SCHEMA_VERSION,
            "source": self.source,
            "rgb": self.rgb.to_dict(),
            "thermal": self.thermal.to_dict(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "baseline_m": self.baseline_m,
            "rgb_from_thermal": self.rgb_from_thermal().tolist(),
            "rms": dict(self.rms),
            "std": dict(self.std),
            "board": dict(self.board),
            "views": dict(self.views),
            "parallax": dict(self.parallax),
            "opencv": self.opencv,
        }
        if self.notes is not None:
            out["notes"] = self.notes
        for key, value in self.extra.items():
            out.setdefault(key, value)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Rig:
        """Inverse of :meth:`to_dict`; derived fields (homography, baseline) are recomputed.

        Raises:
            ValueError: On an unknown schema, a missing key, or a bad shape/value.
        """
        # hand-written: unknown keys are kept (``extra``), null sections read as empty ones
        if not isinstance(d, Mapping):
            raise ValueError(f"a rig file holds a JSON object, got {type(d).__name__}")
        schema = d.get("schema")
        if schema != RIG_SCHEMA_VERSION:
            raise ValueError(f"schema {schema!r}, this reader needs {RIG_SCHEMA_VERSION}")
        for key in ("rgb", "thermal", "R", "t"):
            if key not in d:
                raise ValueError(f"missing {key!r} (a rig needs rgb, thermal, R, t)")
        try:
            rgb = Camera.from_dict(d["rgb"])
        except (ValueError, TypeError) as err:
            raise ValueError(f"rgb camera: {err}") from err
        try:
            thermal = Camera.from_dict(d["thermal"])
        except (ValueError, TypeError) as err:
            raise ValueError(f"thermal camera: {err}") from err
        known = {
            "schema",
            "source",
            "rgb",
            "thermal",
            "R",
            "t",
            "baseline_m",
            "rgb_from_thermal",
            "rms",
            "std",
            "board",
            "views",
            "parallax",
            "opencv",
            "notes",
        }
        return cls(
            rgb=rgb,
            thermal=thermal,
            R=d["R"],
            t=d["t"],
            source=d.get("source", "nominal"),
            rms=dict(d.get("rms") or {}),
            std=dict(d.get("std") or {}),
            board=dict(d.get("board") or {}),
            views=dict(d.get("views") or {"used": [], "rejected": {}}),
            parallax=dict(d.get("parallax") or {}),
            opencv=d.get("opencv"),
            notes=d.get("notes"),
            extra={k: v for k, v in d.items() if k not in known},
        )


def available_rigs() -> list[str]:
    """Names of the rig files shipped in ``sedift_calib`` (e.g. ``["flir-one-pro"]``)."""
    try:
        root = importlib.resources.files(_CALIB_PACKAGE)
    except ModuleNotFoundError:
        return []
    return sorted(p.name[: -len(".json")] for p in root.iterdir() if p.name.endswith(".json"))


def _looks_like_name(value: str) -> bool:
    return not value.endswith(".json") and "/" not in value and os.sep not in value


def read_rig(path_or_name: str | os.PathLike[str]) -> Rig:
    """Read a rig file, or a shipped rig by name.

    Args:
        path_or_name: a path to a rig JSON file, or the name of a rig shipped with sedift
            (``"flir-one-pro"`` -> ``calib/flir-one-pro.json``, the package data of
            ``sedift_calib``, found from a checkout and from an installed wheel).

    Raises:
        RigFileError: If the file or name does not exist, is not JSON, or is not a valid
            schema-1 rig (the message names the file and what is wrong).
    """
    text: str
    where: str
    raw = os.fspath(path_or_name)
    path = Path(raw)
    if path.is_file():
        where = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise RigFileError(f"cannot read rig file: {err}", path=where) from err
    elif _looks_like_name(raw):
        names = available_rigs()
        if raw not in names:
            raise RigFileError(
                f"no such rig file or shipped rig name; shipped rigs: {', '.join(names) or 'none'}",
                path=raw,
            )
        resource = importlib.resources.files(_CALIB_PACKAGE) / f"{raw}.json"
        where = f"{_CALIB_PACKAGE}/{raw}.json"
        text = resource.read_text(encoding="utf-8")
    else:
        raise RigFileError("rig file not found", path=raw)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise RigFileError(f"not valid JSON ({err})", path=where) from err
    try:
        return Rig.from_dict(data)
    except (ValueError, TypeError) as err:
        raise RigFileError(f"not a valid rig file: {err}", path=where) from err


def dumps_rig_json(obj: Any, _indent: int = 0) -> str:
    """JSON text, indented, with lists of numbers (vectors, matrix rows) on one line."""
    pad, inner = " " * _indent, " " * (_indent + 1)
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, Mapping):
        if not obj:
            return "{}"
        items = [
            f"{inner}{json.dumps(str(k))}: {dumps_rig_json(v, _indent + 1)}" for k, v in obj.items()
        ]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}" + ("\n" if _indent == 0 else "")
    if isinstance(obj, list | tuple):
        if all(isinstance(v, int | float | np.number) and not isinstance(v, bool) for v in obj):
            return "[" + ", ".join(_scalar_json(np.asarray(v).item()) for v in obj) + "]"
        items = [inner + dumps_rig_json(v, _indent + 1) for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return _scalar_json(obj)


def _scalar_json(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "null"  # JSON has no NaN/inf; an undetermined value is written as null
    return json.dumps(value, allow_nan=False)


def write_rig(rig: Rig, path: str | os.PathLike[str]) -> Path:
    """Write ``rig`` as JSON atomically (temp file + ``os.replace``); returns the path."""
    return atomic_write_text(path, dumps_rig_json(rig.to_dict()))
