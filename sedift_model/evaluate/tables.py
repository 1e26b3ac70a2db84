"""The paper-style Markdown tables of one or several evaluation reports.

The same functions render one report (``sedift evaluate``) or several (``sedift compare``), laid
out like the paper's tables: the L1 table (reconstructionresults) with a column group per
direction, and the AUC and EER tables (sediftresultsA/B) with a row per feature and network, the
baselines ("no prediction", ...) first; then the counts behind the figures.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Sequence

from sedift_data.atomic import atomic_write_text
from sedift_model.evaluate.intervals import CONFIDENCE, share_interval, share_ratio_interval
from sedift_model.evaluate.l1 import CATEGORIES, CATEGORY_TITLES
from sedift_model.evaluate.matching import FEATURES
from sedift_model.evaluate.report import DIRECTIONS, EvaluationReport, FeatureResult

__all__ = [
    "TABLES_NAME",
    "render_l1_tables",
    "render_matching_tables",
    "render_tables",
    "write_tables_md",
]

TABLES_NAME = "tables.md"
_DIRECTION_TITLES = {"rgb2thermal": "RGB-Thermal", "thermal2rgb": "Thermal-RGB"}
_FEATURE_TITLES = {"sift": "SIFT", "surf": "SURF", "orb": "ORB"}
NO_PREDICTION = "no prediction"
#: Row titles of the baselines (methods other than "prediction"), in table order: the
#: references a prediction must beat first, the ceiling it can approach after the networks.
BASELINE_TITLES = {
    "no_prediction": NO_PREDICTION,
    "inverted": "inverted input",
    "ceiling": "ceiling: truth blurred",
}
_BEFORE = ("no_prediction", "inverted")
_AFTER = ("ceiling",)


def write_tables_md(
    reports: Sequence[EvaluationReport], path: str | os.PathLike[str]
) -> pathlib.Path:
    """Write :func:`render_tables` of ``reports`` to ``path`` (Markdown, atomically)."""
    out = pathlib.Path(path)
    atomic_write_text(out, render_tables(reports))
    return out



def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value):
        return "\u2013"
    return f"{value:.{digits}f}"


def _unique_labels(reports: Sequence[EvaluationReport]) -> list[str]:
    """Row labels; a (label, direction) seen twice gets the run folder appended."""
    seen: dict[tuple[str, str], int] = {}
    for r in reports:
        seen[(r.label, r.direction)] = seen.get((r.label, r.direction), 0) + 1
    out = []
    for r in reports:
        if seen[(r.label, r.direction)] > 1:
            out.append(f"{r.label} ({pathlib.Path(r.checkpoint).parent.name or r.checkpoint})")
        else:
            out.append(r.label)
    return out


def _rows(reports: Sequence[EvaluationReport]) -> list[tuple[str, dict[str, EvaluationReport]]]:
    """Table rows in first-seen order: label -> {direction: report}."""
    rows: dict[str, dict[str, EvaluationReport]] = {}
    for label, r in zip(_unique_labels(reports), reports, strict=True):
        rows.setdefault(label, {})[r.direction] = r
    return list(rows.items())


def _bold_best(cells: list[str], values: list[float | None], *, lower: bool) -> list[str]:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if len(finite) < 2:
        return cells
    best = min(finite) if lower else max(finite)
    return [
        f"**{c}**" if v is not None and math.isfinite(v) and round(v, 2) == round(best, 2) else c
        for c, v in zip(cells, values, strict=True)
    ]


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _directions(reports: Sequence[EvaluationReport]) -> list[str]:
    # the paper's tables always show both directions; an unevaluated one shows "\u2013"
    return list(DIRECTIONS)


def render_l1_tables(reports: Sequence[EvaluationReport]) -> str:
    """The paper's reconstruction table (L1 in [-1, 1] units) plus the same in °C.

    Columns: per direction, Objects / Buildings / Nature / All; one row per run label; the
    lowest value of each column in bold.
    """
    rows = _rows(reports)
    dirs = _directions(reports)
    header = ["Network Architecture and Loss"] + [
        f"{_DIRECTION_TITLES[d]} {CATEGORY_TITLES[c]}" for d in dirs for c in CATEGORIES
    ]
    columns: list[tuple[list[str], list[float | None]]] = []
    for d in dirs:
        for c in CATEGORIES:
            vals: list[float | None] = [
                per[d].l1.l1.get(c) if d in per else None for _, per in rows
            ]
            columns.append(([_fmt(v) for v in vals], vals))
    columns = [(_bold_best(cells, vals, lower=True), vals) for cells, vals in columns]
    body = [[label] + [col[0][i] for col in columns] for i, (label, _) in enumerate(rows)]
    out = ["Per-pixel L1 (images scaled to [-1, 1], the paper's units)", "",
           _md_table(header, body)]

    thermal = [(label, per["rgb2thermal"]) for label, per in rows if "rgb2thermal" in per]
    if thermal:
        header_c = ["Network Architecture and Loss"] + [CATEGORY_TITLES[c] for c in CATEGORIES]
        body_c = []
        for label, r in thermal:
            lc = r.l1.l1_c or {}
            body_c.append([label] + [_fmt(lc.get(c)) for c in CATEGORIES])
        # l1_c is in the shards' thermal unit: °C, or gray levels / counts for imported sets
        units = {str(r.config.get("thermal_unit", "celsius")) for _, r in thermal}
        label_c = {"celsius": "°C", "intensity": "gray levels (0..255, not °C)",
                   "counts": "sensor counts (not °C)"}.get(units.pop(), "°C") if len(units) == 1 \
            else "the runs' thermal units (mixed)"
        out += ["", f"Per-pixel L1 in {label_c}, RGB-Thermal", "", _md_table(header_c, body_c)]
    counts = rows[0][1][next(iter(rows[0][1]))].l1.n_images if rows else {}
    if counts:
        out += ["", "Images: " + ", ".join(f"{CATEGORY_TITLES[c]} {counts.get(c, 0)}"
                                           for c in CATEGORIES)]
    return "\n".join(out)


def _baseline(
    reports: Sequence[EvaluationReport], feature: str, direction: str,
    method: str = "no_prediction",
) -> FeatureResult | None:
    for r in reports:
        if r.direction == direction and feature in r.matching:
            base = r.matching[feature].get(method)
            if base is not None:
                return base
    return None


def _features(reports: Sequence[EvaluationReport]) -> list[str]:
    seen = {f for r in reports for f in r.matching}
    return [f for f in FEATURES if f in seen]


def render_matching_tables(reports: Sequence[EvaluationReport]) -> str:
    """The paper's AUC and EER tables: rows feature x network (the baselines "no prediction" and
    "inverted input" first, the "ceiling" last),
    columns RGB-Thermal and Thermal-RGB; the best network value per feature in bold (highest
    AUC, lowest EER). An unavailable detector shows one row with the reason.
    """
    rows = _rows(reports)
    dirs = _directions(reports)
    feats = _features(reports)
    if not feats:
        return "Feature matching: not evaluated"
    out: list[str] = []
    for metric, title, lower in (("auc", "Area Under Curve (AUC)", False),
                                 ("eer", "Equal Error Rate (EER)", True)):
        header = ["Feature", "Network"] + [_DIRECTION_TITLES[d] for d in dirs]
        body: list[list[str]] = []
        for f in feats:
            reasons = {
                str(r.matching[f]["prediction"].unavailable)
                for r in reports
                if f in r.matching and r.matching[f]["prediction"].unavailable
            }
            if reasons:
                body.append([_FEATURE_TITLES[f], "unavailable: " + "; ".join(sorted(reasons))]
                            + ["\u2013" for _ in dirs])
                continue
            first = _FEATURE_TITLES[f]
            for method in _BEFORE:
                base = [_baseline(reports, f, d, method) for d in dirs]
                if any(b is not None for b in base):
                    body.append([first, f"*{BASELINE_TITLES[method]}*"]
                                + [_fmt(getattr(b, metric) if b else None) for b in base])
                    first = ""
            per_dir_vals: list[list[float | None]] = []
            for d in dirs:
                vals: list[float | None] = []
                for _, per in rows:
                    res = per[d].matching.get(f, {}).get("prediction") if d in per else None
                    vals.append(getattr(res, metric) if res is not None else None)
                per_dir_vals.append(vals)
            per_dir_cells = [
                _bold_best([_fmt(v) for v in vals], vals, lower=lower) for vals in per_dir_vals
            ]
            for i, (label, _) in enumerate(rows):
                body.append([first, label] + [cells[i] for cells in per_dir_cells])
                first = ""
            for method in _AFTER:
                base = [_baseline(reports, f, d, method) for d in dirs]
                if any(b is not None for b in base):
                    body.append(["", f"*{BASELINE_TITLES[method]}*"]
                                + [_fmt(getattr(b, metric) if b else None) for b in base])
        out += [title, "", _md_table(header, body), ""]
    # the counts behind the figures (matches pooled over the split), and the ranking AUC
    header = ["Feature", "Network", "Direction", "Images", "Matches", "Correspondences",
              "Correct", "Keypoints / image", "Correct / image", "Recall %", "Correct %",
              "Ranking AUC", "Ranking EER"]
    body = []
    for f in feats:
        baseline_done: set[tuple[str, str]] = set()  # one row per baseline and direction
        for label, per in rows:
            for d, r in per.items():
                methods = [(m, f"*{BASELINE_TITLES[m]}*") for m in _BEFORE]
                methods += [("prediction", label)]
                methods += [(m, f"*{BASELINE_TITLES[m]}*") for m in _AFTER]
                for method, name in methods:
                    res = r.matching.get(f, {}).get(method)
                    if res is None or res.unavailable:
                        continue
                    if method != "prediction":
                        if (method, d) in baseline_done:
                            continue
                        baseline_done.add((method, d))
                    body.append([_FEATURE_TITLES[f], name, _DIRECTION_TITLES[d],
                                 str(res.n_images), str(res.n_matches),
                                 str(res.n_correspondences), str(res.n_correct),
                                 _fmt(res.keypoints_per_image, 1),
                                 _fmt(res.correct_per_image, 1),
                                 _fmt(_percent(res.recall), 1),
                                 _fmt(_percent(res.correct_share), 1),
                                 _fmt(res.ranking_auc), _fmt(res.ranking_eer)])
    if body:
        out += ["Matches behind the figures", "", _md_table(header, body)]
    out += _against_baselines(rows, feats)
    out += _implementation_note(reports, feats)
    return "\n".join(out).rstrip() + "\n"


def _interval(value: float | None, bounds: tuple[float, float] | None, *, scale: float = 1.0,
              digits: int = 1, unit: str = "") -> str:
    """``value [low, high]`` (``\u2013`` for a missing value, no brackets without bounds)."""
    if value is None or not math.isfinite(value):
        return "\u2013"
    text = f"{value * scale:.{digits}f}{unit}"
    if bounds is None:
        return text
    lo, hi = (f"{b * scale:.{digits}f}" if math.isfinite(b) else "\u221e" for b in bounds)
    return f"{text} [{lo}, {hi}]"


def _ratio(res: FeatureResult, base: FeatureResult | None) -> str:
    """The share ratio of ``res`` over ``base`` with its paired bootstrap interval."""
    if base is None or base.unavailable or not res.correct_share or not base.correct_share:
        return "\u2013"
    value = res.correct_share / base.correct_share
    bounds = None
    if len(res.correct_per_pair) == len(base.correct_per_pair):
        bounds = share_ratio_interval(res.correct_per_pair, res.matches_per_pair,
                                      base.correct_per_pair, base.matches_per_pair)
    return _interval(value, bounds, digits=2, unit="x")


def _against_baselines(rows: list[tuple[str, dict[str, EvaluationReport]]], feats: list[str]
                       ) -> list[str]:
    """Each prediction's correct share against the baselines on the same pairs, with bootstrap
    intervals over the pairs (:mod:`sedift_model.evaluate.intervals`): how a claim such as
    "3x the direct match" is read on a small test split."""
    header = ["Feature", "Network", "Direction", f"Correct % [{CONFIDENCE:.0%} CI]",
              f"x {NO_PREDICTION} [{CONFIDENCE:.0%} CI]",
              f"x {BASELINE_TITLES['inverted']} [{CONFIDENCE:.0%} CI]",
              "Correct matches", f"Correct matches, {NO_PREDICTION}"]
    body = []
    for f in feats:
        for label, per in rows:
            for d, r in per.items():
                methods = r.matching.get(f, {})
                res = methods.get("prediction")
                if res is None or res.unavailable:
                    continue
                direct, inverted = methods.get("no_prediction"), methods.get("inverted")
                if direct is None and inverted is None:
                    continue  # evaluated without baselines (--no-baseline)
                share = _interval(res.correct_share,
                                  share_interval(res.correct_per_pair, res.matches_per_pair)
                                  if res.correct_per_pair else None, scale=100.0)
                body.append([_FEATURE_TITLES[f], label, _DIRECTION_TITLES[d], share,
                             _ratio(res, direct), _ratio(res, inverted), str(res.n_correct),
                             str(direct.n_correct) if direct is not None else "\u2013"])
    if not body:
        return []
    return ["", "Prediction against the baselines (correct share; intervals: bootstrap over "
                "the image pairs, the same pairs for both methods of a ratio)", "",
            _md_table(header, body)]


def _implementation_note(reports: Sequence[EvaluationReport], feats: list[str]) -> list[str]:
    """One line naming the implementation of each detector that ran (e.g. our SURF)."""
    parts = []
    for f in feats:
        names = sorted({impl for r in reports for res in r.matching.get(f, {}).values()
                        if (impl := res.implementation) is not None and not res.unavailable})
        if names:
            parts.append(f"{_FEATURE_TITLES[f]}: {'; '.join(names)}")
    return ["", "Implementations: " + ". ".join(parts) + "."] if parts else []


def _percent(share: float | None) -> float | None:
    return None if share is None else 100.0 * share


def render_tables(reports: Sequence[EvaluationReport]) -> str:
    """All tables (L1, AUC, EER, counts) as one Markdown document."""
    if not reports:
        raise ValueError("no report to render")
    return render_l1_tables(reports) + "\n\n" + render_matching_tables(reports)
