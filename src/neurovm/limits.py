"""Every numeric bound an input must respect, in one place (README "Limits of inputs").

A bound is here because something downstream cannot go past it, not to be tidy: the reason is
next to each one. Problem files, command-line flags and checkpoints are all checked against
these numbers before any work starts, so an out-of-range input is one line and exit status 2,
never a hang, a ``MemoryError`` or a traceback.

Standard library only: ``blocks/problem.py`` (which must not import click or torch) reads it
(``checked_bool`` imports numpy when it is called).
"""

from __future__ import annotations

import math
import re

#: How a number is typed, wherever one is read from text (directives, --world, float flags):
#: ASCII digits with an optional sign, point and exponent. Python's float() also takes
#: ``1_000``, other scripts' digits and ``nan``/``inf``, which no input here means.
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def decimal(text: str) -> float | None:
    """The float that ``text`` (surrounding spaces aside) types in :data:`DECIMAL`'s form,
    else None. May be infinite (``1e999``): the caller bounds it."""
    text = text.strip()
    return float(text) if DECIMAL.fullmatch(text) else None


def typed_misfit(text: str, lo: float, hi: float, lo_open: bool = False) -> str | None:
    """What is wrong with the number ``text`` types (:func:`decimal` took it) that its float
    hides: ``"rounds to 0"`` (``1e-400``), ``"out of range"`` where the typed value lies
    outside ``[lo, hi]`` (``(lo, hi]``) but its float does not (``1.00000000000000001`` is
    1.0); else None. Bounds are compared as their shortest decimal (0.05, not 0.05000...03)."""
    from decimal import Decimal, InvalidOperation

    x = float(text)
    try:
        typed = Decimal(text.strip())
        if x == 0 and typed != 0:
            return "rounds to 0"
        low, high = Decimal(repr(float(lo))), Decimal(repr(float(hi)))
        inside = (low < typed if lo_open else low <= typed) and typed <= high
    except InvalidOperation:  # (fuzz25 A1: an exponent past Decimal's range, 1e-999...9)
        mantissa = text.strip().lower().split("e")[0]
        return "rounds to 0" if x == 0 and any(c in "123456789" for c in mantissa) else None
    if math.isfinite(x) and not inside and (lo < x if lo_open else lo <= x) and x <= hi:
        return "out of range"
    return None

# --------------------------------------------------------------------------- problems

#: Bases (towers) of a problem. The restacking program recurses once per base on the
#: machine's 32-entry stack (``unstack_all``, ``free_spot``, ``stack_all``) and twice per
#: level (``unstack_from``): at 16 bases a sampled 3-high problem overflows it. 10 bases with
#: towers of 6 are checked case by case (tests/test_bad_input.py). The world's arc is 0.25 m
#: long: at 10 bases 8 mm of air is left between neighbouring cubes for the open jaws (a
#: 7-block problem on 10 bases is solved in PyBullet; 10 blocks on 10 fail in about one
#: problem of five, README "Where the program fails"); beyond, the jaws meet the neighbours.
MAX_BASES = 10
#: Fewest bases the PyBullet world (and the sampler) can lay out on its arc.
MIN_SIM_BASES = 2
#: Tallest tower of a problem without physics (``--sim none``): two stack entries per level.
MAX_HEIGHT = 6
#: Tallest tower the PyBullet world holds (levels 0..3, 3 is the perch above a full tower).
SIM_MAX_HEIGHT = 3
#: Blocks of a problem the program can solve: its unstack phase puts every block on the
#: ground, one per base (checked by ``blocks.machine.check_solvable``).
MAX_BLOCKS = MAX_BASES
#: Digits of a block number ``b<n>``; more cannot name a block of a problem within the bounds
#: above, and Python refuses to convert an integer of more than 4,300 digits at all.
MAX_BLOCK_DIGITS = 4
#: Digits of any integer in a problem file (JSON). Every meaningful number has at most two.
MAX_JSON_INT_DIGITS = 20
#: Nesting of a problem file's JSON (a problem set, a problem, its towers, a tower: 4 levels).
#: Deeper values are refused when read: json.loads takes about 980 levels, and a message
#: naming such a value could not render it (prob34 X1: a RecursionError traceback).
MAX_JSON_DEPTH = 64
#: Size of a problem file or problem set (bytes): 100,000 problems fit in far less.
MAX_PROBLEM_FILE_BYTES = 64 * 2**20
#: Size of a program file (bytes): a 50,000-line program is about 1 MB; /dev/zero is endless.
MAX_PROGRAM_FILE_BYTES = 64 * 2**20
#: Pixels of a rendered frame's side (render --width/--height, the Gym env's render_size):
#: a frame of 6000 x 6000 took 39 s and 1.4 GB, one of 100000 x 100000 crashed PyBullet.
MAX_RENDER_SIDE = 2048
#: Lines of a program: assembly keeps about 1.4 kB and takes about 50 us a line, so 250,000
#: lines cost some 350 MB and 15 s; a machine of that many addresses is already over the
#: NVM's build limit (fuzz18 B5: a million-line file took 70 s and 1.4 GB before its refusal).
MAX_PROGRAM_LINES = 250_000
#: Length of one line of an appended record file (trials.jsonl, problems.jsonl): a record is
#: about 1 kB; a longer line is no record, and a torn tail past it is not read into memory.
MAX_RECORD_LINE_BYTES = 16 * 2**20
#: Digits of an integer in a directive (.stack, .heap, .real, .codec): any size a machine
#: could be built at has at most 12 (the build limit refuses far smaller ones).
MAX_DIRECTIVE_DIGITS = 12
#: Neurons per symbol of ``.codec R random xF``.
MAX_CODEC_FACTOR = 10**6

