"""EvoGym's 2-D voxel physics, compiled with numba and batched over many worlds (docs/design.md, "The simulator")."""

from .batch import BatchSim
from .body import (
    EMPTY,
    FIXED,
    H_ACT,
    RIGID,
    SOFT,
    V_ACT,
    actuator_cells,
    as_body_array,
    components,
    has_actuator,
    is_connected,
    is_valid_body,
    validate_body,
)
from .evogym_files import read_evogym_object, read_evogym_world
from .maps import load_map, map_placements, read_map_file, task_world, walker_world
from .observe import orientation
from .world import Placement, World, build_object, build_world

__all__ = [
    "BatchSim",
    "orientation",
    "EMPTY",
    "RIGID",
    "SOFT",
    "H_ACT",
    "V_ACT",
    "FIXED",
    "actuator_cells",
    "as_body_array",
    "components",
    "has_actuator",
    "is_connected",
    "is_valid_body",
    "validate_body",
    "load_map",
    "read_evogym_object",
    "read_evogym_world",
    "read_map_file",
    "map_placements",
    "task_world",
    "walker_world",
    "Placement",
    "World",
    "build_object",
    "build_world",
]
