"""One capture: a visible image, raw thermal counts and temperatures, time, position, parameters.

A :class:`Capture` comes from a FLIR radiometric JPEG/FFF file (:mod:`sedift_data.flir`) or from
one pair of the paired-file layout (``rgb/NAME.jpg`` + ``thermal/NAME.tiff`` + ``pairs.csv``,
design.md section 6). :func:`read_capture` reads either; :func:`find_captures` lists the
candidates under a folder (reading decides whether a candidate is usable).

The record types are defined in :mod:`sedift_data._capture_type` (so that the paired-layout
reader can build a :class:`Capture` without importing this module) and the value types in
:mod:`sedift_data.metadata`; this module is their public home.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from sedift_data import _paired
from sedift_data._capture_type import Capture, CaptureCandidate
from sedift_data.errors import InputNotFoundError
from sedift_data.flir.reader import read_flir
from sedift_data.metadata import CameraMeta, PipInfo, Position, format_utc_offset
from sedift_data.radiometry import atmospheric_transmission

__all__ = [
    "CameraMeta",
    "Capture",
    "CaptureCandidate",
    "CaptureSummary",
    "PipInfo",
    "Position",
    "describe_capture",
    "find_captures",
    "read_capture",
    "summarize_capture",
]

logger = logging.getLogger(__name__)

FLIR_SUFFIXES = (".jpg", ".jpeg", ".fff")


def read_capture(
    path: str | os.PathLike[str],
    *,
    decode_visible: bool = True,
    decode_thermal: bool = True,
    visible_min_size_wh: tuple[int, int] | None = None,
) -> Capture:
    """Read one capture: a FLIR radiometric JPEG/FFF file, or one pair of the paired layout.

    Args:
        path: A FLIR ``.jpg``/``.jpeg``/``.fff`` file, or the thermal (or rgb) file of a pair in a
            paired-layout folder (``<folder>/thermal/NAME.tiff`` with ``<folder>/pairs.csv``;
            ``<folder>/thermal/NAME`` without a suffix works too). See ``sedift_data._paired``
            for the layout and for what ``raw`` holds when the thermal image is float °C.
        decode_visible: Decode the visible image (False leaves ``visible=None`` and is faster).
        decode_thermal: FLIR files: decode the raw image and compute °C (False: ``raw`` and
            ``temp_c`` are empty (0, 0) arrays; metadata only). Pairs always decode it.
        visible_min_size_wh: FLIR files: decode the embedded JPEG at half size when that
            still covers this (w, h) in either orientation (pairs: always full size).

    Returns:
        The capture.

    Raises:
        InputNotFoundError: If the file does not exist.
        FlirFormatError: If a FLIR file is malformed.
        CaptureFormatError: If a pair is inconsistent (missing CSV row, bad image, ...).
    """
    p = Path(path)
    if _paired.is_paired_member(p):
        return _paired.read_pair(p, decode_visible=decode_visible)
    if not p.is_file():
        raise InputNotFoundError("no such capture file", path=p)
    return Capture.from_flir(
        read_flir(
            p,
            decode_visible=decode_visible,
            decode_thermal=decode_thermal,
            visible_min_size_wh=visible_min_size_wh,
        )
    )


def find_captures(folder: str | os.PathLike[str]) -> list[CaptureCandidate]:
    """List capture candidates under a folder (recursively), sorted by path.

    FLIR candidates are ``.jpg``/``.jpeg``/``.fff`` files; a plain JPEG that is no FLIR file is
    still listed (reading it gives a :class:`~sedift_data.errors.FlirFormatError` that a batch
    records as a reject). Symbolic links to files and folders are followed (a real folder
    reached twice is walked once) and paths are given as reached from ``folder``, not
    resolved; a dangling link is listed too (reading it fails). A folder holding ``pairs.csv``
    with ``rgb/`` and ``thermal/`` is a paired layout: each CSV row is one candidate, and its
    image files are not listed again.

    Raises:
        InputNotFoundError: If ``folder`` is not a directory.
        CaptureFormatError: If a ``pairs.csv`` cannot be parsed.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputNotFoundError("not a folder", path=root)

    out: list[CaptureCandidate] = []
    seen_dirs: set[str] = set()
    # follow symbolic links to folders (a subset assembled from links), each real folder once
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        d = Path(dirpath)
        real = os.path.realpath(d)
        if real in seen_dirs:  # a link back up the tree, or a second link to one folder
            dirnames[:] = []
            continue
        seen_dirs.add(real)
        dirnames.sort()
        if _paired.PAIRS_CSV in filenames and _paired.is_paired_folder(d):
            out.extend(_paired.list_pairs(d))
            dirnames[:] = [x for x in dirnames if x not in ("rgb", "thermal")]
        for name in filenames:
            if name.lower().endswith(FLIR_SUFFIXES) and not name.startswith("."):
                out.append(CaptureCandidate(path=d / name, kind="flir", name=Path(name).stem))
    out.sort(key=lambda c: str(c.path))
    return out


