"""Headless rendering of worlds and bodies to RGB arrays, PNG and GIF (Pillow only; no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..atomic import atomic_write, check_output_file
from .body import EMPTY, FIXED, H_ACT, RIGID, SOFT, V_ACT, as_body_array

COLORS = {  # EvoGym's palette, roughly
    RIGID: (38, 38, 38),
    SOFT: (191, 191, 191),
    H_ACT: (253, 142, 62),
    V_ACT: (109, 175, 232),
    FIXED: (110, 110, 110),
}
BOX = (176, 112, 52)  # moving objects' voxels (boxes, beams, a soft bridge): brown, unlike the robot's
NAMES = {RIGID: "rigid", SOFT: "soft", H_ACT: "H actuator", V_ACT: "V actuator", FIXED: "fixed"}
BACKGROUND = (250, 250, 250)
EDGE = (60, 60, 60)


def render_frame(
    sim, w: int = 0, size: tuple[int, int] = (480, 240), scale: float = 200.0, center: tuple[float, float] | None = None
) -> np.ndarray:
    """An RGB array (height, width, 3) of world ``w`` of a :class:`BatchSim`.

    ``scale`` is pixels per length unit (a voxel is ``0.1 * scale`` pixels); the view is centred on
    ``center`` (default: the first object's centre of mass, so a camera that follows the robot).
    """
    width, height = size
    world = sim.worlds[w]
    if center is None:
        center = sim.com(w, 0) if len(world.obj_vox) else (world.width * 0.05, world.height * 0.05)
    cx, cy = float(center[0]), float(center[1])

    def to_px(xy):
        xy = np.asarray(xy, dtype=float)
        return np.stack([(xy[..., 0] - cx) * scale + width / 2, height / 2 - (xy[..., 1] - cy) * scale], -1)

    img = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(img)
    # terrain: static squares from the placements, only those in view
    x_lo, x_hi = cx - width / (2 * scale) - 0.1, cx + width / (2 * scale) + 0.1
    y_lo, y_hi = cy - height / (2 * scale) - 0.1, cy + height / (2 * scale) + 0.1
    static = set(world.static_names)
    for p in world.placements:
        if p.name not in static:
            continue
        h = p.cells.shape[0]
        for r, c in np.argwhere(p.cells != EMPTY):
            x0, y0 = (p.x + c) * 0.1, (p.y + h - 1 - r) * 0.1
            if x0 > x_hi or x0 + 0.1 < x_lo or y0 > y_hi or y0 + 0.1 < y_lo:
                continue
            quad = to_px([(x0, y0 + 0.1), (x0 + 0.1, y0 + 0.1), (x0 + 0.1, y0), (x0, y0)])
            draw.polygon([tuple(q) for q in quad], fill=COLORS[FIXED])
    # moving objects: their voxels as they deform
    for obj in range(len(world.obj_vox)):
        lo, hi = world.obj_vox[obj]
        corners = to_px(sim.voxel_corners(w, obj))
        robot = world.obj_is_robot[obj] if hasattr(world, "obj_is_robot") else obj == 0
        for quad, t in zip(corners, world.vox_type[lo:hi]):
            fill = COLORS.get(int(t), (200, 0, 200)) if robot or t == FIXED else BOX
            draw.polygon([tuple(q) for q in quad], fill=fill, outline=EDGE)
    return np.asarray(img)


def body_image(body, cell: int = 24, legend: bool = False, box: bool = False) -> np.ndarray:
    """An RGB array of a body matrix (row 0 at the top), one ``cell``-pixel square per voxel; with
    ``legend``, a key of the materials below it (and of the box, with ``box``: a task with one)."""
    body = as_body_array(body, allow_fixed=True)
    h, w = body.shape
    entries = []
    if legend:
        entries = [(COLORS[t], NAMES[t]) for t in (RIGID, SOFT, H_ACT, V_ACT)]
        entries += [(COLORS[FIXED], NAMES[FIXED])] if (body == FIXED).any() else []
        entries += [(BOX, "box (in the task)")] if box else []
    row_h, sw = 14, 10
    width = max(w * cell + 2, 130 if entries else 0)
    img = Image.new("RGB", (width, h * cell + 2 + (len(entries) * row_h + 6 if entries else 0)), BACKGROUND)
    draw = ImageDraw.Draw(img)
    for r in range(h):
        for c in range(w):
            t = int(body[r, c])
            if t != EMPTY:
                draw.rectangle(
                    [c * cell + 1, r * cell + 1, (c + 1) * cell, (r + 1) * cell], fill=COLORS[t], outline=EDGE
                )
    y = h * cell + 2 + 4
    for color, label in entries:
        draw.rectangle([2, y + 1, 2 + sw, y + 1 + sw], fill=color, outline=EDGE)
        draw.text((2 + sw + 5, y), label, fill=(20, 20, 20))
        y += row_h
    return np.asarray(img)


def _write_atomically(path: Path, write, what: str) -> Path:
    """``write(tmp)`` to ``path`` via :func:`cuco_bench.atomic.atomic_write`, after checking that ``path``
    can be a file."""
    return atomic_write(check_output_file(path, what), write)


def save_png(frame: np.ndarray, path) -> Path:
    """Write an RGB array as a PNG (atomically: a temporary file, then a rename)."""
    img = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    return _write_atomically(path, lambda tmp: img.save(tmp, format="PNG"), "PNG file")


def save_gif(frames, path, fps: float = 30.0) -> Path:
    """Write a sequence of RGB arrays as a looping GIF (atomically)."""
    frames = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    return _write_atomically(
        path,
        lambda tmp: frames[0].save(
            tmp, format="GIF", save_all=True, append_images=frames[1:], duration=max(int(1000 / fps), 20), loop=0
        ),
        "GIF file",
    )
