"""The CuCo paper's published numbers (Table 1: mean ± standard error over 7 runs, paper scale),
and the score bound each task's goal implies."""

METHODS = ["cuco", "cuco-ncu", "ga", "cppn_neat", "bo"]
METHOD_NAMES = {"cuco": "CuCo", "cuco-ncu": "CuCo-NCU", "ga": "GA", "cppn_neat": "CPPN-NEAT", "bo": "BO"}
TASKS = ["walker", "pusher", "jumper", "up_stepper", "platform_jumper", "thrower", "climber", "lifter"]
TASK_NAMES = {"walker": "Walker", "pusher": "Pusher", "jumper": "Jumper", "up_stepper": "UpStepper",
              "platform_jumper": "PlatformJumper", "thrower": "Thrower", "climber": "Climber", "lifter": "Lifter"}

# (mean, standard error); the paper marks Walker's 10.46/10.45 as reaching the upper bound
TABLE1 = {
    "walker": {"cuco": (10.46, 0.01), "cuco-ncu": (8.90, 2.01), "ga": (10.45, 0.02), "cppn_neat": (10.46, 0.01), "bo": (9.38, 1.13)},
    "pusher": {"cuco": (11.74, 1.43), "cuco-ncu": (1.73, 2.19), "ga": (7.88, 1.30), "cppn_neat": (9.66, 1.24), "bo": (8.73, 1.16)},
    "jumper": {"cuco": (13.08, 1.09), "cuco-ncu": (0.79, 1.98), "ga": (1.85, 1.31), "cppn_neat": (3.82, 2.33), "bo": (1.28, 0.78)},
    "up_stepper": {"cuco": (4.40, 0.28), "cuco-ncu": (2.45, 1.70), "ga": (2.58, 0.74), "cppn_neat": (3.65, 0.50), "bo": (2.43, 0.53)},
    "platform_jumper": {"cuco": (3.13, 0.93), "cuco-ncu": (1.58, 0.19), "ga": (2.03, 0.50), "cppn_neat": (2.36, 0.07), "bo": (1.60, 0.03)},
    "thrower": {"cuco": (3.59, 1.61), "cuco-ncu": (2.88, 0.60), "ga": (1.75, 0.19), "cppn_neat": (1.60, 0.28), "bo": (1.91, 0.21)},
    "climber": {"cuco": (0.54, 0.09), "cuco-ncu": (0.28, 0.28), "ga": (0.58, 0.66), "cppn_neat": (1.54, 0.52), "bo": (0.83, 0.91)},
    "lifter": {"cuco": (0.00, 0.00), "cuco-ncu": (0.00, 0.00), "ga": (0.04, 0.04), "cppn_neat": (0.00, 0.00), "bo": (0.10, 0.16)},
}

# The goal tasks' upper bound: a robot that reaches the goal line earns the distance from its start
# to the line plus the bonus. The largest body of the design space starts farthest along (its COM at
# 0.1 + half its extent), so  bound = goal - that start + bonus. Walker: 9.9 - 0.45 + 1 = 10.45, which
# is where the paper puts its stars. Tasks without a goal have no bound.
UPPER_BOUND = {
    "walker": 9.9 - (0.1 + 0.35) + 1.0,
    "up_stepper": 6.9 - (0.1 + 0.25) + 2.0,
    "climber": 8.6 - (0.1 + 0.25) + 1.0,
}