@dataclass(frozen=True, kw_only=True)
class CaptureSummary:
    """A JSON-ready summary of one capture (what ``sedift-data inspect FILE`` prints).

    ``data`` holds: ``source``, ``sha256``, ``format`` (container details), ``camera``,
    ``visible`` and ``thermal`` sizes (width, height), ``raw`` and ``temp_c`` statistics,
    ``time``, ``position``, ``params`` (with the atmospheric transmission) and ``pip``.
    """

    data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """The summary as plain JSON types."""
        return self.data  # hand-written: the summary is this dict, not the wrapper's fields

    def to_text(self) -> str:
        """A readable multi-line summary."""
        d = self.data
        fmt = d["format"]
        if fmt.get("container") == "paired":
            what = "paired layout"
        else:
            what = f"FLIR {fmt.get('container', '?').upper()}"
            if fmt.get("app1_chunks"):
                what += f", {fmt['app1_chunks']} APP1 chunks"
            what += f", FFF {fmt.get('fff_byte_order', '?')}-endian v{fmt.get('fff_version', '?')}"
        cam = d["camera"]
        fov = f"{cam['fov_deg']:.1f}°" if cam["fov_deg"] is not None else "?"
        lines = [
            f"capture   {d['source']}  ({what})",
            f"sha256    {d['sha256']}",
            f"camera    {cam['model'] or '?'}  serial {cam['serial'] or '?'}  "
            f"lens {cam['lens'] or '?'}  fov {fov}",
        ]
        vis = d["visible"]
        lines.append("visible   " + (f"{vis['width']}x{vis['height']} (WxH)" if vis else "none"))
        raw, temp = d["raw"], d["temp_c"]
        lines.append(
            f"thermal   {raw['width']}x{raw['height']} (WxH), raw {raw['encoding']}: "
            f"{raw['min']}..{raw['max']} (mean {raw['mean']:.1f})"
        )
        if temp["min"] is None:
            lines.append("temp      no valid temperature")
        else:
            lines.append(
                f"temp      {temp['min']:.2f} .. {temp['max']:.2f} °C (mean {temp['mean']:.2f}, "
                f"centre {_num(temp['centre'], '.2f')}), {temp['nan_pixels']} NaN pixels"
            )
        t = d["time"]
        if t["utc"] is not None:
            tz = t["tz_offset_min"]
            zone = "" if tz is None else f", UTC{format_utc_offset(tz)}"
            local = f" (local {t['local']}{zone})" if t["local"] else ""
            lines.append(f"time      {t['utc']}{local} from {t['source']}")
        elif t["local"] is not None:
            lines.append(f"time      {t['local']} local, zone unknown, from {t['source']}")
        else:
            lines.append("time      unknown")
        pos = d["position"]
        if pos is None:
            lines.append("position  unknown")
        else:
            alt = f", alt {pos['alt_m']:.1f} m" if pos["alt_m"] is not None else ""
            src = f" ({pos['source']})" if pos.get("source") else ""
            lines.append(f"position  {pos['lat']:.6f}, {pos['lon']:.6f}{alt}{src}")
        p = d["params"]
        if p is None:
            lines.append("params    none (temperatures taken as stored)")
        else:
            lines += [
                f"object    emissivity {p['emissivity']:.3f}, "
                f"distance {p['object_distance_m']:.2f} m, "
                f"reflected {p['reflected_temp_c']:.2f} °C, "
                f"air {p['atmospheric_temp_c']:.2f} °C, "
                f"RH {p['relative_humidity'] * 100:.0f} %",
                f"window    {p['ir_window_temp_c']:.2f} °C, transmission "
                f"{p['ir_window_transmission']:.3f}; "
                f"atmosphere tau {p['atmospheric_transmission']:.4f}",
                f"planck    R1 {p['planck_r1']:.6g}  R2 {p['planck_r2']:.6g}  "
                f"B {p['planck_b']:.6g}  "
                f"F {p['planck_f']:.6g}  O {p['planck_o']:.6g}",
                f"atmos     alpha {p['atm_alpha1']:.6g}/{p['atm_alpha2']:.6g}  "
                f"beta {p['atm_beta1']:.6g}/{p['atm_beta2']:.6g}  X {p['atm_x']:.6g}",
            ]
        pip = d["pip"]
        if pip is None:
            lines.append("pip       none")
        else:
            lines.append(
                f"pip       real2ir {pip['real2ir']:.4f}, offset ({pip['offset_x']}, "
                f"{pip['offset_y']}), crop x {pip['x1']}..{pip['x2']} y {pip['y1']}..{pip['y2']}"
            )
        return "\n".join(lines)


