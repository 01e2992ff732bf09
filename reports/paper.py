"""The CuCo paper's published numbers (Table 1: mean ± standard error over 7 runs, paper scale),
the score bound each task's goal implies, and what the reports call a method and its variant.

A run's algorithm is a method's plain name (``cuco``: the official code's behaviour) or
``<method>+<variant>`` (``cuco+corrected``: cuco-bench's corrections, see ``Algorithm.variants``); its
run directory ``<results>/<scale>/<task>/<algorithm>/seed-<n>/`` carries that full name.
:func:`split_method`, :func:`method_name` and :func:`method_label` go between the two, and
:func:`variant_note` says what a variant is. The paper's numbers are by plain method (the official code).
"""

METHODS = ["cuco", "cuco-ncu", "ga", "cppn_neat", "bo"]
METHOD_NAMES = {"cuco": "CuCo", "cuco-ncu": "CuCo-NCU", "ga": "GA", "cppn_neat": "CPPN-NEAT", "bo": "BO"}
# every algorithm a report names: Table 1's methods and CuCo's ablation variants
ALGORITHM_NAMES = {
    **METHOD_NAMES,
    "cuco-nat": "CuCo-NAT",
    "cuco-nim": "CuCo-NIM",
    "cuco-nid": "CuCo-NID",
    "cuco-nic": "CuCo-NIC",
    "cuco-nidc": "CuCo-NIDC",
    "cuco-cppn": "CuCo-CPPN",
}
TASKS = ["walker", "pusher", "jumper", "up_stepper", "platform_jumper", "thrower", "climber", "lifter"]
TASK_NAMES = {
    "walker": "Walker",
    "pusher": "Pusher",
    "jumper": "Jumper",
    "up_stepper": "UpStepper",
    "platform_jumper": "PlatformJumper",
    "thrower": "Thrower",
    "climber": "Climber",
    "lifter": "Lifter",
}

# (mean, standard error); the paper marks Walker's 10.46/10.45 as reaching the upper bound
TABLE1 = {
    "walker": {
        "cuco": (10.46, 0.01),
        "cuco-ncu": (8.90, 2.01),
        "ga": (10.45, 0.02),
        "cppn_neat": (10.46, 0.01),
        "bo": (9.38, 1.13),
    },
    "pusher": {
        "cuco": (11.74, 1.43),
        "cuco-ncu": (1.73, 2.19),
        "ga": (7.88, 1.30),
        "cppn_neat": (9.66, 1.24),
        "bo": (8.73, 1.16),
    },
    "jumper": {
        "cuco": (13.08, 1.09),
        "cuco-ncu": (0.79, 1.98),
        "ga": (1.85, 1.31),
        "cppn_neat": (3.82, 2.33),
        "bo": (1.28, 0.78),
    },
    "up_stepper": {
        "cuco": (4.40, 0.28),
        "cuco-ncu": (2.45, 1.70),
        "ga": (2.58, 0.74),
        "cppn_neat": (3.65, 0.50),
        "bo": (2.43, 0.53),
    },
    "platform_jumper": {
        "cuco": (3.13, 0.93),
        "cuco-ncu": (1.58, 0.19),
        "ga": (2.03, 0.50),
        "cppn_neat": (2.36, 0.07),
        "bo": (1.60, 0.03),
    },
    "thrower": {
        "cuco": (3.59, 1.61),
        "cuco-ncu": (2.88, 0.60),
        "ga": (1.75, 0.19),
        "cppn_neat": (1.60, 0.28),
        "bo": (1.91, 0.21),
    },
    "climber": {
        "cuco": (0.54, 0.09),
        "cuco-ncu": (0.28, 0.28),
        "ga": (0.58, 0.66),
        "cppn_neat": (1.54, 0.52),
        "bo": (0.83, 0.91),
    },
    "lifter": {
        "cuco": (0.00, 0.00),
        "cuco-ncu": (0.00, 0.00),
        "ga": (0.04, 0.04),
        "cppn_neat": (0.00, 0.00),
        "bo": (0.10, 0.16),
    },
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


# ---- methods and their variants -------------------------------------------------------------------
OFFICIAL = "official"  # what the reports call the plain names' variant
# variant -> what it is (one line); the reports print "<variant>: <note>" for each variant they show
VARIANT_NOTES = {
    OFFICIAL: "the official code's behaviour (the algorithms' plain names)",
    "corrected": "cuco-bench's three corrections of the official code (see docs/validation.md)",
    "corrected-v0": "the corrected variant before issue 26 changed BO, CuCo-NCU and CuCo-NAT",
}


def normal_variant(variant) -> str:
    """A variant as a run's name carries it: "" for the plain names (None, "", "official"), else itself."""
    v = str(variant or "").strip().lower().lstrip("+")
    return "" if v in ("", OFFICIAL) else v


def split_method(name) -> tuple[str, str]:
    """A run's algorithm name as (method, variant): ``cuco+corrected`` -> ("cuco", "corrected"),
    ``cuco`` -> ("cuco", "")."""
    base, _, variant = str(name).strip().partition("+")
    return base, normal_variant(variant)


def method_name(method: str, variant="") -> str:
    """The algorithm name (and run folder) of a method's variant: ("cuco", "corrected") -> cuco+corrected."""
    variant = normal_variant(variant)
    return f"{method}+{variant}" if variant else method


def variant_label(variant) -> str:
    """ "official" for the plain names, else the variant's name."""
    return normal_variant(variant) or OFFICIAL


def method_label(name, variant=None, names=ALGORITHM_NAMES) -> str:
    """The display name of a run's algorithm: ``cuco+corrected`` (or "cuco", "corrected") ->
    "CuCo (corrected)"; a plain name -> "CuCo"."""
    base, v = split_method(name)
    v = normal_variant(variant) if variant is not None else v
    shown = names.get(base, base)
    return f"{shown} ({v})" if v else shown


def variant_note(variant) -> str:
    """One line saying what a variant is: "corrected: cuco-bench's three corrections ..."."""
    label = variant_label(variant)
    return f"{label}: " + VARIANT_NOTES.get(label, "a named variant of the algorithms' settings (Algorithm.variants)")


def variant_caption(variant) -> str:
    """The variant a report shows, for its title or caption: "variant: corrected — cuco-bench's ..."."""
    label = variant_label(variant)
    return f"variant: {label} — " + variant_note(label)[len(label) + 2 :]


def method_order(name) -> tuple:
    """Sort key of a run's algorithm name: Table 1's method order, then official, corrected, others."""
    base, v = split_method(name)
    known = list(ALGORITHM_NAMES)
    variants = list(VARIANT_NOTES)
    return (
        known.index(base) if base in known else len(known),
        base,
        variants.index(variant_label(v)) if variant_label(v) in variants else len(variants),
        v,
    )
