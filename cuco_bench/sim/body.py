"""Robot bodies: integer matrices of voxel types, and their validation.

``body[row][col]``, row 0 is the *top* row. Types: 0 empty, 1 rigid, 2 soft, 3 horizontal actuator,
4 vertical actuator (5, fixed, exists only in terrain). Two voxels are connected when they share a
side. A valid robot body is a non-empty, connected 2-D integer array with at least one actuator.
"""

from __future__ import annotations

from collections import deque

import numpy as np

EMPTY, RIGID, SOFT, H_ACT, V_ACT, FIXED = 0, 1, 2, 3, 4, 5
ROBOT_TYPES = (EMPTY, RIGID, SOFT, H_ACT, V_ACT)
TYPE_NAMES = {
    EMPTY: "empty",
    RIGID: "rigid",
    SOFT: "soft",
    H_ACT: "horizontal actuator",
    V_ACT: "vertical actuator",
    FIXED: "fixed",
}


def as_body_array(body, max_shape: tuple[int, int] | None = None, allow_fixed: bool = False) -> np.ndarray:
    """Return ``body`` as a 2-D int64 array, or raise ``ValueError`` naming what is wrong with it.

    Checks the shape and the types only (not connectivity: see :func:`validate_body`).
    """
    if isinstance(body, (list, tuple)):
        for r, row in enumerate(body):
            for c, cell in enumerate(row if isinstance(row, (list, tuple)) else ()):
                if isinstance(cell, (bool, np.bool_)):
                    raise ValueError(
                        f"body has {str(cell).lower()} at row {r}, column {c}, not a voxel type; valid "
                        f"types are 0..{FIXED if allow_fixed else V_ACT} (integers)"
                    )
    try:
        arr = np.asarray(body)
    except Exception:  # ragged nested lists and the like
        raise ValueError("body must be a 2-D integer array with rows of equal length") from None
    if arr.dtype == object:
        raise ValueError("body must be a 2-D integer array with rows of equal length")
    if arr.ndim != 2:
        raise ValueError(f"body must be a 2-D integer array, got {arr.ndim}-D with shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"body is empty (shape {arr.shape})")
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"body must hold integer voxel types, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise ValueError("body must hold integer voxel types, got non-integer values")
    arr = arr.astype(np.int64)
    top = FIXED if allow_fixed else V_ACT
    bad = (arr < 0) | (arr > top)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(
            f"body has voxel type {arr[r, c]} at row {r}, column {c}; valid types are 0..{top} "
            f"({', '.join(f'{k} {TYPE_NAMES[k]}' for k in range(top + 1))})"
        )
    if max_shape is not None and (arr.shape[0] > max_shape[0] or arr.shape[1] > max_shape[1]):
        raise ValueError(
            f"body of shape {arr.shape} is larger than the {max_shape[0]}x{max_shape[1]} that this world allows"
        )
    return arr


def components(body: np.ndarray) -> np.ndarray:
    """Label the 4-connected components of the non-empty voxels: -1 empty, 0, 1, ... in row-major order."""
    body = np.asarray(body)
    h, w = body.shape
    label = np.full((h, w), -1, dtype=np.int64)
    n = 0
    for r0 in range(h):
        for c0 in range(w):
            if body[r0, c0] == EMPTY or label[r0, c0] >= 0:
                continue
            label[r0, c0] = n
            queue = deque([(r0, c0)])
            while queue:
                r, c = queue.popleft()
                for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                    if 0 <= rr < h and 0 <= cc < w and body[rr, cc] != EMPTY and label[rr, cc] < 0:
                        label[rr, cc] = n
                        queue.append((rr, cc))
            n += 1
    return label


def is_connected(body) -> bool:
    """True when the non-empty voxels form one side-connected piece (and there is at least one)."""
    label = components(np.asarray(body))
    return label.max() == 0


def has_actuator(body) -> bool:
    """True when the body has at least one horizontal (3) or vertical (4) actuator."""
    body = np.asarray(body)
    return bool(np.any((body == H_ACT) | (body == V_ACT)))


def validate_body(body, max_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Return the body as an int64 array if it is a valid robot, else raise ``ValueError`` saying why."""
    arr = as_body_array(body, max_shape=max_shape)
    if not np.any(arr != EMPTY):
        raise ValueError(f"body of shape {arr.shape} has no voxels (all cells are 0)")
    n_parts = int(components(arr).max()) + 1
    if n_parts > 1:
        raise ValueError(
            f"body is disconnected: its voxels form {n_parts} separate pieces "
            "(voxels connect only through shared sides)"
        )
    if not has_actuator(arr):
        raise ValueError("body has no actuator: it needs at least one voxel of type 3 (horizontal) or 4 (vertical)")
    return arr


def is_valid_body(body) -> bool:
    """True when :func:`validate_body` would accept ``body``."""
    try:
        validate_body(body)
    except ValueError:
        return False
    return True


def actuator_cells(body) -> np.ndarray:
    """(row, col) of each actuator in row-major order: actuator i is row i of the result."""
    body = np.asarray(body)
    return np.argwhere((body == H_ACT) | (body == V_ACT))