def _num(value: float | None, spec: str) -> str:
    return "NaN" if value is None else format(value, spec)


def _iso_time(value: datetime | None) -> str | None:
    if value is None:
        return None
    text = value.isoformat(timespec="milliseconds")
    return text.replace("+00:00", "Z")


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def summarize_capture(capture: Capture) -> CaptureSummary:
    """Summarise a capture: sizes, raw and temperature statistics, time, position, parameters."""
    raw = capture.raw
    temp = capture.temp_c
    finite = temp[np.isfinite(temp)]
    h, w = raw.shape
    centre = float(temp[h // 2, w // 2])
    params = None
    if capture.params is not None:
        params = {
            **capture.params.to_dict(),
            "atmospheric_transmission": atmospheric_transmission(capture.params),
        }
    extra = dict(capture.extra)
    position = None
    if capture.position is not None:
        position = {
            "lat": capture.position.lat,
            "lon": capture.position.lon,
            "alt_m": capture.position.alt_m,
            "source": capture.position_source,
        }
    data: dict[str, Any] = {
        "kind": "capture",
        "source": str(capture.source),
        "sha256": capture.sha256,
        "format": extra,
        "camera": {
            "model": capture.camera.model,
            "serial": capture.camera.serial,
            "lens": capture.camera.lens,
            "fov_deg": capture.camera.fov_deg,
        },
        "visible": None
        if capture.visible is None
        else {"width": int(capture.visible.shape[1]), "height": int(capture.visible.shape[0])},
        "raw": {
            "width": int(w),
            "height": int(h),
            "min": int(raw.min()),
            "max": int(raw.max()),
            "mean": float(raw.mean()),
            "encoding": extra.get("raw_encoding", extra.get("raw_unit", "?")),
        },
        "temp_c": {
            "min": float(finite.min()) if finite.size else None,
            "max": float(finite.max()) if finite.size else None,
            "mean": float(finite.mean(dtype=np.float64)) if finite.size else None,
            "centre": _finite(centre),
            "nan_pixels": int(temp.size - finite.size),
        },
        "time": {
            "utc": _iso_time(capture.time_utc),
            "local": _iso_time(capture.time_local),
            "tz_offset_min": capture.tz_offset_min,
            "source": capture.time_source,
        },
        "position": position,
        "params": params,
        "pip": None if capture.pip is None else dataclasses.asdict(capture.pip),
    }
    return CaptureSummary(data=_jsonable(data))


def _jsonable(value: Any) -> Any:
    """Plain JSON types; non-finite floats (e.g. from a damaged field) become None."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def describe_capture(path: str | os.PathLike[str]) -> CaptureSummary:
    """Read a capture (FLIR file or pair, as :func:`read_capture`) and summarise it.

    Raises:
        InputNotFoundError, FlirFormatError, CaptureFormatError: As :func:`read_capture`.
    """
    return summarize_capture(read_capture(path))
