"""sedift_data.serde: the one dataclass <-> JSON-ready dict helper (known answers, round trips,
bad input naming the key) and the classes that use it."""

from __future__ import annotations

import dataclasses
import datetime as dt
import enum
import json
import math
import pathlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pytest

from sedift_data.assemble.config import BuildConfig
from sedift_data.calibration.boards import BoardSpec
from sedift_data.calibration.config import CalibrationConfig
from sedift_data.errors import DatasetError, RigFileError, SediftError
from sedift_data.radiometry import RadiometricParams
from sedift_data.rig import Camera, read_rig
from sedift_data.serde import MappingError, field_options, from_mapping, to_jsonable
from sedift_data.shards.manifest import Manifest, ShardEntry, read_manifest
from sedift_data.synth.session import SynthConfig
from sedift_data.weather.config import WeatherConfig


class Colour(enum.Enum):
    RED = "red"
    GREEN = "green"


@dataclass(frozen=True, kw_only=True)
class _Example:
    name: str
    size_hw: tuple[int, int] = (480, 640)
    position: tuple[float, float] | None = None
    day: dt.date = dt.date(2024, 3, 1)
    where: Path | None = None


@dataclass(frozen=True, kw_only=True)
class _Leaf:
    n: int
    scale: float = 1.0


@dataclass(frozen=True, kw_only=True)
class _Own:
    """A nested class with its own format: written and read by its methods."""

    value: int

    def to_dict(self) -> dict[str, Any]:
        return {"v": self.value}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> _Own:
        return cls(value=d["v"])


@dataclass(frozen=True, kw_only=True, eq=False)
class _Everything:
    leaf: _Leaf
    leaves: tuple[_Leaf, ...] = ()
    by_name: dict[str, _Leaf] = field(default_factory=dict)
    own: _Own | None = None
    matrix: npt.NDArray[np.float64] = field(default_factory=lambda: np.eye(2))
    ids: npt.NDArray[np.int64] = field(default_factory=lambda: np.arange(2))
    mode: Literal["fast", "slow"] = "fast"
    colour: Colour = Colour.RED
    flags: list[bool] = field(default_factory=list)
    when: dt.datetime | None = None
    size_wh: tuple[int, int] = field(default=(4, 3), metadata=field_options(key="size"))
    cache: dict[str, Any] = field(default_factory=dict, metadata=field_options(skip=True))
    means: dict[str, float] = field(
        default_factory=dict, metadata=field_options(nan_as_null=True)
    )
    bound_px: tuple[float, ...] = field(default=(), metadata=field_options(round_to=2))
    total: int = field(init=False, default=0)


def test_known_answer_and_round_trip() -> None:
    ex = _Example(name="a", position=(52.0, 9.5), where=Path("x/y"))
    d = to_jsonable(ex)
    assert d == {"name": "a", "size_hw": [480, 640], "position": [52.0, 9.5],
                 "day": "2024-03-01", "where": "x/y"}  # fmt: skip
    assert from_mapping(_Example, json.loads(json.dumps(d))) == ex
    assert from_mapping(_Example, {"name": "b"}) == _Example(name="b")


def _everything() -> _Everything:
    return _Everything(
        leaf=_Leaf(n=1),
        leaves=(_Leaf(n=2, scale=0.5), _Leaf(n=3)),
        by_name={"a": _Leaf(n=4)},
        own=_Own(value=7),
        matrix=np.array([[1.0, 2.0], [3.0, 4.0]]),
        ids=np.array([5, 6]),
        mode="slow",
        colour=Colour.GREEN,
        flags=[True, False],
        when=dt.datetime(2024, 5, 2, 12, 30, tzinfo=dt.UTC),
        size_wh=(640, 480),
        cache={"rays": 1},
        means={"all": 0.25, "urban": math.nan, "sky": math.inf},
        bound_px=(1.23456, 7.0),
    )


def test_every_feature_has_a_known_json_form() -> None:
    d = to_jsonable(_everything())
    assert d == {
        "leaf": {"n": 1, "scale": 1.0},
        "leaves": [{"n": 2, "scale": 0.5}, {"n": 3, "scale": 1.0}],
        "by_name": {"a": {"n": 4, "scale": 1.0}},
        "own": {"v": 7},  # the nested class's own to_dict
        "matrix": [[1.0, 2.0], [3.0, 4.0]],
        "ids": [5, 6],
        "mode": "slow",
        "colour": "green",
        "flags": [True, False],
        "when": "2024-05-02T12:30:00+00:00",
        "size": [640, 480],  # renamed; "cache" skipped
        "means": {"all": 0.25, "urban": None, "sky": None},
        "bound_px": [1.23, 7.0],
        "total": 0,
    }
    assert json.loads(json.dumps(d, allow_nan=False)) == d  # strict JSON


