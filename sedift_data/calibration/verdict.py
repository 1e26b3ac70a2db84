"""The calibration verdict: ``good`` / ``usable`` / ``poor``, each shortfall with what to do.

:func:`judge` grades every check against a pair of thresholds (:class:`VerdictThresholds`:
good / usable); the verdict is the worst grade, and each check short of good adds a reason
that names the value, the threshold and what the user can do about it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sedift_data.calibration.solutions import CameraSolution, StereoSolution
from sedift_data.defaults import MIN_DEPTH_M
from sedift_data.parallax import ParallaxTable
from sedift_data.serde import to_jsonable

__all__ = ["Verdict", "VerdictThresholds", "judge", "principal_point_offset"]

Level = Literal["good", "usable", "poor"]
_ORDER = {"good": 0, "usable": 1, "poor": 2}


@dataclass(frozen=True, kw_only=True)
class Verdict:
    """``good`` / ``usable`` / ``poor`` and the reasons."""

    level: Level
    reasons: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return to_jsonable(self)


@dataclass(frozen=True, kw_only=True)
class VerdictThresholds:
    """(good, usable) limits of each check.

    Attributes:
        rms_px: per-camera reprojection RMS, px (at most).
        views: views used per camera (at least).
        coverage: fraction of a 10x10 grid over the image the boards touch (at least).
        stereo_rms_px: stereo RMS of the kept solution, px (at most).
        baseline_rel: relative uncertainty of the baseline (at most).
        pp_offset: principal point distance from the image centre, as a fraction of the
            half-width / half-height (at most).
        stereo_mono_ratio: the fixed-intrinsics stereo RMS over the larger per-camera RMS
            (at most): simultaneous pairs of a rigid rig stay near 1, pairs taken at different
            instants (or a moving board) go far above.
        shift_sigma: a kept refinement's largest intrinsic shift from the single-camera
            value, in that value's standard deviations (at most).
    """

    rms_px: tuple[float, float] = (0.5, 1.0)
    views: tuple[float, float] = (10, 5)
    coverage: tuple[float, float] = (0.5, 0.25)
    stereo_rms_px: tuple[float, float] = (0.75, 1.5)
    baseline_rel: tuple[float, float] = (0.2, 0.5)
    pp_offset: tuple[float, float] = (0.15, 0.3)
    stereo_mono_ratio: tuple[float, float] = (2.0, 4.0)
    shift_sigma: tuple[float, float] = (3.0, 5.0)


def principal_point_offset(sol: CameraSolution) -> float:
    """Largest of ``|cx - (w-1)/2| / (w/2)`` and ``|cy - (h-1)/2| / (h/2)`` (0 = centred)."""
    w, h = sol.camera.size_wh
    return max(
        abs(sol.camera.cx - (w - 1) / 2) / (w / 2), abs(sol.camera.cy - (h - 1) / 2) / (h / 2)
    )


class _Grader:
    def __init__(self) -> None:
        self.level: Level = "good"
        self.reasons: list[str] = []

    def raise_to(self, level: Level) -> None:
        if _ORDER[level] > _ORDER[self.level]:
            self.level = level

    def grade(
        self,
        value: float,
        limits: tuple[float, float],
        what: str,
        advice: str,
        *,
        higher_is_better: bool = False,
        fmt: str = ".3g",
    ) -> None:
        good, usable = limits
        ok_good = value >= good if higher_is_better else value <= good
        ok_usable = value >= usable if higher_is_better else value <= usable
        got: Level = "good" if ok_good else "usable" if ok_usable else "poor"
        if got != "good":
            cmp = ">=" if higher_is_better else "<="
            self.reasons.append(
                f"{what} = {value:{fmt}} ({got}; good needs {cmp} {good:g}): {advice}"
            )
        self.raise_to(got)


def judge(
    cameras: Mapping[str, CameraSolution],
    stereo: StereoSolution | None,
    coverage: Mapping[str, float],
    parallax: ParallaxTable | None,
    *,
    min_depth_m: float = MIN_DEPTH_M,
    tol_px: float = 5.0,
    thresholds: VerdictThresholds | None = None,
) -> Verdict:
    """The verdict: the worst level any check reaches, with a reason for each shortfall.

    Checks (:class:`VerdictThresholds` gives the limits): per camera the reprojection RMS,
    the views used, the board coverage and the principal point's distance from the image
    centre; for a rig the stereo RMS, whether the pairs look simultaneous (stereo RMS against
    the per-camera RMS), the relative uncertainty of the baseline, a kept refinement's
    intrinsic shifts, a refinement rejected for moving the intrinsics (at most ``usable``),
    and the parallax bound at ``min_depth_m`` (at most ``usable`` above ``tol_px``).
    """
    th = thresholds or VerdictThresholds()
    g = _Grader()
    for m, sol in cameras.items():
        g.grade(
            sol.rms_px,
            th.rms_px,
            f"{m} reprojection RMS px",
            "check focus and motion blur, drop blurred views, keep the board flat",
        )
        g.grade(
            len(sol.used),
            th.views,
            f"{m} views used",
            "take more board views (15-30: tilted, at several distances)",
            higher_is_better=True,
        )
        g.grade(
            coverage.get(m, 0.0),
            th.coverage,
            f"{m} board coverage",
            "move the board into the image corners and along the edges",
            higher_is_better=True,
        )
        w, h = sol.camera.size_wh
        g.grade(
            principal_point_offset(sol),
            th.pp_offset,
            f"{m} principal point ({sol.camera.cx:.1f}, {sol.camera.cy:.1f}) offset from the "
            f"centre of {w}x{h} (fraction of the half-size)",
            "add views tilted 30-45 deg toward each side and near the edges; if the cameras "
            "are stock lenses this is a bad solve, not the lens",
        )
    if stereo is not None:
        g.grade(
            stereo.rms_px,
            th.stereo_rms_px,
            "stereo RMS px",
            "check that both images of each pair show the same moment and the board was still",
        )
        mono = max((s.rms_px for s in cameras.values()), default=0.0)
        fixed = float(stereo.refinement.get("in_sample_rms_px", {}).get("fixed", stereo.rms_px))
        if mono > 0:
            g.grade(
                fixed / mono,
                th.stereo_mono_ratio,
                f"stereo RMS {fixed:.2f} px over the per-camera RMS {mono:.2f} px",
                "the pairs look non-simultaneous (or the rig moved): trigger both cameras "
                "together and hold the board still for each pair; R and t are not reliable",
                fmt=".2f",
            )
        b = float(np.linalg.norm(stereo.t))
        if b > 0 and stereo.constraints.get("baseline_m") is None:
            rel = float(np.linalg.norm(stereo.t_std_m)) / b
            if math.isfinite(rel):
                g.grade(
                    rel,
                    th.baseline_rel,
                    "baseline relative uncertainty",
                    "add views at several distances and tilts, or give --baseline-mm measured",
                )
        ref = stereo.refinement
        if ref.get("accepted"):
            g.grade(
                float(ref.get("max_shift_sigma", 0.0)),
                th.shift_sigma,
                "refined intrinsics' largest shift from the single-camera values (sigma)",
                "rerun with --refine none",
            )
        elif ref.get("requested", "none") != "none":
            text = f"refinement ({ref['requested']}) {ref.get('reason', 'rejected')}"
            if float(ref.get("max_shift_sigma", 0.0)) > th.shift_sigma[0]:
                g.reasons.append(
                    f"{text}: the pairs disagree with the single-camera solutions "
                    "(non-simultaneous pairs or biased corners)"
                )
                g.raise_to("usable")
            else:
                g.reasons.append(f"note: {text}")
    if parallax is not None:
        bound = dict(zip(parallax.depths_m, parallax.bound_px, strict=True)).get(min_depth_m)
        if bound is not None and bound > tol_px:
            g.reasons.append(
                f"parallax at {min_depth_m:g} m is {bound:.1f} px > {tol_px:g} px; "
                f"keep scenes beyond {parallax.depth_below_tol_m:.1f} m or register on a plane"
            )
            g.raise_to("usable")
    if not g.reasons:
        g.reasons.append("all checks passed")
    return Verdict(level=g.level, reasons=tuple(g.reasons))
