"""The synthetic FLIR One Pro session (design.md section 11): ``synth_session``.

A rig with known intrinsics, distortion, R and t; board captures of a heated chessboard; scene
captures (urban, nature, object) ray-cast into both cameras; the site's weather series; and a
thermal model whose appearance depends on the last 72 hours of air temperature.

Public names: :class:`SynthConfig`, :class:`SynthResult`, :func:`synth_session`, and for tests
and experiments :func:`make_true_rig`, :func:`make_scene`, :func:`make_weather_series`,
:func:`material_terms`, :func:`render_scene_thermal`, :data:`MATERIALS`.
"""

from __future__ import annotations

from sedift_data.synth._capture import render_scene_thermal
from sedift_data.synth._rig_truth import PinholeCamera, TrueRig, make_true_rig
from sedift_data.synth._scene import BoardSpec, Scene, make_scene
from sedift_data.synth._thermal import MATERIALS, material_temperatures_c, material_terms
from sedift_data.synth._weather import WeatherSeries, make_weather_series
from sedift_data.synth.session import SynthConfig, SynthResult, synth_session

__all__ = [
    "MATERIALS",
    "BoardSpec",
    "PinholeCamera",
    "Scene",
    "SynthConfig",
    "SynthResult",
    "TrueRig",
    "WeatherSeries",
    "make_scene",
    "make_true_rig",
    "make_weather_series",
    "material_temperatures_c",
    "material_terms",
    "render_scene_thermal",
    "synth_session",
]
