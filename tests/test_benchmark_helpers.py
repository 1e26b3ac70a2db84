"""Known answers for the helpers of ``benchmarks/make_synth_heldout.py`` (the synthetic
imitation of a held-out public set: a camera's plateau-equalisation AGC and the crop to the
region every registered thermal image covers)."""

from __future__ import annotations

import importlib.util
import pathlib
from types import ModuleType

import numpy as np
import pytest

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "make_synth_heldout.py"


@pytest.fixture(scope="module")
def heldout() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_synth_heldout", _PATH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plateau_agc_of_a_flat_histogram_is_a_linear_stretch(heldout: ModuleType) -> None:
    temp_c = np.linspace(10.0, 30.0, 64 * 64).reshape(64, 64)  # every bin 8 of 4096 pixels
    out = heldout.plateau_agc(temp_c)
    expected = np.rint((temp_c - 10.0) / 20.0 * 255.0)
    assert out.dtype == np.uint8
    assert np.abs(out.astype(int) - expected).max() <= 1
    assert out.min() == 0 and out.max() == 255


def test_the_plateau_keeps_a_cold_sky_from_taking_the_gray_range(heldout: ModuleType) -> None:
    # three quarters of the frame at -20 °C (the sky), the scene a ramp from 10 to 20 °C
    scene = np.linspace(10.0, 20.0, 32 * 128).reshape(32, 128)
    temp_c = np.vstack([np.full((96, 128), -20.0), scene])
    clipped = heldout.plateau_agc(temp_c)[96:]
    plain = heldout.plateau_agc(temp_c, plateau=1.0)[96:]  # no clipping: plain equalisation
    assert int(clipped.max()) - int(clipped.min()) >= 240
    # without the plateau the sky bin holds 75 % of the curve: the scene gets the top quarter
    assert 60 <= int(plain.max()) - int(plain.min()) <= 66
    assert (np.diff(clipped.ravel().astype(int)) >= 0).all()  # the tone curve is monotonic


def test_plateau_agc_refuses_invalid_pixels_and_maps_a_flat_frame_to_zero(
        heldout: ModuleType) -> None:
    with pytest.raises(ValueError, match="finite"):
        heldout.plateau_agc(np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError, match="2-D"):
        heldout.plateau_agc(np.zeros(5))
    assert not heldout.plateau_agc(np.full((4, 4), 21.5)).any()


def test_the_crop_is_valid_in_every_mask(heldout: ModuleType) -> None:
    a = np.zeros((48, 64), bool)
    a[4:44, 6:60] = True
    b = np.zeros((48, 64), bool)
    b[6:46, 2:58] = True
    b[6, 2:20] = False  # a notch in one corner
    y0, y1, x0, x1 = heldout._valid_rectangle([a, b])
    assert a[y0:y1, x0:x1].all() and b[y0:y1, x0:x1].all()
    assert (y1 - y0) * (x1 - x0) >= 0.8 * 38 * 52  # most of the common area is kept


def test_the_crop_reads_masks_one_at_a_time(heldout: ModuleType) -> None:
    a = np.zeros((48, 64), bool)
    a[4:44, 6:60] = True
    b = np.zeros((48, 64), bool)
    b[6:46, 2:58] = True
    kept = a.copy()
    # a generator (the script reads each thermal image as it goes) gives the list's answer
    assert heldout._valid_rectangle(m for m in (a, b)) == heldout._valid_rectangle([a, b])
    assert (a == kept).all()  # the first mask is not overwritten by the intersection
    with pytest.raises(SystemExit, match="no pixel is valid"):
        heldout._valid_rectangle([a, ~a])
    with pytest.raises(SystemExit, match="no pixel is valid"):
        heldout._valid_rectangle([])
