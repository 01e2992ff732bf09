"""EvoGym's physical constants (docs/design.md, "The simulator"). Units: voxel edge 0.1 length units, mass 1 per point.

The numba kernels read these at compile time and cache the machine code keyed on kernels.py: after
changing a value here, touch kernels.py (or delete its __pycache__) so the cache is rebuilt.
"""

CELL = 0.1  # voxel edge length
MASS = 1.0  # mass of every point
DT = 1e-4  # RK4 time step
SUBSTEPS = 30  # RK4 steps per environment step (0.003 time units)
GRAVITY = 110.0  # acceleration, -y
DRAG = 0.1  # viscous drag coefficient on every point (force = -DRAG * v)

# spring constants: side ("main") and diagonal ("structural") springs per material
K_RIGID_SIDE = 300000000.0 / 3.5
K_RIGID_DIAG = K_RIGID_SIDE / 2.0
K_ACT_SIDE = 300000000.0 / 5
K_ACT_DIAG = K_ACT_SIDE / 2.0
K_SOFT_SIDE = 300000000.0 / 6
K_SOFT_DIAG = K_SOFT_SIDE / 4.0

RELAX = 0.006  # rest-length relaxation: L_eq <- d + RELAX * (L_goal - d)
ACTION_MIN, ACTION_MAX = 0.6, 1.6  # actuation ratio range of a driven side
STRAIN_MAX = 0.25  # springs are projected back into [0.75, 1.25] x rest length ...
STRAIN_GAIN = 0.8  # ... by this fraction of the excess
RIGID_STRAIN_MAX = 0.03  # rigid voxels' sides, then, into [0.97, 1.03] x rest length
RIGID_GAIN = 0.5  # ... by this fraction of half the excess per endpoint

GROUND_K = 2000000.0 * 7  # implicit ground below y = 0: normal force -GROUND_K * y
FRICTION_DYN = 0.2  # dynamic friction constant (ground and objects)
CONTACT_K = 300000.0 * 7  # point-in-voxel contact stiffness
CONTACT_BASE = 0.005  # contact force = CONTACT_K * (CONTACT_BASE + depth)
CONTACT_DAMPING = 140.0  # damping of the normal velocity in contact
CONTACT_FRICTION = 150.0 * 8  # object friction gain
PARALLEL_TOL = 0.0001  # |cross| below which two sides count as parallel
