"""cuco-bench: brain-body co-design of voxel-based soft robots on one simulator, tasks and budget."""

__version__ = "0.1.0"


def _register():
    try:
        from .registry import register_envs

        register_envs()
    except ImportError:  # gymnasium missing: the simulator alone still works
        pass


_register()
