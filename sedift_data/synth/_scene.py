"""Scene geometry of a synthetic capture: textured rectangles (planes and box faces).

All geometry is in the rgb camera frame (x right, y down, z forward; metres). A scene is built
in a gravity-aligned world frame with the camera at the origin and then rotated by the camera's
pitch, roll and yaw, so the ground is a plane below the camera and near objects show parallax.

At about 510 lines this module is over the house's 450-line guide on purpose: it is one set of
recipes (the quad type, the builder and the urban/nature/object/board scenes that use its
private helpers); splitting it would only move those helpers apart.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from sedift_data.serde import to_jsonable

__all__ = ["BoardSpec", "Quad", "Scene", "make_board_scene", "make_scene"]

F64 = npt.NDArray[np.float64]
Category = Literal["urban", "nature", "object"]


@dataclass(frozen=True, kw_only=True, eq=False)
class Quad:
    """A textured rectangle ``centre + u e1 + v e2``, ``|u| <= half_u``, ``|v| <= half_v``.

    Attributes:
        centre: (3,) metres, rgb frame.
        e1: (3,) unit vector of the ``u`` axis (horizontal for walls).
        e2: (3,) unit vector of the ``v`` axis (downward for walls), orthogonal to ``e1``.
        half_u: Half extent along ``e1`` (m).
        half_v: Half extent along ``e2`` (m).
        material: Key of ``MATERIALS``.
        colour: (3,) RGB base colour in [0, 1].
        brightness: Lighting factor of the face (orientation to the light).
        sun_factor: Fraction of the material's solar term this face receives (0 shade .. 1).
        temp_offset_k: Per-face temperature offset (kelvin).
        tex_offset: (2,) offset into the noise lattice, so faces differ.
        windows: For a facade, its window grid ``(u0, v0, spacing_u, spacing_v, win_w, win_h,
            n_cols, n_rows)`` (metres, counts): window centres at ``u0 + i spacing_u``,
            ``v0 + j spacing_v``; inside a window the material is glass.
    """

    centre: F64
    e1: F64
    e2: F64
    half_u: float
    half_v: float
    material: str
    colour: F64
    brightness: float = 1.0
    sun_factor: float = 1.0
    temp_offset_k: float = 0.0
    tex_offset: tuple[float, float] = (0.0, 0.0)
    windows: tuple[float, float, float, float, float, float, float, float] | None = None

    @functools.cached_property
    def normal(self) -> F64:
        """Unit normal ``e1 x e2``."""
        n = np.cross(self.e1, self.e2)
        return n / np.linalg.norm(n)

    def corners(self) -> F64:
        """(4, 3) corners in order (-,-), (+,-), (+,+), (-,+)."""
        c, a, b = self.centre, self.e1 * self.half_u, self.e2 * self.half_v
        return np.stack([c - a - b, c + a - b, c + a + b, c - a + b])


@dataclass(frozen=True, kw_only=True, eq=False)
class BoardSpec:
    """The heated chessboard.

    Attributes:
        inner_corners: ``(columns, rows)`` of inner corners (OpenCV ``patternSize``).
        square_m: Square size (m).
        margin_squares: White border around the squares, in squares.
        heat_k: Board temperature above the air (kelvin).
        contrast_k: Extra temperature of the black squares (kelvin).
    """

    inner_corners: tuple[int, int] = (9, 6)
    square_m: float = 0.035
    margin_squares: float = 1.0
    heat_k: float = 3.0
    contrast_k: float = 2.5

    def object_points(self) -> F64:
        """(N, 3) inner corners in the board frame, row-major (x fastest), z = 0, metres."""
        cols, rows = self.inner_corners
        gx, gy = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
        return np.stack([gx.ravel(), gy.ravel(), np.zeros(cols * rows)], axis=1) * self.square_m

    def to_dict(self) -> dict[str, object]:
        """JSON form for truth.json (its fields between two facts for the reader)."""
        return {"type": "chessboard", **to_jsonable(self), "black_squares_warmer": True}


@dataclass(frozen=True, kw_only=True, eq=False)
class Scene:
    """A list of quads; rays that hit nothing see the sky.

    Attributes:
        category: ``urban``, ``nature``, ``object`` or ``board``.
        quads: The rectangles.
        sky_colour: (3,) zenith colour of the sky.
        board: The board quad's index when ``category == "board"``.
        up: (3,) unit vector of the world's up direction in the camera frame. Scenes are shot
            with the phone held sideways (landscape), so up is the stored image's +x: rotated
            90 degrees counter-clockwise onto the landscape output grid, the sky is on top.
        cache: Derived arrays (the renderer's quad table), filled on first use.
    """

    category: str
    quads: tuple[Quad, ...]
    sky_colour: F64
    board: int | None = None
    up: F64 = dataclasses.field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    cache: dict[str, object] = dataclasses.field(default_factory=dict, repr=False, compare=False)


# Scene captures are taken with the phone held sideways, as for the paper's landscape 480x640
# images: the FLIR One Pro still stores portrait, so the world's up is the stored image's +x,
# and registration's 90-degree counter-clockwise rotation puts the sky on top.
LANDSCAPE_ROLL_RAD = math.pi / 2


def _rotation(axes: str, angles_rad: list[float]) -> F64:
    """(3, 3) matrix of intrinsic rotations, e.g. ``"ZXY"`` = ``Rz @ Rx @ Ry`` (right-handed)."""
    return np.asarray(Rotation.from_euler(axes, angles_rad).as_matrix(), dtype=np.float64)


_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])

_PALETTES: dict[str, list[tuple[float, float, float]]] = {
    "facade": [
        (0.72, 0.66, 0.58),
        (0.62, 0.36, 0.28),
        (0.80, 0.78, 0.72),
        (0.55, 0.55, 0.55),
        (0.75, 0.62, 0.42),
        (0.45, 0.30, 0.24),
    ],
    "glass": [(0.16, 0.21, 0.28), (0.22, 0.26, 0.30), (0.12, 0.16, 0.20)],
    "asphalt": [(0.30, 0.30, 0.31), (0.36, 0.35, 0.34), (0.25, 0.25, 0.27)],
    "vegetation": [(0.18, 0.36, 0.12), (0.25, 0.42, 0.16), (0.14, 0.28, 0.10), (0.32, 0.40, 0.15)],
    "car": [
        (0.70, 0.08, 0.06),
        (0.08, 0.18, 0.55),
        (0.75, 0.76, 0.78),
        (0.06, 0.06, 0.07),
        (0.90, 0.90, 0.88),
        (0.20, 0.35, 0.25),
    ],
}


class _Builder:
    """Collects quads in the world frame and applies the camera pose at the end."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.quads: list[Quad] = []

    def colour(self, material: str) -> F64:
        pal = _PALETTES[material]
        base = np.array(pal[int(self.rng.integers(len(pal)))])
        return np.clip(base * self.rng.uniform(0.9, 1.1, 3), 0.0, 1.0)

    def add(
        self,
        centre: F64,
        e1: F64,
        e2: F64,
        half_u: float,
        half_v: float,
        material: str,
        *,
        colour: F64 | None = None,
        brightness: float | None = None,
        sun_factor: float | None = None,
        windows: tuple[float, float, float, float, float, float, float, float] | None = None,
    ) -> int:
        rng = self.rng
        self.quads.append(
            Quad(
                centre=np.asarray(centre, dtype=np.float64),
                e1=np.asarray(e1, dtype=np.float64),
                e2=np.asarray(e2, dtype=np.float64),
                half_u=float(half_u),
                half_v=float(half_v),
                material=material,
                colour=self.colour(material) if colour is None else colour,
                brightness=float(rng.uniform(0.75, 1.1) if brightness is None else brightness),
                sun_factor=float(rng.uniform(0.2, 1.0) if sun_factor is None else sun_factor),
                temp_offset_k=float(rng.normal(0.0, 0.4)),
                tex_offset=(float(rng.uniform(0, 256)), float(rng.uniform(0, 256))),
                windows=windows,
            )
        )
        return len(self.quads) - 1

    def box(
        self,
        centre: F64,
        size: tuple[float, float, float],
        material: str,
        *,
        yaw: float = 0.0,
        colour: F64 | None = None,
    ) -> None:
        """A box standing on its base (world y down): its four sides and its top."""
        sx, sy, sz = size
        Ry = _rotation("Y", [yaw])
        ex, ez = Ry @ _X, Ry @ _Z
        c = np.asarray(centre, dtype=np.float64)
        col = self.colour(material) if colour is None else colour
        sun = float(self.rng.uniform(0.3, 1.0))
        for sign in (-1.0, 1.0):
            # faces normal to z (front/back) and to x (sides); e2 points down
            self.add(
                c + sign * ez * sz / 2,
                ex * sign,
                _Y,
                sx / 2,
                sy / 2,
                material,
                colour=col,
                brightness=float(self.rng.uniform(0.8, 1.05)),
                sun_factor=sun,
            )
            self.add(
                c + sign * ex * sx / 2,
                -ez * sign,
                _Y,
                sz / 2,
                sy / 2,
                material,
                colour=col,
                brightness=float(self.rng.uniform(0.6, 0.9)),
                sun_factor=sun * 0.7,
            )
        self.add(
            c - _Y * sy / 2,
            ex,
            ez,
            sx / 2,
            sz / 2,
            material,
            colour=col,
            brightness=1.1,
            sun_factor=1.0,
        )

    def wall_with_windows(self, centre: F64, e1: F64, half_u: float, height: float) -> None:
        """A facade (vertical, e2 down) standing on the ground, with a grid of windows."""
        rng = self.rng
        floor_h = float(rng.uniform(2.8, 3.4))
        spacing = float(rng.uniform(2.2, 3.5))
        win_w = spacing * float(rng.uniform(0.35, 0.6))
        win_h = floor_h * float(rng.uniform(0.4, 0.6))
        n_cols = max(1, int(2 * half_u / spacing) - 1)
        n_rows = max(1, int(height / floor_h) - 1)
        u0 = -(n_cols - 1) / 2 * spacing
        v0 = -height / 2 + 0.8 * floor_h
        self.add(
            np.asarray(centre, dtype=np.float64),
            e1,
            _Y,
            half_u,
            height / 2,
            "facade",
            windows=(u0, v0, spacing, floor_h, win_w, win_h, float(n_cols), float(n_rows)),
        )

    def finish(
        self, category: str, *, pitch: float, roll: float, yaw: float, board: int | None = None
    ) -> Scene:
        """Rotate every quad into the camera frame (camera pitched up by ``pitch``, rolled by
        ``roll`` about its optical axis)."""
        R = _rotation("ZXY", [roll, -pitch, yaw])
        quads = tuple(
            dataclasses.replace(q, centre=R @ q.centre, e1=R @ q.e1, e2=R @ q.e2)
            for q in self.quads
        )
        sky = np.array([0.38, 0.55, 0.85]) * self.rng.uniform(0.9, 1.1, 3)
        return Scene(
            category=category,
            quads=quads,
            sky_colour=np.clip(sky, 0, 1),
            board=board,
            up=R @ np.array([0.0, -1.0, 0.0]),
        )


def _ground(b: _Builder, y: float, material: str, depth: float) -> None:
    """The ground from just behind the camera to ``depth``, 25 m to either side."""
    b.add(
        np.array([0.0, y, depth / 2 - 0.5]),
        _X,
        _Z,
        25.0,
        depth / 2 + 0.5,
        material,
        brightness=1.0,
        sun_factor=1.0,
    )


def make_scene(category: Category, rng: np.random.Generator) -> Scene:
    """A random scene of a category, 2.5-50 m from the camera.

    urban: asphalt street between facades with windows, parked cars, a tree, a facade closing
    the street at 25-50 m. nature: grass, trees and bushes at 3-50 m, a path, a tree line.
    object: a car or a block 2.5-5 m away in front of an urban or nature background.

    Args:
        category: ``"urban"``, ``"nature"`` or ``"object"``.
        rng: Source of randomness (the scene is a function of its state).

    Raises:
        ValueError: For an unknown category.
    """
    if category not in ("urban", "nature", "object"):
        raise ValueError(f"unknown category {category!r}; expected urban, nature or object")
    b = _Builder(rng)
    h = float(rng.uniform(1.55, 1.8))  # camera height above the ground: ground plane y = +h
    far = float(rng.uniform(26.0, 44.0))
    if category == "urban" or (category == "object" and rng.uniform() < 0.5):
        _urban(b, h, far, with_cars=category == "urban")
    else:
        _nature(b, h, far)
    if category == "object":
        z = float(rng.uniform(3.0, 5.0))
        x = float(rng.uniform(-0.6, 0.6))
        if rng.uniform() < 0.6:
            size = (
                float(rng.uniform(1.7, 1.9)),
                float(rng.uniform(1.4, 1.6)),
                float(rng.uniform(3.8, 4.6)),
            )
            b.box(
                np.array([x, h - size[1] / 2, z + size[2] / 2]),
                size,
                "car",
                yaw=float(rng.uniform(-0.5, 0.5)),
            )
        else:
            size = (
                float(rng.uniform(0.8, 1.6)),
                float(rng.uniform(0.8, 1.8)),
                float(rng.uniform(0.6, 1.2)),
            )
            b.box(
                np.array([x, h - size[1] / 2, z + size[2] / 2]),
                size,
                str(rng.choice(["facade", "vegetation"])),
                yaw=float(rng.uniform(-0.6, 0.6)),
            )
    pitch = float(rng.uniform(0.06, 0.14))  # looking slightly up keeps the ground beyond 2.5 m
    # small yaw: the scene (walls, tree line) must fill the view out to the image sides
    return b.finish(
        category,
        pitch=pitch,
        roll=LANDSCAPE_ROLL_RAD + float(rng.normal(0, 0.02)),
        yaw=float(np.clip(rng.normal(0, 0.06), -0.1, 0.1)),
    )


def _urban(b: _Builder, h: float, far: float, *, with_cars: bool) -> None:
    rng = b.rng
    _ground(b, h, "asphalt", far + 1.0)
    left, right = float(rng.uniform(4.0, 8.0)), float(rng.uniform(4.0, 8.0))
    for side, x in ((-1.0, -left), (1.0, right)):
        z0 = float(rng.uniform(2.5, 5.0))
        height = float(rng.uniform(8.0, 20.0))
        half = (far - z0) / 2
        # e1 along the street (away from the camera on the left wall, toward it on the right)
        e1 = _Z * -side
        b.wall_with_windows(np.array([x, h - height / 2, z0 + half]), e1, half, height)
    height = float(rng.uniform(10.0, 25.0))
    b.wall_with_windows(np.array([0.0, h - height / 2, far]), -_X, left + right, height)
    if with_cars:
        for _ in range(int(rng.integers(1, 4))):
            z = float(rng.uniform(4.0, min(far - 6.0, 22.0)))
            x = float(rng.choice([-left + 1.3, right - 1.3]))
            size = (1.8, float(rng.uniform(1.4, 1.6)), float(rng.uniform(3.8, 4.6)))
            b.box(
                np.array([x, h - size[1] / 2, z + size[2] / 2]),
                size,
                "car",
                yaw=float(rng.normal(0, 0.05)),
            )
    if rng.uniform() < 0.7:
        z = float(rng.uniform(8.0, far - 5.0))
        x = float(rng.choice([-left + 0.8, right - 0.8]))
        s = float(rng.uniform(2.0, 4.0))
        b.box(np.array([x, h - 2.5 - s / 2, z]), (s, s, s), "vegetation")


def _nature(b: _Builder, h: float, far: float) -> None:
    rng = b.rng
    _ground(b, h, "vegetation", far + 1.0)
    if rng.uniform() < 0.6:
        w = float(rng.uniform(1.5, 3.0))
        b.add(
            np.array([float(rng.uniform(-2, 2)), h - 0.01, far / 2]),
            _X,
            _Z,
            w / 2,
            far / 2 - 1.0,
            "asphalt",
            sun_factor=1.0,
            brightness=1.0,
        )
    height = float(rng.uniform(8.0, 16.0))
    b.add(np.array([0.0, h - height / 2, far]), -_X, _Y, 25.0, height / 2, "vegetation")
    for _ in range(int(rng.integers(4, 9))):
        z = float(rng.uniform(6.0, far - 3.0))
        x = float(rng.uniform(-0.6, 0.6)) * z
        s = float(rng.uniform(1.5, 5.0))
        trunk = float(rng.uniform(0.0, 2.5))
        b.box(
            np.array([x, h - trunk - s / 2, z]),
            (s, s, s),
            "vegetation",
            yaw=float(rng.uniform(-0.7, 0.7)),
        )
        if trunk > 0.5:
            b.box(
                np.array([x, h - trunk / 2, z]),
                (0.3, trunk, 0.3),
                "facade",
                colour=np.array([0.35, 0.25, 0.18]),
            )


def make_board_scene(
    rng: np.random.Generator,
    board: BoardSpec,
    *,
    distance_m: float,
    tilt_rad: float,
    direction: tuple[float, float],
) -> tuple[Scene, F64, F64]:
    """A board view: the board in front of a wall, in the rgb camera frame.

    Args:
        rng: Randomness for the wall and the in-plane rotation.
        board: The board.
        distance_m: Distance of the board centre from the camera.
        tilt_rad: Tilt of the board normal away from the viewing direction.
        direction: ``(x/z, y/z)`` of the board centre's viewing ray.

    Returns:
        ``(scene, R_board, t_board)``: ``X_rgb = R_board @ X_board + t_board`` with the board
        frame of :meth:`BoardSpec.object_points` (origin at the first inner corner).
    """
    cols, rows = board.inner_corners
    s = board.square_m
    d = np.array([direction[0], direction[1], 1.0])
    d /= np.linalg.norm(d)
    centre = d * distance_m
    # board axes facing the camera, long side mostly vertical (portrait), tilted and spun
    quarter = math.pi / 2 * (1 if rng.uniform() < 0.5 else -1) if rng.uniform() < 0.7 else 0.0
    spin = float(rng.uniform(-0.35, 0.35)) + quarter
    axis_angle = float(rng.uniform(0, 2 * math.pi))
    axis = np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])
    R_tilt = np.asarray(Rotation.from_rotvec(axis * tilt_rad).as_matrix())  # axis is unit
    R_face = _look_at(-d)  # columns: board x, board y, board normal (toward the camera)
    R_board = R_face @ R_tilt @ _rotation("Z", [spin])
    ex, ey = R_board[:, 0], R_board[:, 1]
    b = _Builder(rng)
    wall_z = distance_m + float(rng.uniform(1.2, 3.0))
    b.add(np.array([0.0, 0.0, wall_z]), _X, _Y, 6.0, 6.0, "facade", sun_factor=0.0)
    half_u = (cols + 1) / 2 * s + board.margin_squares * s
    half_v = (rows + 1) / 2 * s + board.margin_squares * s
    idx = b.add(
        centre,
        ex,
        ey,
        half_u,
        half_v,
        "board",
        colour=np.array([0.92, 0.92, 0.9]),
        brightness=float(rng.uniform(0.85, 1.05)),
        sun_factor=0.0,
    )
    # first inner corner: centre - ((cols-1)/2) s ex - ((rows-1)/2) s ey
    t_board = centre - ex * (cols - 1) / 2 * s - ey * (rows - 1) / 2 * s
    scene = Scene(
        category="board", quads=tuple(b.quads), sky_colour=np.array([0.5, 0.5, 0.5]), board=idx
    )
    return scene, R_board, t_board


def _look_at(normal: F64) -> F64:
    """Rotation whose third column is ``normal`` and whose first is as close to +x as possible."""
    n = normal / np.linalg.norm(normal)
    x = _X - n * float(n @ _X)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    return np.stack([x, y, n], axis=1)
