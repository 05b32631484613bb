"""The overcenter lock of the lockable parallel spring (LPS) as a small, vectorised finite-state machine.

Pure NumPy: a function of the lock state, one observation per unit and the simulation time; no MuJoCo. The
rollout turns the transitions into MuJoCo equality toggles (:mod:`mjleg.sim.rollout`).

States (paper, Figs. 4–5 and section III.A):

``FREE``
    The carriage follows the joint both ways; the parallel spring is slack.
``ARMED``
    Locked-but-free one way (a ratchet): the carriage follows the joint only while the joint moves away from
    the spring (ankle plantarflexion, knee extension). Entered at heel contact (ankle) or at the end of swing
    (knee: foot off the ground, joint extending below ``knee_arm_angle``).
``LOCKED``
    The carriage is held where it is. Entered at the joint's extremum (the first sample whose velocity turns
    towards the spring: maximum plantarflexion after heel strike, maximum knee extension at the end of swing).
``FIXED``
    A permanently anchored spring (FSS) or no parallel spring (SEA); never changes.

``LOCKED`` returns to ``FREE`` when the spring has carried load (``engage_load``) and is unloaded again
(``unload_load``): ankle push-off, knee after the initial load. If the spring never loaded it is released at
toe-off (the falling edge of the toe contact; cause ``"toe-off, never loaded"``) so that swing stays free.

Skipping quiet observations: most observations change nothing. :func:`wake` says, from the machine alone,
which conditions could change it at the next :func:`step` (a contact edge, a unit's angle/velocity cue from
:func:`kinematic_cues`, a load leaving a window); when none holds (:func:`needs_step` is ``False``) the step
would return the same machine and no transition, so a caller may skip it. The rollout does, exactly, and
finds the next sample a cue can matter from a :class:`CueSchedule` of the stride.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from enum import IntEnum

import numpy as np

from mjleg.errors import DesignError
from mjleg.params import check_range

__all__ = [
    "LockState", "LockSettings", "LockMachine", "Transition", "Wake", "CueSchedule", "step",
    "initial_machine", "kinematic_cues", "wake", "needs_step", "ENGAGEMENTS", "spring_slack", "next_true",
]


class LockState(IntEnum):
    FREE = 0
    ARMED = 1
    LOCKED = 2
    FIXED = 3


#: Lock engagement semantics (:attr:`LockSettings.engagement`).
ENGAGEMENTS: tuple[str, ...] = ("mechanism", "eq3")

# Plain ints for the per-step code path (enum attribute access is slow in a hot loop).
_FREE, _ARMED, _LOCKED, _FIXED = (int(s) for s in LockState)


def _flags(value: bool | np.ndarray, n: int) -> np.ndarray:
    if isinstance(value, np.ndarray) and value.dtype == bool and value.shape == (n,):
        return value
    arr = np.asarray(value, dtype=bool)
    return arr if arr.shape == (n,) else np.full(n, bool(arr))


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockSettings:
    """Thresholds of the lock logic.

    Attributes:
        knee_swing_angle: knee flexion that marks the swing phase [rad]; the knee arms only after it.
        knee_arm_angle: the knee lock arms in swing once the knee extends below this angle [rad].
        engage_load: spring load above which the lock counts as loaded [N·m].
        unload_load: spring load below which a loaded lock releases [N·m]; < engage_load.
        engagement: where a locked parallel spring engages (:data:`ENGAGEMENTS`): ``"mechanism"`` (default)
            at the later of the anchor (the carriage where it locked) and the engagement angle θ_r, so the
            spring carries no load at the moment it locks (the overcenter mechanism of the paper's Figs. 4–5);
            ``"eq3"`` at θ_r wherever it lies, the paper's eq. 3 read literally (τ_ps = K_p(θ_r − θ_j) while
            locked): a θ_r beyond the anchor on the free side preloads the spring by K_p·|anchor − θ_r| when
            it locks, which the carriage of Fig. 4 cannot do.
    """

    knee_swing_angle: float = 0.70
    knee_arm_angle: float = 0.35
    engage_load: float = 2.0
    unload_load: float = 0.5
    engagement: str = "mechanism"

    def __post_init__(self) -> None:
        check_range("knee_swing_angle", self.knee_swing_angle, low=0.0, high=2.0, error=DesignError)
        check_range("knee_arm_angle", self.knee_arm_angle, low=0.0, high=self.knee_swing_angle,
                    error=DesignError)
        check_range("engage_load", self.engage_load, low=0.0, low_inclusive=False, high=1e3,
                    error=DesignError)
        check_range("unload_load", self.unload_load, low=0.0, high=self.engage_load, high_inclusive=False,
                    error=DesignError)
        if self.engagement not in ENGAGEMENTS:
            raise DesignError(f"lock engagement {self.engagement!r}: must be one of {list(ENGAGEMENTS)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockMachine:
    """State of ``n`` locks (one per actuation unit). Arrays have shape ``(n,)``.

    Attributes:
        mode: :class:`LockState` codes.
        is_knee: unit drives a knee (else an ankle).
        loaded: the spring has carried ``engage_load`` since it locked.
        heel_before, toe_before: contacts at the previous observation (for the edges).
        swing_seen: the knee has flexed past ``knee_swing_angle`` since it last armed.
    """

    mode: np.ndarray
    is_knee: np.ndarray
    loaded: np.ndarray
    heel_before: np.ndarray
    toe_before: np.ndarray
    swing_seen: np.ndarray


@dataclasses.dataclass(frozen=True, kw_only=True)
class Transition:
    """Units that changed state at one observation; arrays have shape ``(m,)``."""

    time: float
    units: np.ndarray
    source: np.ndarray
    target: np.ndarray
    cause: tuple[str, ...]


def initial_machine(*, is_knee: np.ndarray, lockable: np.ndarray) -> LockMachine:
    """All lockable units ``FREE``, the others ``FIXED``; no contact seen yet (so t = 0 can be a heel strike).

    Start a rollout before the first stride of interest, no later than a sample where the knee is flexed past
    ``knee_swing_angle`` in swing (the rollout starts at the swing's peak knee flexion), so the knee sees a
    swing.
    """
    is_knee = np.asarray(is_knee, dtype=bool)
    lockable = np.asarray(lockable, dtype=bool)
    if is_knee.shape != lockable.shape or is_knee.ndim != 1:
        raise ValueError(
            f"is_knee and lockable must be 1-D of equal shape, got {is_knee.shape}, {lockable.shape}"
        )
    mode = np.where(lockable, _FREE, _FIXED).astype(np.int8)
    n = is_knee.size
    zeros = np.zeros(n, bool)
    return LockMachine(mode=mode, is_knee=is_knee, loaded=zeros, heel_before=zeros, toe_before=zeros,
                       swing_seen=zeros)


def step(
    machine: LockMachine,
    *,
    time: float,
    heel_contact: bool | np.ndarray,
    toe_contact: bool | np.ndarray,
    angle: np.ndarray,
    velocity: np.ndarray,
    load: np.ndarray,
    settings: LockSettings,
) -> tuple[LockMachine, Transition | None]:
    """Advance every lock by one observation.

    Args:
        machine: current state.
        time: simulation time of the observation [s].
        heel_contact: heel touching the floor (MuJoCo contact), scalar or ``(n,)``.
        toe_contact: toe touching the floor (MuJoCo contact), scalar or ``(n,)``.
        angle: joint angle [rad], ``(n,)``.
        velocity: joint velocity [rad/s], ``(n,)``; positive loads the spring.
        load: magnitude of the parallel-spring force [N·m], ``(n,)``.
        settings: thresholds.

    Returns:
        The new state and the transitions that happened (``None`` if none).
    """
    n = machine.mode.size
    heel = _flags(heel_contact, n)
    toe = _flags(toe_contact, n)
    for name, arr in (("angle", angle), ("velocity", velocity), ("load", load)):
        if np.shape(arr) != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {np.shape(arr)}")
    mode = machine.mode
    knee = machine.is_knee
    free = mode == _FREE
    armed = mode == _ARMED
    locked = mode == _LOCKED

    heel_strike = heel & ~machine.heel_before
    toe_off = machine.toe_before & ~toe
    swing_seen = machine.swing_seen | (knee & (angle > settings.knee_swing_angle))
    arm_ankle = free & ~knee & heel_strike
    arm_knee = free & knee & swing_seen & (velocity < 0.0) & (angle < settings.knee_arm_angle)
    engage = armed & (velocity >= 0.0)
    loaded = machine.loaded | (locked & (load > settings.engage_load))
    release_unloaded = locked & loaded & (load < settings.unload_load)
    release_swing = locked & ~loaded & toe_off

    arm = arm_ankle | arm_knee
    release = release_unloaded | release_swing
    swing_seen = swing_seen & ~arm_knee
    if not (arm | engage | release).any():
        return LockMachine(mode=mode, is_knee=knee, loaded=loaded, heel_before=heel, toe_before=toe,
                           swing_seen=swing_seen), None
    new_mode = mode.copy()
    new_mode[arm] = _ARMED
    new_mode[engage] = _LOCKED
    new_mode[release] = _FREE
    loaded = loaded & (new_mode == _LOCKED)
    new_machine = LockMachine(mode=new_mode, is_knee=knee, loaded=loaded, heel_before=heel,
                              toe_before=toe, swing_seen=swing_seen)
    changed = np.flatnonzero(new_mode != mode)
    causes = []
    for u in changed:
        if arm_ankle[u]:
            causes.append("heel contact")
        elif arm_knee[u]:
            causes.append("end of swing")
        elif engage[u]:
            causes.append("maximum knee extension" if knee[u] else "maximum plantarflexion")
        elif release_unloaded[u]:
            causes.append("spring unloaded")
        else:
            causes.append("toe-off, never loaded")
    return new_machine, Transition(
        time=time, units=changed, source=mode[changed].copy(), target=new_mode[changed].copy(),
        cause=tuple(causes),
    )


def spring_slack(engagement_angle: np.ndarray, anchor: np.ndarray, settings: LockSettings) -> np.ndarray:
    """Slack of a parallel spring locked with its carriage at ``anchor`` [rad]: the joint travel from the
    anchor to where the spring engages (:attr:`LockSettings.engagement`); negative: preloaded (``eq3``)."""
    slack = engagement_angle - anchor
    return slack if settings.engagement == "eq3" else np.maximum(slack, 0.0)


# Bits of kinematic_cues(): the angle/velocity part of each transition condition of step().
CUE_SWING = 1  # knee flexed past knee_swing_angle (records a swing)
CUE_ARM_ZONE = 2  # knee extending below knee_arm_angle (arms a free knee that has seen a swing)
CUE_ENGAGE = 4  # velocity ≥ 0, towards the spring (locks an armed unit)


def kinematic_cues(
    *, is_knee: np.ndarray, angle: np.ndarray, velocity: np.ndarray, settings: LockSettings
) -> np.ndarray:
    """Bit mask (``CUE_*``) of the angle/velocity conditions of :func:`step` for each observation and unit.

    Args:
        is_knee: ``(n,)`` unit drives a knee.
        angle: joint angles [rad], ``(..., n)`` (e.g. a whole stride at once).
        velocity: joint velocities [rad/s], same shape as ``angle``.
        settings: thresholds.

    Returns:
        ``uint8`` array of the shape of ``angle``.
    """
    angle, velocity = np.asarray(angle, float), np.asarray(velocity, float)
    if angle.shape != velocity.shape or angle.shape[-1:] != np.shape(is_knee):
        raise ValueError(
            f"angle {angle.shape} and velocity {velocity.shape} must be (..., {np.size(is_knee)})"
        )
    knee = np.asarray(is_knee, bool)
    cues = np.where(knee & (angle > settings.knee_swing_angle), CUE_SWING, 0)
    cues |= np.where(knee & (velocity < 0.0) & (angle < settings.knee_arm_angle), CUE_ARM_ZONE, 0)
    cues |= np.where(velocity >= 0.0, CUE_ENGAGE, 0)
    return cues.astype(np.uint8)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Wake:
    """What can change a machine at its next :func:`step` (from :func:`wake`).

    Attributes:
        cues: per unit, the ``CUE_*`` bits that would change it, ``(n,)``.
        rising: the locked units not yet loaded: a step is needed when one's load rises above
            ``engage_load``.
        falling: the locked, loaded units: a step is needed when one's load falls below ``unload_load``.
        engage_load, unload_load: the thresholds [N·m] (:class:`LockSettings`).
    """

    cues: np.ndarray
    rising: tuple[int, ...]
    falling: tuple[int, ...]
    engage_load: float
    unload_load: float

    @property
    def watch_load(self) -> bool:
        """Some unit is ``LOCKED`` (else the load never matters)."""
        return bool(self.rising or self.falling)

    def hits(self, cues: np.ndarray) -> np.ndarray:
        """Whether observations with :func:`kinematic_cues` ``cues`` (``(..., n)``) can change the machine."""
        return (np.asarray(cues) & self.cues).any(axis=-1)

    def load_crossed(self, force: Sequence[float], at: Sequence[int] | None = None) -> bool:
        """Whether some locked unit's load ``|force|`` [N·m] left its window: above ``engage_load`` for a unit
        not yet loaded, below ``unload_load`` for a loaded one (strictly: the thresholds themselves are in
        the window, as in :func:`step`).

        ``force`` holds the units' parallel-spring forces (signed), unit ``u``'s at ``at[u]`` (default
        ``u``): the rollout passes MuJoCo's whole ``qfrc_spring`` as a list, so a step's test touches only the
        locked units, in plain floats.
        """
        where = range(len(force)) if at is None else at
        high, low = self.engage_load, self.unload_load
        return (any(abs(force[where[u]]) > high for u in self.rising)
                or any(abs(force[where[u]]) < low for u in self.falling))


def next_true(flags: np.ndarray) -> np.ndarray:
    """``out[k, ...]``: the first sample ``≥ k`` where ``flags`` ``(n, ...)`` holds (``n``: none), for
    ``k = 0 … n`` (``(n + 1, ...)``, int32)."""
    n = flags.shape[0]
    sample = np.arange(n, dtype=np.int32).reshape((n,) + (1,) * (flags.ndim - 1))
    out = np.full((n + 1, *flags.shape[1:]), n, np.int32)
    out[:n] = np.minimum.accumulate(np.where(flags, sample, np.int32(n))[::-1], axis=0)[::-1]
    return out


class CueSchedule:
    """Where the kinematic cues of a stride fire: for every unit and every set of ``CUE_*`` bits a machine
    can watch, the next sample at or after ``k`` that has one of them, so a caller finds the next sample whose
    cues can change a machine with one look-up per machine state (:meth:`next_hit`) instead of testing every
    sample.

    Args:
        cues: :func:`kinematic_cues` of the stride, ``(samples, units)``.
    """

    def __init__(self, cues: np.ndarray) -> None:
        cues = np.asarray(cues)
        if cues.ndim != 2:
            raise ValueError(f"cues must be (samples, units), got shape {cues.shape}")
        self.samples = n = cues.shape[0]
        units = cues.shape[1]
        # later[watched, k, u]: first sample >= k where unit u has one of the bits of ``watched`` (n: none).
        self._later = np.full((8, n + 1, units), n, np.int32)
        for bit in (CUE_SWING, CUE_ARM_ZONE, CUE_ENGAGE):
            self._later[bit] = next_true(cues & bit != 0)
        for watched in (3, 5, 6, 7):  # several bits: the earliest of theirs
            low = watched & -watched
            np.minimum(self._later[low], self._later[watched - low], out=self._later[watched])
        self._units = np.arange(units)

    def next_hit(self, w: Wake, k: int) -> int:
        """The first sample ``≥ k`` whose cues can change the machine ``w`` was computed from (``samples``
        when none is left in the stride): the first sample where ``w.hits(cues)`` holds."""
        return int(self._later[w.cues, k, self._units].min())


def wake(machine: LockMachine, settings: LockSettings) -> Wake:
    """When the next :func:`step` of ``machine`` is not a no-op (besides a contact edge)."""
    mode, knee, swing = machine.mode, machine.is_knee, machine.swing_seen
    locked = mode == _LOCKED
    rising, falling = locked & ~machine.loaded, locked & machine.loaded
    cues = (knee & ~swing).view(np.uint8) * np.uint8(CUE_SWING)
    cues |= (knee & swing & (mode == _FREE)).view(np.uint8) * np.uint8(CUE_ARM_ZONE)
    cues |= (mode == _ARMED).view(np.uint8) * np.uint8(CUE_ENGAGE)
    return Wake(cues=cues, rising=tuple(np.flatnonzero(rising).tolist()),
                falling=tuple(np.flatnonzero(falling).tolist()), engage_load=settings.engage_load,
                unload_load=settings.unload_load)


def needs_step(w: Wake, *, contact_changed: bool, cue_hit: bool, load: np.ndarray) -> bool:
    """Whether the next :func:`step` can change the machine ``w`` was computed from.

    Args:
        w: :func:`wake` of the machine's current state.
        contact_changed: the heel or toe contact differs from the machine's last observation.
        cue_hit: ``w.hits(cues)`` for this observation's :func:`kinematic_cues` (a caller that knows the
            cues in advance evaluates them for a whole stride at once).
        load: parallel-spring load of this observation [N·m], ``(n,)``.

    ``False`` means :func:`step` would return an identical machine and no transition.
    """
    if contact_changed or cue_hit:
        return True
    return w.watch_load and w.load_crossed(np.asarray(load, float).tolist())
