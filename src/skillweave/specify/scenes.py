"""Tabletop scenes (§4.7.1, Fig 25-26): random kitchen items, a NumPy 2-D top-down renderer, symbols.

Table coordinates are in [0, 1]², x to the right, y up; the start is bottom-left and the goal top-right.
Images are uint8, shape (100, 100, 3), row 0 at the top. Ground-truth symbols (type, centre, extent,
orientation) stand in for the thesis's object detector. Two appearance sets exist: ``"train"`` and a
``"novel"`` set (other colours, sizes, shapes: fork instead of knife, patterned plate...) used only
for test scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ITEM_TYPES: tuple[str, ...] = ("bowl", "plate", "cutlery", "glass")
START = np.array([0.08, 0.08])
GOAL = np.array([0.92, 0.92])
IMAGE_SIZE = 100
TABLE_RGB = np.array([150.0, 108.0, 68.0])
DIAG_BAND = 0.3  # item centres lie within this distance of the start-goal diagonal


@dataclass(frozen=True)
class Appearance:
    """How one item type is drawn: main colour, detail colour, size (table units) and shape style."""

    rgb: tuple[int, int, int]
    detail_rgb: tuple[int, int, int]
    radius: float  # disks: outer radius; cutlery: half length
    style: str  # "plate" | "rim_plate" | "bowl" | "glass" | "knife" | "fork"


APPEARANCES: dict[str, dict[str, Appearance]] = {
    "train": {
        "plate": Appearance((236, 236, 230), (196, 196, 190), 0.085, "plate"),
        "bowl": Appearance((70, 150, 80), (125, 195, 125), 0.065, "bowl"),
        "glass": Appearance((175, 212, 240), (85, 135, 200), 0.042, "glass"),
        "cutlery": Appearance((168, 168, 178), (120, 120, 130), 0.09, "knife"),
    },
    "novel": {
        "plate": Appearance((240, 226, 192), (115, 135, 200), 0.095, "rim_plate"),
        "bowl": Appearance((185, 72, 60), (215, 130, 105), 0.072, "bowl"),
        "glass": Appearance((200, 205, 245), (120, 115, 200), 0.047, "glass"),
        "cutlery": Appearance((125, 125, 140), (95, 95, 110), 0.10, "fork"),
    },
}
CUTLERY_HALF_WIDTH = 0.012


@dataclass(frozen=True)
class Symbol:
    """One detected item: type, centre (table units), extent and orientation (radians, cutlery only)."""

    type: str
    x: float
    y: float
    extent: float  # disk radius, or cutlery half length
    angle: float = 0.0


@dataclass
class Scene:
    """A tabletop scene: its symbols, appearance set and a per-scene table texture seed."""

    symbols: list[Symbol]
    appearance: str = "train"
    texture_seed: int = 0
    start: np.ndarray = field(default_factory=lambda: START.copy())
    goal: np.ndarray = field(default_factory=lambda: GOAL.copy())


def symbol_distance(points: np.ndarray, symbols: list[Symbol]) -> np.ndarray:
    """Distance from points to each symbol's extent (0 inside).

    Args:
        points: array, shape (..., 2), table units.
        symbols: k symbols.

    Returns:
        array, shape (..., k).
    """
    pts = np.asarray(points, dtype=np.float64)
    out = np.empty((*pts.shape[:-1], len(symbols)))
    for j, s in enumerate(symbols):
        d = pts - np.array([s.x, s.y])
        if s.type == "cutlery":
            u = np.array([np.cos(s.angle), np.sin(s.angle)])
            along = np.clip(d @ u, -s.extent, s.extent)
            dist = np.linalg.norm(d - along[..., None] * u, axis=-1) - CUTLERY_HALF_WIDTH
        else:
            dist = np.linalg.norm(d, axis=-1) - s.extent
        out[..., j] = np.maximum(dist, 0.0)
    return out


def random_symbol(item_type: str, appearance: str, rng: np.random.Generator, lo: float = 0.18,
                  hi: float = 0.82) -> Symbol:
    """A symbol of ``item_type`` at a uniform position in [lo, hi]², with the set's size (±10 %)."""
    app = APPEARANCES[appearance][item_type]
    x, y = rng.uniform(lo, hi, size=2)
    return Symbol(item_type, float(x), float(y), float(app.radius * rng.uniform(0.9, 1.1)),
                  float(rng.uniform(0, np.pi)))