# --------------------------------------------------------------------------- flags

#: ``--seed``: a non-negative integer that fits in 63 bits (numpy's SeedSequence refuses
#: negative seeds; torch, JSON and CSV readers keep 63-bit integers exactly).
MAX_SEED = 2**63 - 1
SEED_WHY = "a seed is a non-negative integer below 2**63"
#: ``--workers``: processes are started one per worker; more than this is a typo.
MAX_WORKERS = 256
#: ``validate --trials`` per block count. Jobs are generated lazily, so this bounds only the
#: integers written to ``trials.jsonl``.
MAX_TRIALS = 10**12
#: ``run --max-ticks``: about two minutes of NVM time for a program that never halts.
MAX_RUN_TICKS = 10**6
#: ``run --input``: symbols given to ``in``. One ``in`` reads one symbol per tick, so a run
#: within ``--max-ticks`` can never read more.
MAX_INPUT_SYMBOLS = MAX_RUN_TICKS
#: ``train --iterations``.
MAX_ITERATIONS = 10**6
#: ``train --problems``, ``evaluate --problems``: problems of one batched NVM run (with
#: autograd through every tick in training: memory grows linearly with it).
MAX_PROBLEMS = 256
#: ``train --episodes``, ``evaluate --noisy``: episodes per problem.
MAX_EPISODES = 128
#: ``survey --problems`` and ``survey --gallery`` (failures pictured).
MAX_SURVEY_PROBLEMS = 10**5  # survey.json holds a record (about 1 kB) per problem
MAX_GALLERY = 1000
#: ``train --repeats``.
MAX_REPEATS = 100
#: The largest size of a run's result number that ``tune-table`` reads (a held-out episode's
#: symbolic distance or movement penalty, metrics.csv's mean reward and distance that Figure
#: 14 draws): no run comes near (a distance is at most 10 blocks, a penalty about 1), and
#: sums and squares of numbers this size stay far inside a float's range, where a finite
#: 1e160 overflowed the t interval and 1e308 matplotlib's ticks (cmp34 X1).
MAX_RESULT_MAGNITUDE = 1e9
#: The longest a training run's summary may say it took (s), 100 years: no run comes near
#: (the paper's budget is 31 min here, 10**6 iterations about a year); past it the table's
#: wall time was a 300-digit cell (cmp34 X7). Its held-out check: a year at most, the rule
#: ``train --resume`` holds a saved check to (``experiments.train.MAX_CHECK_SECONDS``).
MAX_RUN_SECONDS = 100 * 365.25 * 24 * 3600.0
#: ``train --lr``: Adam's step size, in (0, MAX_LR]. Beyond 1 every step leaves the compiled
#: weights' range (they are within [-2, 2]).
MAX_LR = 1.0
#: ``train --epsilon``: the exploration noise's standard deviation (rad), in
#: [MIN_EPSILON, MAX_EPSILON]. One radian is 57 degrees of noise on every joint: anything
#: larger is not exploration. Below a microradian the noise is under float32's resolution of
#: a joint angle, and the policy's log-density (which divides by epsilon squared) overflows
#: from about 1e-154 (fuzz15 F12: --epsilon 1e-200 wrote NaN weights).
MIN_EPSILON = 1e-6
MAX_EPSILON = 1.0

# --------------------------------------------------------------------------- builds

#: Default ceiling on the memory one NVM build may allocate (fits a 24 GiB machine with room
#: to spare); NEUROVM_MAX_BUILD_BYTES or a ``max_build_bytes`` argument changes it
#: (:func:`neurovm.machine.check_build_bytes`).
DEFAULT_MAX_BUILD_BYTES = 4 * 2**30

# --------------------------------------------------------------------------- messages

