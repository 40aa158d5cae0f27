"""Mid-episode perturbations: what a decentralised team must survive while it runs (issue 23).

:class:`Faults` holds, per episode, when each perturbation strikes (a control period; ``NEVER``:
not in this episode) and how hard: a motor that drops to 0 V, a cable that snaps (its spring is
gone), an impulse on the object, a mass added to it, and a robot whose inputs freeze.
:class:`cable_mj.envs.batch.BatchEnv` applies them at the start of the period named (``reset(faults=)``).

:data:`PERTURBATIONS` names the standard draws, each with a ``why`` (why its sizes are physically
plausible, in SI units, as the tasks of :mod:`cable_mj.envs.tasks` have): which robot, when (uniform
over a window that leaves time to recover) and how much are drawn per episode from a stated
seed, so every method meets the same faults.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams

#: A control period no episode reaches: "this perturbation does not happen".
NEVER = 2**40
#: The window a fault's time is drawn in, s: after the team got going (mean arrival ~4 s at the
#: paper's point, so some faults strike on the way and some once it holds), before the last
#: 10 s, which leaves every team time to recover and hold for the final 1 s.
WINDOW_S = (1.0, 10.0)
#: Seed of the standard draws (recorded with the results).
FAULT_SEED = 23


@dataclasses.dataclass
class Faults:
    """Per-episode perturbations, one row per episode; times are control periods (``NEVER``: none).

    ``motor_off`` (B, N): the motor gets 0 V from that period on; ``snap`` (B, N): the cable
    pulls no more from then; ``push_at`` (B,), ``impulse`` (B, 2) N s: an impulse on the object
    at the start of that period; ``payload_at`` (B,), ``payload_kg`` (B,): mass that lands on
    the object then (horizontal momentum kept); ``freeze_from`` / ``freeze_to`` (B, N): the
    robot's inputs hold their last value for periods in [from, to)."""

    motor_off: np.ndarray
    snap: np.ndarray
    push_at: np.ndarray
    impulse: np.ndarray
    payload_at: np.ndarray
    payload_kg: np.ndarray
    freeze_from: np.ndarray
    freeze_to: np.ndarray

    @classmethod
    def none(cls, batch: int, n_robots: int) -> Faults:
        never = np.full((batch, n_robots), NEVER, dtype=np.int64)
        return cls(
            never.copy(),
            never.copy(),
            np.full(batch, NEVER, dtype=np.int64),
            np.zeros((batch, 2)),
            np.full(batch, NEVER, dtype=np.int64),
            np.zeros(batch),
            never.copy(),
            never.copy(),
        )

    @property
    def batch(self) -> int:
        return len(self.push_at)

    def take(self, rows) -> Faults:
        """The faults of episodes ``rows`` (an index array: a copy; a slice: a view)."""
        return Faults(*(getattr(self, f.name)[rows] for f in dataclasses.fields(self)))

    def put(self, rows: np.ndarray, other: Faults) -> None:
        """Set the faults of episodes ``rows`` to ``other``'s rows (one per entry of ``rows``)."""
        for f in dataclasses.fields(self):
            getattr(self, f.name)[rows] = getattr(other, f.name)

    @staticmethod
    def concat(parts: list[Faults]) -> Faults:
        """The episodes of ``parts``, one after the other."""
        return Faults(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in dataclasses.fields(Faults)))

    def check(self, n_robots: int) -> None:
        """A one-line error for arrays of the wrong shape or impossible values."""
        b = self.batch
        shapes = {
            "motor_off": (b, n_robots),
            "snap": (b, n_robots),
            "push_at": (b,),
            "impulse": (b, 2),
            "payload_at": (b,),
            "payload_kg": (b,),
            "freeze_from": (b, n_robots),
            "freeze_to": (b, n_robots),
        }
        for name, shape in shapes.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.shape != shape:
                raise CableMJError(
                    f"faults.{name} must be an array of shape {shape}, got "
                    f"{getattr(value, 'shape', type(value).__name__)}"
                )
        for name in ("motor_off", "snap", "push_at", "payload_at", "freeze_from", "freeze_to"):
            value = getattr(self, name)
            if value.dtype.kind not in "iu" or (value < 0).any():
                raise CableMJError(f"faults.{name} must be whole control periods >= 0")
        if not (
            np.isfinite(self.impulse).all() and np.isfinite(self.payload_kg).all() and (self.payload_kg >= 0).all()
        ):
            raise CableMJError("faults: impulses must be finite and payloads finite masses >= 0 kg")

    @property
    def onset(self) -> np.ndarray:
        """(B,) the first period any perturbation strikes (``NEVER``: none)."""
        return np.minimum.reduce(
            [
                self.motor_off.min(axis=1),
                self.snap.min(axis=1),
                self.push_at,
                self.payload_at,
                self.freeze_from.min(axis=1),
            ]
        )

    @property
    def mujoco_unsupported(self) -> list[str]:
        """The perturbations only the twin models (MuJoCo's model has no per-episode cut or mass change)."""
        return [
            name
            for name, hit in (
                ("cable snap", (self.snap < NEVER).any()),
                ("payload change", (self.payload_at < NEVER).any()),
            )
            if hit
        ]

    def records(self, period: float) -> list[dict]:
        """One JSON-ready dict per episode: what strikes, when (s) and how hard (SI units)."""
        out = []
        for b in range(self.batch):
            row: dict[str, object] = {}
            for name, key in (("motor_off", "motor_off"), ("snap", "cable_snap"), ("freeze_from", "dropout")):
                robots = np.flatnonzero(getattr(self, name)[b] < NEVER)
                if len(robots):
                    struck = [{"robot": int(i), "at_s": float(getattr(self, name)[b, i] * period)} for i in robots]
                    row[key] = struck
                    if name == "freeze_from":
                        for r, i in zip(struck, robots):
                            r["periods"] = int(self.freeze_to[b, i] - self.freeze_from[b, i])
            if self.push_at[b] < NEVER:
                row["push"] = {"at_s": float(self.push_at[b] * period), "impulse_ns": self.impulse[b].tolist()}
            if self.payload_at[b] < NEVER:
                row["payload"] = {"at_s": float(self.payload_at[b] * period), "kg": float(self.payload_kg[b])}
            out.append(row)
        return out


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """A standard draw: ``draw(params, count, rng) -> Faults`` and why its sizes are plausible."""

    name: str
    summary: str
    why: str
    draw: Callable[[CableParams, int, np.random.Generator], Faults]


