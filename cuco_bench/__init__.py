"""cuco-bench: brain-body co-design of voxel-based soft robots on one simulator, tasks and budget."""

from .registry import register_envs

__version__ = "0.1.0"


def _register():
    try:
        register_envs()
    except ImportError:  # gymnasium missing: the simulator alone still works
        pass


_register()