def test_every_feature_reads_back() -> None:
    d = json.loads(json.dumps(to_jsonable(_everything())))
    got = from_mapping(_Everything, d)  # "total" (init=False) is accepted and dropped
    assert got.leaf == _Leaf(n=1) and got.leaves == (_Leaf(n=2, scale=0.5), _Leaf(n=3))
    assert got.by_name == {"a": _Leaf(n=4)} and got.own == _Own(value=7)
    assert got.matrix.dtype == np.float64 and got.matrix.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert got.ids.dtype == np.int64 and got.ids.tolist() == [5, 6]
    assert (got.mode, got.colour, got.flags) == ("slow", Colour.GREEN, [True, False])
    assert got.when == dt.datetime(2024, 5, 2, 12, 30, tzinfo=dt.UTC)
    assert got.size_wh == (640, 480) and got.cache == {}
    assert got.means["all"] == 0.25 and math.isnan(got.means["urban"])
    assert got.bound_px == (1.23, 7.0)
    assert to_jsonable(got) == d  # and writes the same again


def test_values_are_kept_as_given_like_asdict() -> None:
    """numpy scalars and ints in float fields are not converted (checkpoints pickle them)."""
    d = to_jsonable(_Leaf(n=np.int64(3), scale=np.float64(0.5)))  # type: ignore[arg-type]
    assert type(d["n"]) is np.int64 and type(d["scale"]) is np.float64
    leaf = from_mapping(_Leaf, {"n": 2, "scale": 3})
    assert leaf.scale == 3 and type(leaf.scale) is int
    assert from_mapping(_Leaf, {"n": np.int64(2), "scale": np.float32(0.5)}).n == 2


def test_unknown_keys_and_non_dataclasses_are_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown _Example fields: \['colour', 'z'\]"):
        from_mapping(_Example, {"name": "a", "z": 1, "colour": 2})
    with pytest.raises(MappingError, match=r"unknown _Everything fields: \['cache'\]"):
        from_mapping(_Everything, {"leaf": {"n": 1}, "cache": {}})  # skipped: not read
    assert from_mapping(_Leaf, {"n": 1, "format": "x"}, ignore=("format",)) == _Leaf(n=1)
    with pytest.raises(TypeError, match="dataclass"):
        to_jsonable({"a": 1})
    with pytest.raises(TypeError, match="dataclass"):
        from_mapping(dict, {})


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"name": 3}, "_Example.name: expected str, got int 3"),
        ({"name": "a", "size_hw": [1, 2, 3]}, r"_Example.size_hw: expected 2 values, got list"),
        ({"name": "a", "size_hw": [1, "2"]}, r"_Example.size_hw\[1\]: expected int, got str '2'"),
        ({"name": "a", "size_hw": [1, 2.5]}, r"_Example.size_hw\[1\]: expected int, got float"),
        ({"name": "a", "size_hw": [True, 2]}, r"_Example.size_hw\[0\]: expected int, got bool"),
        ({"name": "a", "position": "52,9"},
         r"_Example.position: expected tuple\[float, float\] \| null, got str '52,9'"),
        ({"name": "a", "day": "yesterday"}, "_Example.day: expected an ISO date, got str"),
        ({"name": "a", "where": 5}, "_Example.where: expected Path | null, got int 5"),
        ({}, r"_Example lacks required fields \['name'\]"),
    ],
)
def test_wrong_types_name_the_key(data: dict[str, Any], message: str) -> None:
    with pytest.raises(MappingError, match=message) as info:
        from_mapping(_Example, data)
    assert isinstance(info.value, ValueError) and isinstance(info.value, SediftError)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"leaf": [1]}, r"_Everything.leaf: expected a _Leaf mapping, got list"),
        ({"leaf": {"n": "1"}}, r"_Everything.leaf: _Leaf.n: expected int, got str '1'"),
        ({"leaves": [{"n": 1}, {"m": 2}]},
         r"_Everything.leaves\[1\]: unknown _Leaf fields: \['m'\]"),
        ({"by_name": {"a": {"n": 1, "scale": True}}},
         r"_Everything.by_name\['a'\]: _Leaf.scale: expected float, got bool"),
        ({"matrix": [[1.0, 2.0], [3.0]]}, r"_Everything.matrix: expected a rectangular float64"),
        ({"matrix": "eye"}, r"_Everything.matrix: expected an array \(list\), got str"),
        ({"mode": "medium"}, r"_Everything.mode: expected one of \['fast', 'slow'\], got str"),
        ({"colour": "blue"}, r"_Everything.colour: expected one of \['red', 'green'\]"),
        ({"flags": [1]}, r"_Everything.flags\[0\]: expected bool, got int 1"),
        ({"means": {"all": "low"}}, r"_Everything.means\['all'\]: expected float, got str"),
        ({"size": None}, r"_Everything.size: expected tuple\[int, int\], got NoneType"),
    ],
)
def test_nested_and_typed_values_name_the_key(change: dict[str, Any], message: str) -> None:
    d = {"leaf": {"n": 1}, **change}
    with pytest.raises(MappingError, match=message):
        from_mapping(_Everything, d)