def _when(params: CableParams, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count,) fault periods, uniform over :data:`WINDOW_S`."""
    lo, hi = (round(s / params.control_period) for s in WINDOW_S)
    return rng.integers(lo, hi + 1, size=count)


def _one_robot(field: str):
    """A draw that sets ``field`` of one robot per episode (drawn) to the fault period."""

    def draw(params: CableParams, count: int, rng: np.random.Generator) -> Faults:
        faults = Faults.none(count, params.n_robots)
        robot, when = rng.integers(0, params.n_robots, size=count), _when(params, count, rng)
        getattr(faults, field)[np.arange(count), robot] = when
        return faults

    return draw


#: A push's impulse, N s (uniform), in a uniform direction.
PUSH_NS = (0.002, 0.01)
#: Mass dropped onto the object, kg (uniform).
PAYLOAD_KG = (0.005, 0.02)
#: How long a robot's inputs freeze, control periods (uniform, inclusive).
DROPOUT_PERIODS = (10, 50)


def _push(params: CableParams, count: int, rng: np.random.Generator) -> Faults:
    faults = Faults.none(count, params.n_robots)
    faults.push_at[:] = _when(params, count, rng)
    size, bearing = rng.uniform(*PUSH_NS, size=count), rng.uniform(0.0, 2 * np.pi, size=count)
    faults.impulse[:] = size[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=1)
    return faults


def _payload(params: CableParams, count: int, rng: np.random.Generator) -> Faults:
    faults = Faults.none(count, params.n_robots)
    faults.payload_at[:] = _when(params, count, rng)
    faults.payload_kg[:] = rng.uniform(*PAYLOAD_KG, size=count)
    return faults


def _dropout(params: CableParams, count: int, rng: np.random.Generator) -> Faults:
    faults = _one_robot("freeze_from")(params, count, rng)
    length = rng.integers(DROPOUT_PERIODS[0], DROPOUT_PERIODS[1] + 1, size=count)
    hit = faults.freeze_from < NEVER
    faults.freeze_to[hit] = faults.freeze_from[hit] + length
    return faults


PERTURBATIONS = {
    p.name: p
    for p in (
        Perturbation(
            "motor-fails",
            "one robot's motor drops to 0 V at a drawn time",
            "A motor driver's fuse blows or a connector works loose: the spool is no longer driven and "
            "the cable pays out against the motor's back-EMF (the 0 V the paper's --disable-robot holds "
            f"all episode, here from a time drawn in {WINDOW_S[0]:g}-{WINDOW_S[1]:g} s; which robot is drawn).",
            _one_robot("motor_off"),
        ),
        Perturbation(
            "cable-snaps",
            "one robot's cable snaps at a drawn time",
            "A worn cable or a knot gives way: from a time drawn in "
            f"{WINDOW_S[0]:g}-{WINDOW_S[1]:g} s that cable pulls no more (its spring force is gone) and the "
            "others carry the object; which robot is drawn. At N = 3 two cables cannot hold a point in "
            "the plane against the table: the oracle's row shows it.",
            _one_robot("snap"),
        ),
        Perturbation(
            "push",
            "an impulse on the object at a drawn time, of drawn size and direction",
            f"A bump of the table or a hand that brushes the object: {PUSH_NS[0]:g}-{PUSH_NS[1]:g} N s "
            "(a 1 N tap for 2-10 ms; on the 10 g object 0.2-1 m/s, about the motors' 0.1 m/s reel speed "
            "times 2-10) in a uniform direction, at a time drawn in "
            f"{WINDOW_S[0]:g}-{WINDOW_S[1]:g} s.",
            _push,
        ),
        Perturbation(
            "payload",
            "mass added to the object at a drawn time",
            f"Something dropped onto it: {1000 * PAYLOAD_KG[0]:g}-{1000 * PAYLOAD_KG[1]:g} g (a coin to a AA "
            "battery) lands on the 10 g object, 1.5-3 x its mass, at a time drawn in "
            f"{WINDOW_S[0]:g}-{WINDOW_S[1]:g} s; it lands vertically, so the horizontal momentum is kept.",
            _payload,
        ),
        Perturbation(
            "dropout",
            "one robot's inputs freeze for a drawn number of control periods",
            f"The overhead camera loses the object for that robot (an occlusion, dropped frames): its four "
            f"inputs hold their last value for {DROPOUT_PERIODS[0]}-{DROPOUT_PERIODS[1]} control periods "
            "(0.2-1 s at 50 Hz) from a time drawn in "
            f"{WINDOW_S[0]:g}-{WINDOW_S[1]:g} s; which robot is drawn.",
            _dropout,
        ),
    )
}


def failing_from(dead: np.ndarray, at_s: float, params: CableParams, faults: Faults | None = None) -> Faults:
    """``faults`` (default: none) with the motors of the (B, N) mask ``dead`` at 0 V from ``at_s``
    on (0: all episode, today's ``--disable-robot``)."""
    if not 0.0 <= at_s < params.episode_s:
        raise CableMJError(f"a robot fails at a time in [0, {params.episode_s:g}) s, got {at_s}")
    faults = Faults.none(*dead.shape) if faults is None else faults.take(np.arange(faults.batch))  # a copy
    faults.motor_off[dead] = np.minimum(faults.motor_off[dead], round(at_s / params.control_period))
    return faults


def get_perturbation(name: str) -> Perturbation:
    if name not in PERTURBATIONS:
        raise CableMJError(f"unknown perturbation {name!r}; expected one of {tuple(PERTURBATIONS)}")
    return PERTURBATIONS[name]


def draw_faults(name: str, params: CableParams, count: int, seed: int = FAULT_SEED) -> Faults:
    """The standard draw ``name`` for ``count`` episodes from ``seed`` (the same for every method)."""
    perturbation = get_perturbation(name)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise CableMJError(f"fault seed must be a whole number >= 0, got {seed!r}")
    return perturbation.draw(params, count, np.random.default_rng([seed, params.n_robots]))
