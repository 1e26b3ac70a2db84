"""The calibration report: report.json, PNG plots, the parallax table and the verdict.

Files written to the report folder:

* ``report.json``: the whole :meth:`CalibrationResult.summary` (cameras, stereo with the
  refinement decision and held-out RMS, parallax, coverage, per view the winning detection's
  variant, detector, homography residual, sharpness and agreement, rejected views with reasons,
  verdict, rig).
* ``per_view_errors.png``: per-view reprojection RMS, one bar group per view and camera.
* ``coverage_<camera>.png``: the image frame with every used board's outline.
* ``residuals.png``: detected minus reprojected points, per camera (scatter).
* ``parallax.txt``: the parallax table as text.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from sedift_data.atomic import atomic_path, atomic_write_text
from sedift_data.calibration.result import CalibrationResult

__all__ = ["format_calibration_summary", "write_report"]


def _save(fig: Any, path: Path) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)


def _per_view_plot(result: CalibrationResult, path: Path) -> None:
    import matplotlib.pyplot as plt

    names = sorted({n for s in result.cameras.values() for n in (*s.per_view_px, *s.rejected)})
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * len(names) + 2), 3.5))
    width = 0.8 / max(1, len(result.cameras))
    x = np.arange(len(names))
    for i, (m, sol) in enumerate(result.cameras.items()):
        vals = [sol.per_view_px.get(n, np.nan) for n in names]
        ax.bar(x + i * width, vals, width, label=f"{m} (RMS {sol.rms_px:.2f} px)")
        for j, n in enumerate(names):
            if n in sol.rejected:
                ax.text(x[j] + i * width, 0, "x", ha="center", va="bottom", color="red")
    ax.set_xticks(x + width * (len(result.cameras) - 1) / 2, names, rotation=90, fontsize=7)
    ax.set_ylabel("reprojection RMS (px)")
    ax.set_title("Per-view reprojection error (x = rejected view)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _coverage_plot(result: CalibrationResult, modality: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    sol = result.cameras[modality]
    w, h = sol.camera.size_wh
    fig, ax = plt.subplots(figsize=(5.0, 5.0 * h / w + 0.6))
    for xy in sol.points.values():
        ax.plot(xy[:, 0], xy[:, 1], ".", ms=2)
        import cv2

        hull = cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2)
        ax.fill(hull[:, 0], hull[:, 1], alpha=0.08, color="tab:blue")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_title(
        f"{modality}: board coverage {100 * result.coverage[modality]:.0f} % "
        f"({len(sol.used)} views)"
    )
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _residual_plot(result: CalibrationResult, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(result.cameras), figsize=(4.2 * len(result.cameras), 4.2), squeeze=False
    )
    for ax, (m, sol) in zip(axes[0], result.cameras.items(), strict=True):
        res = np.concatenate(list(sol.residuals.values())) if sol.residuals else np.zeros((0, 2))
        ax.scatter(res[:, 0], res[:, 1], s=3, alpha=0.5)
        lim = max(0.5, float(np.abs(res).max()) * 1.1) if len(res) else 1.0
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(f"{m} residuals (RMS {sol.rms_px:.2f} px)")
        ax.set_xlabel("dx (px)")
        ax.set_ylabel("dy (px)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _table(rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _winners(result: CalibrationResult) -> dict[str, str]:
    """Per camera: how many views each variant/detector won, and the median residual."""
    out: dict[str, str] = {}
    for m in result.cameras:
        dets = [v.detections[m] for v in result.views if m in v.detections]
        counts: dict[str, int] = {}
        for d in dets:
            key = re.sub(r"bg[0-9.]+", "bg", d.method.split("+")[0])
            counts[key] = counts.get(key, 0) + 1
        res = [float(d.quality["residual_px"]) for d in dets if "residual_px" in d.quality]
        text = ", ".join(f"{k} {n}" for k, n in sorted(counts.items(), key=lambda kv: -kv[1]))
        if res:
            text += f"; median homography residual {float(np.median(res)):.2f} px"
        out[m] = text
    return out


def format_calibration_summary(result: CalibrationResult) -> str:
    """A short plain-text summary table (what ``sedift-data calibrate`` prints)."""
    rows: list[tuple[str, str]] = [("views", str(len(result.views)))]
    for m, sol in result.cameras.items():
        cam = sol.camera
        rows += [
            (f"{m} views used", f"{len(sol.used)} (rejected {len(sol.rejected)})"),
            (f"{m} RMS", f"{sol.rms_px:.3f} px"),
            (
                f"{m} fx, fy",
                f"{cam.fx:.2f} +- {sol.std['fx']:.2f}, {cam.fy:.2f} +- {sol.std['fy']:.2f} px",
            ),
            (f"{m} cx, cy", f"{cam.cx:.2f}, {cam.cy:.2f} px ({cam.size_wh[0]}x{cam.size_wh[1]})"),
            (f"{m} coverage", f"{100 * result.coverage[m]:.0f} %"),
        ]
    for m, counts in _winners(result).items():
        rows.append((f"{m} detections", counts))
    if result.stereo is not None:
        st = result.stereo
        ref = st.refinement
        if ref.get("requested", "none") != "none":
            rows.append((f"refine {ref['requested']}", str(ref.get("reason", ""))))
        for m in ("rgb", "thermal"):
            if m in st.refined_std:
                c = getattr(st, m)
                rows.append(
                    (
                        f"{m} refined",
                        f"fx, fy {c.fx:.2f}, {c.fy:.2f}; cx, cy {c.cx:.2f}, {c.cy:.2f} px",
                    )
                )
        angle = float(np.degrees(np.arccos(np.clip((np.trace(st.R) - 1) / 2, -1, 1))))
        heldout = (
            "not measured (too few pairs)"
            if st.heldout_rms_px is None
            else f"{st.heldout_rms_px:.3f} px ({st.heldout_folds}-fold)"
        )
        rows += [
            ("stereo pairs", str(len(st.used))),
            ("stereo RMS held-out", heldout),
            ("stereo RMS", f"{st.rms_px:.3f} px ({st.method}, in-sample)"),
            (
                "t (m)",
                " ".join(f"{v:+.4f}" for v in st.t)
                + "  +- "
                + " ".join(f"{v:.4f}" for v in st.t_std_m),
            ),
            ("baseline", f"{1000 * float(np.linalg.norm(st.t)):.1f} mm"),
            ("rotation", f"{angle:.3f} deg +- {st.rotation_std_deg:.3f}"),
        ]
    if result.parallax is not None:
        p = result.parallax
        rows.append(
            (
                "parallax (px)",
                ", ".join(f"{d:g} m: {b:.2f}" for d, b in zip(p.depths_m, p.bound_px, strict=True)),
            )
        )
        rows.append((f"parallax < {p.tol_px:g} px beyond", f"{p.depth_below_tol_m:.2f} m"))
    rows.append(("verdict", result.verdict.level))
    rows += [("  reason", r) for r in result.verdict.reasons]
    return _table(rows)


def write_report(result: CalibrationResult, out_dir: str | Path) -> list[Path]:
    """Write the report files (see the module docstring) and return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "report.json", out / "per_view_errors.png", out / "residuals.png"]
    atomic_write_text(
        paths[0], json.dumps(result.summary(), indent=1, default=_json_default) + "\n"
    )
    _per_view_plot(result, paths[1])
    _residual_plot(result, paths[2])
    for m in result.cameras:
        p = out / f"coverage_{m}.png"
        _coverage_plot(result, m, p)
        paths.append(p)
    p = out / "summary.txt"
    atomic_write_text(p, format_calibration_summary(result) + "\n")
    paths.append(p)
    if result.parallax is not None:
        t = result.parallax
        lines = [f"parallax bound over the {t.out_size_wh[0]}x{t.out_size_wh[1]} output grid (px)"]
        lines += [f"{d:>8g} m  {b:8.3f}" for d, b in zip(t.depths_m, t.bound_px, strict=True)]
        lines.append(f"below {t.tol_px:g} px beyond {t.depth_below_tol_m:.3f} m")
        p = out / "parallax.txt"
        atomic_write_text(p, "\n".join(lines) + "\n")
        paths.append(p)
    return paths


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