#: Characters of an offending value quoted in a one-line message.
SHOW_LIMIT = 60
#: Characters of a whole one-line error message.
MESSAGE_LIMIT = 400

# --------------------------------------------------------------------------- world settings

#: ``--world``: the bounds of each perturbation of the PyBullet world
#: (:mod:`neurovm.sim.perturb`), name -> (lowest, highest), closed. Each bound is where the
#: world stops being the paper's task rather than a harder version of it:
WORLD_BOUNDS = {
    # cube side drawn from s (1 +- spread): the closed jaws' plates stand 17.2 mm apart (the
    # fingertips 20 mm, less the plates' 3 mm), so a cube narrower than about 17.7 mm is not
    # squeezed and stays on the ground (kin32 X4, lifted by tc/pc at level 0: 1 of 40 cubes
    # of 17.2-17.4 mm, 25 of 30 of 17.6-17.8 mm, every one of 155 from 17.8 to 18.6 mm); at
    # the old bound 0.2 one cube in five could not be lifted at all. 0.1: 18 mm at least
    "size_spread": (0.0, 0.1),
    # cube mass drawn from m (1 +- spread): a mass must stay positive
    "mass_spread": (0.0, 0.9),
    # cube lateral friction times this: below 0.05 nothing can be lifted, above 4 cubes glue
    "friction_scale": (0.05, 4.0),
    # per-episode offset of every joint target (rad): 0.2 rad of m1 is 3 cm at the bases
    "servo_bias": (0.0, 0.2),
    # a fixed offset of the arm's joint targets, the same every episode (rad)
    "servo_offset": (0.0, 0.2),
    # the same for the gripper m6 (rad): 0.2 rad is about the whole opening of the jaws
    "grip_bias": (0.0, 0.2),
    # the servos' position gain times this (lower: the joints lag the command more)
    "servo_gain_scale": (0.1, 4.0),
    # per-cube offset in x and y at reset (m): each cube of a tower is offset on its own, so
    # two of them stand up to 2 x jitter apart in x and y (eq. 10 wants < s/2), and more along
    # the faces of cubes turned by their base's yaw: towers fell at reset (kin32 X4: start
    # pairs no longer on top after the reset's settling, two towers of three on 7 bases,
    # 150 world seeds: 0 of 600 at 0.004, 1 at 0.0045, 6 at 0.005; 139 of 240 at the old
    # bound 0.01), so episodes were scored on starts the world never held
    "base_jitter": (0.0, 0.004),
    # per-cube yaw offset at reset (rad): a quarter turn is the same cube again
    "yaw_jitter": (0.0, 0.785),
}
#: Characters of a ``--world`` setting (seven fields of a few digits each fit in far less).
MAX_WORLD_SPEC = 400
#: The keys of a setting, in :class:`neurovm.sim.perturb.WorldSetting`'s field order, and the
#: help of every command's --world (validate, train, evaluate, survey: world35 X5, where
#: evaluate's and survey's named no key and train's neither).
WORLD_KEYS = ("size_spread", "mass_spread", "friction_scale", "servo_bias", "grip_bias",
              "servo_gain_scale", "base_jitter", "yaw_jitter", "servo_offset")
WORLD_HELP = ("Perturbations of the PyBullet world: a preset (default, hard), KEY=VALUE,... or "
              "hard,KEY=VALUE,... (README \"A world as hard as the paper's\"; keys "
              f"{', '.join(WORLD_KEYS)})")


# ------------------------------------------------------------------ argument checks
# (of every public call; re-exported by neurovm.trace, where they were first)


def checked_count(value, name: str, minimum: int = 0) -> int:
    """An integer argument of a public call (``max_ticks``, ``batch``): a TypeError or
    ValueError naming it, not a failure deep inside (or a silent rounding of 2.5)."""
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r:.40}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return int(value)


def checked_seed(value, name: str = "seed") -> int:
    """A seed argument of a public call: an integer from 0 to ``limits.MAX_SEED`` (numpy
    integers too), the range ``--seed`` takes. The one check of the World's, the Gym env's,
    the rollouts' and the perturbation draw's seeds, and compile_program's."""
    import numbers

    from neurovm.errors import show

    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer from 0 to 2**63 - 1, got {show(value)}")
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"{name} must be an integer from 0 to 2**63 - 1, got {value}")
    return int(value)


def checked_bool(value, name: str) -> bool:
    """A flag argument of a public call: True or False (numpy's too), not a truthy "no"."""
    import numpy as np

    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r:.40}")
    return bool(value)


def checked_tolerance(value, name: str = "atol") -> float:
    """A tolerance argument: a finite real number >= 0 (fuzz28 A2: NaN reported equal values
    as a divergence, inf called any two real values equal, True was taken as 1)."""
    import numbers

    from neurovm.errors import show

    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {show(value)}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return float(value)