def test_required_option_and_class_validation() -> None:
    @dataclass(frozen=True)
    class Positive:
        n: int = field(default=1, metadata=field_options(required=True))

        def __post_init__(self) -> None:
            if self.n < 1:
                raise ValueError(f"n must be >= 1, got {self.n}")

    assert Positive() == Positive(n=1)
    with pytest.raises(MappingError, match=r"Positive lacks required fields \['n'\]"):
        from_mapping(Positive, {})
    with pytest.raises(ValueError, match="n must be >= 1, got 0"):  # the class's own check
        from_mapping(Positive, {"n": 0})
    with pytest.raises(MappingError, match="Positive: expected a mapping"):
        from_mapping(Positive, [1])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "config",
    [
        WeatherConfig(provider="csv", path="w.csv", store_path="s.sqlite"),
        RadiometricParams.nominal(),
        SynthConfig(captures=3, start=dt.date(2024, 5, 2)),
        BuildConfig(capture_dirs=("a", "b"), rig="r", out="o", default_position=(1.0, 2.0)),
        CalibrationConfig(board=BoardSpec(kind="charuco", corners=(5, 4), square_mm=30.0),
                          baseline_m=0.01, depths_m=(2.0, 4.0)),
        BoardSpec(kind="circles", corners=(4, 5), square_mm=20.0),
        ShardEntry(path="train/urban-00000.h5", split="train", category="urban", count=2,
                   bytes=10, sha256="ab" * 32),
    ],
    ids=lambda c: type(c).__name__,
)
def test_the_configs_round_trip_through_json(config: object) -> None:
    d = config.to_dict()  # type: ignore[attr-defined]
    again = type(config).from_dict(json.loads(json.dumps(d)))  # type: ignore[attr-defined]
    assert again == config
    assert json.dumps(again.to_dict(), sort_keys=True) == json.dumps(d, sort_keys=True)


def test_camera_json_form_and_its_errors() -> None:
    cam = Camera(K=[[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]], size_wh=(640, 480))
    d = cam.to_dict()
    assert list(d) == ["K", "dist", "size"] and d["size"] == [640, 480]
    assert d["dist"] == [0.0] * 5
    again = Camera.from_dict(json.loads(json.dumps(d)))
    assert np.array_equal(again.K, cam.K) and again.size_wh == (640, 480)
    with pytest.raises(MappingError, match=r"Camera lacks required fields \['dist'\]"):
        Camera.from_dict({"K": d["K"], "size": [640, 480]})  # required, as before
    with pytest.raises(MappingError, match=r"Camera.size: expected 2 values"):
        Camera.from_dict({**d, "size": [640]})


def test_board_writes_marker_and_dictionary_for_charuco_only() -> None:
    assert BoardSpec().to_dict() == {"kind": "chessboard", "corners": [9, 6], "square_mm": 25.0}
    charuco = BoardSpec(kind="charuco", corners=(5, 4), square_mm=30.0).to_dict()
    assert charuco == {"kind": "charuco", "corners": [5, 4], "square_mm": 30.0,
                       "marker_mm": 22.5, "dictionary": "DICT_4X4_50"}  # fmt: skip
    with pytest.raises(MappingError, match=r"BoardSpec lacks required fields \['square_mm'\]"):
        BoardSpec.from_dict({"corners": [9, 6]})


def _manifest() -> Manifest:
    entry = ShardEntry(path="train/urban-00000.h5", split="train", category="urban", count=2,
                       bytes=10, sha256="ab" * 32)
    return Manifest(schema_version=1, sedift_version="0.1", rig={"schema": 1},
                    build_options={"seed": 0}, shards=(entry,), height=48, width=64)


def test_manifest_reads_its_derived_keys_and_old_sections(tmp_path: pathlib.Path) -> None:
    d = _manifest().to_dict()
    assert list(d)[:6] == ["format", "schema_version", "sedift_version", "height", "width",
                           "total"]  # fmt: skip
    assert Manifest.from_dict(d) == _manifest()  # format, total, totals: derived, dropped
    old = {k: v for k, v in d.items() if k not in ("rig", "build_options")}
    assert Manifest.from_dict({**old, "rig": None}).rig == {}
    with pytest.raises(MappingError, match=r"unknown Manifest fields: \['colour'\]"):
        Manifest.from_dict({**d, "colour": "red"})
    bad = json.loads(json.dumps(d))
    bad["shards"][0]["count"] = "2"
    (tmp_path / "manifest.json").write_text(json.dumps(bad))
    with pytest.raises(DatasetError, match=r"malformed.*ShardEntry\.count: expected int"):
        read_manifest(tmp_path)


def test_a_rig_file_with_a_wrong_type_names_the_key(tmp_path: pathlib.Path) -> None:
    d = read_rig("flir-one-pro").to_dict()
    d["thermal"]["size"] = "640x480"
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(d))
    with pytest.raises(RigFileError, match=r"thermal camera: Camera\.size: expected tuple"):
        read_rig(path)


def test_helpers_stay_plain_dataclass_tools() -> None:
    opts = field_options(key="k", round_to=3)
    (value,) = opts.values()
    assert dataclasses.is_dataclass(value) and value.key == "k" and value.round_to == 3