def random_scene(rng: np.random.Generator, appearance: str = "train", n_items: tuple[int, int] = (2, 3),
                 min_gap: float = 0.02, diag_band: float = DIAG_BAND) -> Scene:
    """Random scene: 2-3 items, at least one glass and one non-glass item, no overlaps, start/goal clear.

    Item centres lie within ``diag_band`` of the start-goal diagonal, where demonstrations pass.
    """
    n = int(rng.integers(n_items[0], n_items[1] + 1))
    types = ["glass", str(rng.choice(["bowl", "plate", "cutlery"]))]
    types += [str(t) for t in rng.choice(ITEM_TYPES, size=n - 2)]
    rng.shuffle(types)
    symbols: list[Symbol] = []
    for t in types:
        for _ in range(200):
            s = random_symbol(t, appearance, rng)
            if abs(s.x - s.y) / np.sqrt(2) > diag_band:
                continue
            ends = symbol_distance(np.stack([START, GOAL]), [s])
            if ends.min() < 0.08:
                continue
            if all(_gap(s, o) > min_gap for o in symbols):
                symbols.append(s)
                break
    return Scene(symbols, appearance, int(rng.integers(2**31)))


def _gap(a: Symbol, b: Symbol) -> float:
    ra = a.extent if a.type != "cutlery" else a.extent + CUTLERY_HALF_WIDTH
    rb = b.extent if b.type != "cutlery" else b.extent + CUTLERY_HALF_WIDTH
    return float(np.hypot(a.x - b.x, a.y - b.y) - ra - rb)


_PIX = (np.arange(IMAGE_SIZE) + 0.5) / IMAGE_SIZE
_GX, _GY = np.meshgrid(_PIX, 1.0 - _PIX)  # table coords of each pixel centre, row 0 at the top
_GRID = np.stack([_GX, _GY], axis=-1)


def render_table(texture_seed: int) -> np.ndarray:
    """Empty wooden table, float array, shape (100, 100, 3), with a faint per-scene grain."""
    rng = np.random.default_rng(texture_seed)
    a = rng.uniform(0, np.pi)
    along = _GX * np.cos(a) + _GY * np.sin(a)
    grain = np.sin(along * rng.uniform(40, 70) + rng.uniform(0, 6)) * 6 + rng.normal(0, 3, _GY.shape)
    return np.clip(TABLE_RGB + grain[..., None] * np.array([1.0, 0.8, 0.6]), 0, 255)


def draw_symbol(image: np.ndarray, s: Symbol, appearance: str) -> np.ndarray:
    """Paint ``s`` onto a float image, shape (100, 100, 3), in place; returns the image."""
    app = APPEARANCES[appearance][s.type]
    col, det = np.array(app.rgb, float), np.array(app.detail_rgb, float)
    d = _GRID - np.array([s.x, s.y])
    r = np.linalg.norm(d, axis=-1)
    if s.type == "cutlery":
        u = np.array([np.cos(s.angle), np.sin(s.angle)])
        v = np.array([-u[1], u[0]])
        a, b = d @ u, d @ v
        handle = (np.abs(a) <= s.extent) & (np.abs(b) <= CUTLERY_HALF_WIDTH)
        image[handle] = col
        if app.style == "fork":  # three tines spreading out at the head
            head = (a > s.extent * 0.35) & (a <= s.extent) & (np.abs(b) <= CUTLERY_HALF_WIDTH * 2.5)
            tines = head & (np.mod(b / CUTLERY_HALF_WIDTH + 0.5, 1.6) < 0.8)
            image[head] = TABLE_RGB * 0.3 + image[head] * 0.7
            image[tines] = det
        else:  # knife: darker blade half
            image[handle & (a > 0)] = det
        return image
    image[r <= s.extent] = col
    if app.style == "plate":
        image[(r <= s.extent * 0.88) & (r > s.extent * 0.8)] = det
    elif app.style == "rim_plate":
        image[(r <= s.extent) & (r > s.extent * 0.78)] = det
        image[r <= s.extent * 0.25] = det
    elif app.style == "bowl":
        image[r <= s.extent * 0.62] = det
    elif app.style == "glass":  # translucent: table shows through, bright rim
        inside = r <= s.extent * 0.75
        image[inside] = 0.55 * image[inside] + 0.45 * col
        image[(r <= s.extent) & (r > s.extent * 0.75)] = det
    return image


def render(scene: Scene) -> np.ndarray:
    """Render ``scene`` top-down: uint8 array, shape (100, 100, 3)."""
    img = render_table(scene.texture_seed)
    for s in scene.symbols:
        draw_symbol(img, s, scene.appearance)
    return np.clip(img, 0, 255).astype(np.uint8)


def overlay_symbol(image: np.ndarray, s: Symbol, appearance: str) -> np.ndarray:
    """Add item ``s`` on top of an existing image (the do(add item) intervention, Eq. 13); uint8 copy."""
    img = image.astype(np.float64)
    draw_symbol(img, s, appearance)
    return np.clip(img, 0, 255).astype(np.uint8)
