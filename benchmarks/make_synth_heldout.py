"""A synthetic imitation of a held-out public RGB-thermal set, for ``bench_real.py --data``.

Issue 16's acceptance run imports a real pre-aligned set of a few hundred pairs (8-bit AGC
thermal, many scenes), trains ``sedift train`` with its defaults at 240x320 for 40 epochs and
judges the test split, whose scenes the network has never seen. The real samples cannot
imitate that (their training split is one LLVIP scene), so this script makes a set of that
class with known content, through the same commands a user runs:

1. ``sedift-data synth OUT --captures N`` (ray-cast scenes: each capture is its own scene,
   urban / nature / object; radiometric FLIR JPEGs);
2. ``sedift-data build-dataset`` with the true rig (registered 480x640 °C shards);
3. ``sedift-data export --format folders`` (RGB PNG, thermal float32 °C TIFF);
4. each pair cropped to the rectangle where every pair's thermal is valid (public sets have
   no invalid pixels), the thermal turned into an 8-bit display image by a camera's **plateau
   histogram equalisation** AGC (:func:`plateau_agc`, as FLIR cores do: the histogram of the
   frame's temperatures, each bin clipped to a plateau, its cumulative sum as the tone curve,
   so the frame's gain changes with its content), both written as JPEG (quality 92) into
   ``visible/`` and ``infrared/``, the layout of a public set;
5. ``sedift-data import-aligned --pair-by csv --split hash`` with no sequence column, so each
   capture is its own group (a scene in test is never seen in training).

Run by hand, then train and judge as the acceptance run does::

    python benchmarks/make_synth_heldout.py --out /tmp/heldout --captures 330
    python benchmarks/bench_real.py --data /tmp/heldout/data --epochs 40

The data take about 2 minutes for 330 captures on the 2-core development machine (half of
it the renderer). What it does not imitate: real optics and textures, motion, people, night
scenes, the source camera's own JPEG artefacts. A result on it is a synthetic one: it shows
that the recipe generalises to scenes it has not seen when the training pairs cover many, not
that it does so on real images.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import shutil
import subprocess
import sys
from collections.abc import Iterable

import numpy as np


def plateau_agc(temp_c: np.ndarray, bins: int = 512, plateau: float = 0.01) -> np.ndarray:
    """8-bit display image of one thermal frame by plateau histogram equalisation.

    Args:
        temp_c: (H, W) float temperatures (°C), all finite.
        bins: Histogram bins between the frame's minimum and maximum.
        plateau: Each bin counts at most this fraction of the frame's pixels, so that a large
            uniform area (the sky) does not take the whole gray range.

    Returns:
        (H, W) uint8, white hot: the tone curve is the clipped histogram's cumulative sum.

    Raises:
        ValueError: ``temp_c`` is not 2-D or has non-finite values.
    """
    t = np.asarray(temp_c, dtype=np.float64)
    if t.ndim != 2 or not np.isfinite(t).all():
        raise ValueError("plateau_agc needs a 2-D array of finite temperatures")
    lo, hi = float(t.min()), float(t.max())
    if hi <= lo:
        return np.zeros(t.shape, np.uint8)
    counts, edges = np.histogram(t, bins=bins, range=(lo, hi))
    counts = np.minimum(counts, plateau * t.size)
    cdf = np.concatenate([[0.0], np.cumsum(counts)])
    curve = cdf / cdf[-1]
    return np.clip(np.rint(np.interp(t, edges, curve) * 255.0), 0, 255).astype(np.uint8)


def _valid_rectangle(masks: Iterable[np.ndarray]) -> tuple[int, int, int, int]:
    """The largest centred 4:3-ish rectangle (y0, y1, x0, x1) valid in every mask (one mask
    in memory at a time besides their running intersection)."""
    both: np.ndarray | None = None
    for mask in masks:
        both = mask.copy() if both is None else np.logical_and(both, mask, out=both)
    if both is None or not both.any():
        raise SystemExit("no pixel is valid in every registered thermal image")
    rows, cols = np.where(both.any(1))[0], np.where(both.any(0))[0]
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    for m in range(0, min(y1 - y0, x1 - x0) // 2):
        box = (y0 + m, y1 - m, x0 + (m * 4) // 3, x1 - (m * 4) // 3)
        if both[box[0]:box[1], box[2]:box[3]].all():
            return box
    raise SystemExit("no rectangle is valid in every registered thermal image")


def read_image(path: pathlib.Path, flags: int) -> np.ndarray:
    """``cv2.imread`` that names the file it cannot read."""
    import cv2

    image = cv2.imread(str(path), flags)
    if image is None:
        raise SystemExit(f"{path}: not a readable image")
    return image


def run_cli(*cmd: str) -> None:
    """Run one of the project's commands (``sedift-data ...``), the one installed beside this
    Python when there is one; its output becomes the SystemExit message when it fails."""
    exe = pathlib.Path(sys.executable).with_name(cmd[0])
    done = subprocess.run([str(exe) if exe.exists() else cmd[0], *cmd[1:]],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n"
                         f"{done.stdout}{done.stderr}")


def make_heldout(out: pathlib.Path, captures: int, seed: int,
                 fractions: str = "0.8,0.05,0.15") -> pathlib.Path:
    """Steps 1-5 of the module docstring under ``out``; returns the dataset folder."""
    import cv2

    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    session, built, exported = out / "session", out / "built", out / "exported"
    run_cli("sedift-data", "synth", str(session), "--captures", str(captures), "--boards", "0",
            "--seed", str(seed), "--quiet")
    run_cli("sedift-data", "build-dataset", str(session / "captures"),
            "--rig", str(session / "rig-truth.json"), "--weather",
            f"csv:{session / 'weather.csv'}", "--store", str(out / "weather.sqlite"),
            "--out", str(built), "--no-progress")
    run_cli("sedift-data", "export", str(built), str(exported), "--format", "folders",
            "--no-progress")
    with open(exported / "pairs.csv", newline="") as f:
        rows = list(csv.DictReader(f))

    def thermal_c(row: dict[str, str]) -> np.ndarray:
        return read_image(exported / row["thermal"], cv2.IMREAD_UNCHANGED)

    y0, y1, x0, x1 = _valid_rectangle(np.isfinite(thermal_c(r)) for r in rows)
    src = out / "public"
    (src / "visible").mkdir(parents=True)
    (src / "infrared").mkdir()
    lines = ["rgb,thermal,category"]
    jpeg = [cv2.IMWRITE_JPEG_QUALITY, 92]
    for i, row in enumerate(rows):
        rgb = read_image(exported / row["rgb"], cv2.IMREAD_COLOR)[y0:y1, x0:x1]
        name = f"{i:05d}.jpg"
        cv2.imwrite(str(src / "visible" / name), rgb, jpeg)
        cv2.imwrite(str(src / "infrared" / name), plateau_agc(thermal_c(row)[y0:y1, x0:x1]),
                    jpeg)
        lines.append(f"visible/{name},infrared/{name},{row['category']}")
    (src / "pairs.csv").write_text("\n".join(lines) + "\n")
    data = out / "data"
    run_cli("sedift-data", "import-aligned", str(src), "--pair-by", "csv", "--pairs",
            str(src / "pairs.csv"), "--split", "hash", "--fractions", fractions,
            "--no-progress", "--out", str(data))
    print(f"data: {data} ({len(rows)} pairs, {y1 - y0}x{x1 - x0} crop, plateau AGC)")
    return data


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=pathlib.Path, required=True,
                   help="work folder (replaced); the dataset is OUT/data")
    p.add_argument("--captures", type=int, default=330, help="synthetic captures (scenes)")
    p.add_argument("--seed", type=int, default=7, help="seed of the synthetic session")
    p.add_argument("--fractions", default="0.8,0.05,0.15",
                   help="train,val,test fractions of the hash split")
    args = p.parse_args()
    make_heldout(args.out, args.captures, args.seed, args.fractions)
    return 0


if __name__ == "__main__":
    sys.exit(main())
