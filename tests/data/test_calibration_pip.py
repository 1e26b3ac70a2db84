"""Factory alignment from the FLIR PiP record: known answers from samples/flir/reference.json."""

from __future__ import annotations

import json
import pathlib

import cv2
import numpy as np
import pytest

from sedift_data.calibration.pip import pip_placement, rig_from_pip, rig_from_pip_files
from sedift_data.errors import CalibrationError, InputNotFoundError


def test_placement_hand_computed() -> None:
    # s = 480 / (1.5 * 240) = 4/3; frame 320 x 426.67 centred at (240 + 10, 320 - 20)
    p = pip_placement(
        real2ir=1.5,
        offset_x=10,
        offset_y=-20,
        visible_size_wh=(480, 640),
        thermal_size_wh=(240, 320),
    )
    assert p.scale == pytest.approx(4 / 3)
    assert (p.x0, p.x1) == pytest.approx((90.0, 410.0))
    assert (p.y0, p.y1) == pytest.approx((300 - 640 / 3, 300 + 640 / 3))
    # pixel centres: thermal pixel 0 covers [0, 1) -> visible [90, 91.33), centre 90.667 -> 90.167
    H = p.rgb_from_thermal()
    assert H @ [0, 0, 1] == pytest.approx([90 + 2 / 3 - 0.5, p.y0 + 2 / 3 - 0.5, 1])
    with pytest.raises(ValueError):
        pip_placement(
            real2ir=0, offset_x=0, offset_y=0, visible_size_wh=(1, 1), thermal_size_wh=(1, 1)
        )


@pytest.mark.parametrize("name", ["flir_one_example.jpg", "flir_ax8.jpg"])
def test_rig_from_pip_matches_the_reference_overlay(
    shared_samples: pathlib.Path, name: str
) -> None:
    ref = json.loads((shared_samples / "flir" / "reference.json").read_text())["files"][name]
    box = ref["pip_overlay_in_embedded"]
    rig = rig_from_pip_files([shared_samples / "flir" / name])
    assert rig.source == "factory-pip" and "PiP" in (rig.notes or "")
    w, h = rig.thermal.size_wh
    # the thermal frame's outer edges (pixel-centre coordinates -0.5 and w - 0.5) land on the
    # reference box, which is given in pixel-EDGE coordinates (edge = centre + 0.5)
    corners = np.array([[[-0.5, -0.5]], [[w - 0.5, h - 0.5]]], dtype=np.float64)
    mapped = cv2.perspectiveTransform(corners, rig.rgb_from_thermal()).reshape(-1, 2) + 0.5
    np.testing.assert_allclose(mapped[0], [box["x0"], box["y0"]], atol=1e-6)
    np.testing.assert_allclose(mapped[1], [box["x1"], box["y1"]], atol=1e-6)
    assert rig.rgb.fx / rig.thermal.fx == pytest.approx(box["scale_visual_px_per_ir_px"])
    assert rig.parallax["depths_m"][1] == 2.5


def test_rig_from_pip_uses_the_field_of_view() -> None:
    rig = rig_from_pip(
        real2ir=1.0,
        offset_x=0,
        offset_y=0,
        visible_size_wh=(480, 640),
        thermal_size_wh=(480, 640),
        thermal_fov_deg=55.0,
    )
    assert rig.thermal.fov_deg[1] == pytest.approx(55.0)
    assert rig.rgb.fx == pytest.approx(rig.thermal.fx)
    assert rig.baseline_m == pytest.approx(0.01)


def test_from_pip_bad_input(shared_samples: pathlib.Path, tmp_path: pathlib.Path) -> None:
    with pytest.raises(CalibrationError, match="at least one"):
        rig_from_pip_files([])
    with pytest.raises(InputNotFoundError):
        rig_from_pip_files([tmp_path / "missing.jpg"])
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"\xff\xd8\xff\xe0 nothing")
    with pytest.raises(CalibrationError, match="no usable PiP record"):
        rig_from_pip_files([junk])
    # E40 has no visible image and no PiP record
    with pytest.raises(CalibrationError, match="no PiP record"):
        rig_from_pip_files([shared_samples / "flir" / "flir_e40.jpg"])
    with pytest.raises(CalibrationError, match="different image sizes"):
        rig_from_pip_files(
            [
                shared_samples / "flir" / "flir_one_example.jpg",
                shared_samples / "flir" / "flir_ax8.jpg",
            ]
        )
