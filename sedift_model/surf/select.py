"""Choosing a SURF: OpenCV's (non-free builds only) or ours, and naming the one chosen."""

from __future__ import annotations

from typing import Any, Literal

from sedift_data.errors import SediftError
from sedift_model.surf.core import IMPLEMENTATION, Surf, SurfConfig

__all__ = ["SURF_IMPLS", "SurfImpl", "SurfUnavailableError", "create_surf", "surf_implementation"]

SurfImpl = Literal["auto", "opencv", "sedift"]
SURF_IMPLS: tuple[SurfImpl, ...] = ("auto", "opencv", "sedift")


class SurfUnavailableError(SediftError, RuntimeError):
    """The SURF asked for cannot be created here (OpenCV's, in a build without it)."""


def opencv_surf(hessian_threshold: float = 100.0) -> Any:
    """OpenCV's ``cv2.xfeatures2d.SURF_create(hessianThreshold=...)``.

    Raises:
        SurfUnavailableError: Without contrib, or in a build without the non-free modules
            (every PyPI build), with the reason.
    """
    import cv2

    xf = getattr(cv2, "xfeatures2d", None)
    if xf is None or not hasattr(xf, "SURF_create"):
        raise SurfUnavailableError("not in this OpenCV build (no cv2.xfeatures2d: needs contrib)")
    try:
        return xf.SURF_create(hessianThreshold=hessian_threshold)
    except cv2.error as err:
        text = str(err)
        if "patented" in text or "NONFREE" in text:
            raise SurfUnavailableError(
                "patented, excluded from this OpenCV build (needs OPENCV_ENABLE_NONFREE)"
            ) from err
        raise SurfUnavailableError(f"cv2.xfeatures2d.SURF_create failed: {text.strip()}") from err


def _check(impl: str) -> None:
    if impl not in SURF_IMPLS:
        raise ValueError(f"surf_impl must be one of {', '.join(SURF_IMPLS)}, got {impl!r}")


def create_surf(
    impl: SurfImpl = "auto", *, hessian_threshold: float = 100.0, max_keypoints: int | None = None
) -> Any:
    """A SURF detector/extractor with the ``cv2.Feature2D`` methods ``detect``/``compute``.

    Args:
        impl: ``"auto"``: OpenCV's where this OpenCV has one, else ours; ``"opencv"``:
            OpenCV's only; ``"sedift"``: ours.
        hessian_threshold: OpenCV's ``hessianThreshold`` (both use the same scale).
        max_keypoints: Ours keeps only the strongest this many (so that only those are
            oriented); OpenCV's returns all (callers keep the strongest).

    Raises:
        SurfUnavailableError: ``impl="opencv"`` where OpenCV has no SURF.
        ValueError: For an unknown ``impl``.
    """
    _check(impl)
    if impl != "sedift":
        try:
            return opencv_surf(hessian_threshold)
        except SurfUnavailableError:
            if impl == "opencv":
                raise
    return Surf(SurfConfig(hessian_threshold=hessian_threshold, max_keypoints=max_keypoints))


def surf_implementation(impl: SurfImpl = "auto") -> str:
    """The SURF that :func:`create_surf` gives, in words (for reports).

    Returns:
        ``"OpenCV <version>"``, ``"sedift (...) (forced)"``, ``"sedift (...); OpenCV's: <why
        not>"`` or ``"unavailable: <why>"``.

    Raises:
        ValueError: For an unknown ``impl``.
    """
    import cv2

    _check(impl)
    if impl == "sedift":
        return f"{IMPLEMENTATION} (forced)"
    try:
        opencv_surf()
    except SurfUnavailableError as err:
        return f"unavailable: {err}" if impl == "opencv" else f"{IMPLEMENTATION}; OpenCV's: {err}"
    return f"OpenCV {cv2.__version__}"
