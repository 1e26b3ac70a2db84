"""Board views: find them in a folder, load both images of each, detect the board.

Two layouts (design.md section 5):

* FLIR captures: ``BOARD_DIR/*.jpg`` (or ``.jpeg``/``.fff``), each holding the visible image and
  the thermal data; the thermal image used for detection is the temperature image ``temp_c``,
  contrast-stretched.
* Paired images: ``BOARD_DIR/rgb/NAME.(png|jpg|jpeg|tif|tiff)`` and
  ``BOARD_DIR/thermal/NAME.(png|tiff|tif|jpg|jpeg)`` (8- or 16-bit, or float TIFF), matched by
  ``NAME``. A folder with only ``rgb/`` or only ``thermal/`` calibrates that camera alone.

Per-view problems (unreadable file, no board, a size that differs from the other views, a pair
member missing) are recorded as reasons, never raised.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from sedift_data.calibration.boards import BoardSpec, Detection
from sedift_data.calibration.detection import DetectorChoice, detect_in_image
from sedift_data.errors import InputNotFoundError, SediftError

__all__ = [
    "BoardViewSource",
    "DetectorChoice",
    "ViewDetection",
    "detect_in_image",
    "detect_views",
    "find_board_views",
    "make_pair_order_consistent",
]

logger = logging.getLogger(__name__)

Modality = Literal["rgb", "thermal"]
RGB_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
THERMAL_SUFFIXES = (".png", ".tiff", ".tif", ".jpg", ".jpeg")
FLIR_SUFFIXES = (".jpg", ".jpeg", ".fff")


@dataclass(frozen=True, kw_only=True)
class BoardViewSource:
    """Where one board view comes from.

    Attributes:
        name: the view's name (file stem).
        kind: ``flir`` (one file with both images) or ``paired``.
        flir_path: the FLIR file (``kind == "flir"``).
        rgb_path: the visible image of a pair, if present.
        thermal_path: the thermal image of a pair, if present.
    """

    name: str
    kind: Literal["flir", "paired"]
    flir_path: Path | None = None
    rgb_path: Path | None = None
    thermal_path: Path | None = None


@dataclass(kw_only=True, eq=False)
class ViewDetection:
    """What was found in one view.

    Attributes:
        name: view name.
        source: where it came from.
        detections: per modality, the board points (missing = not found / not present).
        sizes_wh: per modality, the image size (width, height).
        reasons: per modality, why there is no detection.
    """

    name: str
    source: BoardViewSource
    detections: dict[str, Detection] = field(default_factory=dict)
    sizes_wh: dict[str, tuple[int, int]] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)


def _files(folder: Path, suffixes: tuple[str, ...]) -> dict[str, Path]:
    out: dict[str, Path] = {}
    if not folder.is_dir():
        return out
    for p in sorted(folder.iterdir()):
        if p.is_file() and p.suffix.lower() in suffixes and not p.name.startswith("."):
            out.setdefault(p.stem, p)
    return out


def find_board_views(board_dir: str | Path) -> tuple[list[BoardViewSource], tuple[Modality, ...]]:
    """List the board views in a folder and the modalities it holds.

    Returns:
        ``(views sorted by name, modalities present)``.

    Raises:
        InputNotFoundError: If the folder does not exist or holds no image at all.
    """
    root = Path(board_dir)
    if not root.is_dir():
        raise InputNotFoundError("board folder not found", path=root)
    rgb_dir, th_dir = root / "rgb", root / "thermal"
    if rgb_dir.is_dir() or th_dir.is_dir():
        rgb, th = _files(rgb_dir, RGB_SUFFIXES), _files(th_dir, THERMAL_SUFFIXES)
        modalities = tuple(m for m, files in (("rgb", rgb), ("thermal", th)) if files)
        if not modalities:
            raise InputNotFoundError(
                "rgb/ and thermal/ hold no images (.png, .jpg, .tif(f))", path=root
            )
        names = sorted(set(rgb) | set(th))
        views = [
            BoardViewSource(name=n, kind="paired", rgb_path=rgb.get(n), thermal_path=th.get(n))
            for n in names
        ]
        return views, modalities  # type: ignore[return-value]
    flir = _files(root, FLIR_SUFFIXES)
    if not flir:
        raise InputNotFoundError(
            "no board captures: expected FLIR files (*.jpg) or rgb/ and thermal/ sub-folders",
            path=root,
        )
    return [BoardViewSource(name=n, kind="flir", flir_path=p) for n, p in flir.items()], (
        "rgb",
        "thermal",
    )


def _read_image(path: Path, *, thermal: bool) -> npt.NDArray[np.generic]:
    import cv2

    # IMREAD_UNCHANGED keeps 16-bit and float thermal images; visible images are read as
    # grayscale the way OpenCV's calibration samples read them
    flag = cv2.IMREAD_UNCHANGED if thermal else cv2.IMREAD_GRAYSCALE
    img = cv2.imread(str(path), flag)
    if img is None:
        raise SediftError("cannot decode image (corrupt or unsupported format)", path=path)
    if img.ndim == 3:
        if img.shape[2] not in (3, 4):
            raise SediftError(f"unsupported image with {img.shape[2]} channels", path=path)
        img = cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or min(img.shape) < 8:
        raise SediftError(f"unusable image of shape {img.shape}", path=path)
    return np.asarray(img)


def _load(
    source: BoardViewSource, modalities: Iterable[Modality]
) -> tuple[dict[str, npt.NDArray[np.generic]], dict[str, str]]:
    images: dict[str, npt.NDArray[np.generic]] = {}
    reasons: dict[str, str] = {}
    if source.kind == "flir":
        from sedift_data.capture import read_capture

        try:
            cap = read_capture(source.flir_path)  # type: ignore[arg-type]
        except (SediftError, OSError, ValueError) as err:
            for m in modalities:
                reasons[m] = f"unreadable capture: {err}"
            return images, reasons
        if cap.visible is None:
            reasons["rgb"] = "capture has no visible image"
        else:
            images["rgb"] = cap.visible
        images["thermal"] = cap.temp_c
        return images, reasons
    for m in modalities:
        path = source.rgb_path if m == "rgb" else source.thermal_path
        if path is None:
            reasons[m] = f"no {m} image named {source.name!r}"
            continue
        try:
            images[m] = _read_image(path, thermal=(m == "thermal"))
        except SediftError as err:
            reasons[m] = str(err)
    return images, reasons


def make_pair_order_consistent(rgb: Detection, thermal: Detection, board: BoardSpec) -> Detection:
    """Return the thermal detection in the same corner order as the RGB one.

    A chessboard whose pattern is symmetric under a half turn can come out rotated 180° in one
    view and not in the other (reversed point order). With nearly parallel cameras the
    first-to-last corner direction must agree in both images; if it does not, reverse.
    """
    if (
        board.kind != "chessboard"
        or len(rgb.xy) != board.n_points
        or len(thermal.xy) != board.n_points
    ):
        return thermal  # grids with ids (ChArUco) and circle grids have a fixed order
    v_rgb = rgb.xy[-1] - rgb.xy[0]
    v_th = thermal.xy[-1] - thermal.xy[0]
    if float(v_rgb @ v_th) < 0:
        return Detection(
            xy=thermal.xy[::-1].copy(),
            ids=thermal.ids,
            method=thermal.method + "+reversed",
            quality=thermal.quality,
        )
    return thermal


def detect_views(
    sources: list[BoardViewSource],
    board: BoardSpec,
    *,
    modalities: tuple[Modality, ...],
    detector: DetectorChoice = "auto",
    subpix_win: int | None = None,
    on_view: Callable[[int, int, str], None] | None = None,
) -> list[ViewDetection]:
    """Load every view and detect the board in each of its images.

    Args:
        sources: from :func:`find_board_views`.
        board: the board.
        modalities: the cameras to calibrate.
        detector: chessboard detector choice (``auto`` tries several; see :func:`detect_in_image`).
        subpix_win: classic detector's ``cornerSubPix`` half-window (None = adaptive).
        on_view: called as ``on_view(done, total, name)`` after each view (progress).

    Returns:
        One :class:`ViewDetection` per source, in order. Views whose image size differs from the
        first view of that camera are recorded with a reason.
    """
    out: list[ViewDetection] = []
    first_size: dict[str, tuple[int, int]] = {}
    for i, src in enumerate(sources):
        images, reasons = _load(src, modalities)
        view = ViewDetection(name=src.name, source=src, reasons=dict(reasons))
        for m in modalities:
            img = images.get(m)
            if img is None:
                continue
            size = (int(img.shape[1]), int(img.shape[0]))
            view.sizes_wh[m] = size
            ref = first_size.setdefault(m, size)
            if size != ref:
                view.reasons[m] = (
                    f"image size {size[0]}x{size[1]} differs from the first view's "
                    f"{ref[0]}x{ref[1]}"
                )
                continue
            det = detect_in_image(img, board, modality=m, detector=detector, subpix_win=subpix_win)
            if det is None:
                view.reasons[m] = "no board found"
            else:
                view.detections[m] = det
        if "rgb" in view.detections and "thermal" in view.detections:
            view.detections["thermal"] = make_pair_order_consistent(
                view.detections["rgb"], view.detections["thermal"], board
            )
        logger.debug(
            "%s: %s %s", src.name, {k: v.method for k, v in view.detections.items()}, view.reasons
        )
        out.append(view)
        if on_view is not None:
            on_view(i + 1, len(sources), src.name)
    return out
