"""The bridge to `pylinkage <https://pypi.org/project/pylinkage/>`_ (1.x, its
``pylinkage.mechanism`` API).

:func:`to_pylinkage` hands a :class:`linksmith.Mechanism` to pylinkage through the JSON
that ``linksmith build`` writes (``Mechanism.to_pylinkage_json``), read by pylinkage's own
loader; :func:`from_pylinkage` reads a pylinkage mechanism of ground joints, one driver
(crank) and revolute joints back as a :class:`linksmith.Mechanism`.

Both libraries use the same absolute crank angle: the crank's tip is at
``pivot + r (cos t, sin t)``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._linksmith import Mechanism

__all__ = ["from_pylinkage", "to_pylinkage"]

#: Crank angles a pylinkage linkage steps through when :func:`to_pylinkage` gets none.
DEFAULT_STEPS = 120

# Relative tolerance on the spacing of the angles (pylinkage turns its driver by a constant
# angle per step, so only evenly spaced angles can be reproduced).
_SPACING_RTOL = 1e-9


def _pylinkage_mechanism_module():
    try:
        from pylinkage import mechanism as module
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(
            "linksmith.to_pylinkage and linksmith.from_pylinkage need pylinkage 1.x "
            "(pip install pylinkage)"
        ) from error
    if not hasattr(module, "mechanism_from_dict"):  # pragma: no cover - old pylinkage
        raise ImportError(
            "linksmith needs pylinkage >= 1.0 (pylinkage.mechanism.mechanism_from_dict)"
        )
    return module


def _even_angles(mechanism: Mechanism, angles: Sequence[float] | None) -> np.ndarray:
    """The crank angles as a float array, checked: at least two, finite, evenly spaced."""
    if angles is None:
        start, end = mechanism.crank_angle_range
        return np.linspace(start, end, DEFAULT_STEPS)
    values = np.asarray(angles, dtype=float)
    if values.ndim != 1 or values.size < 2:
        raise ValueError(
            f"angles must be a sequence of at least two crank angles, got shape {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError("angles must be finite numbers (radians)")
    steps = np.diff(values)
    step = (values[-1] - values[0]) / (values.size - 1)
    if step == 0.0 or np.max(np.abs(steps - step)) > _SPACING_RTOL * max(abs(step), 1e-300):
        raise ValueError(
            "angles must be evenly spaced and not all equal: a pylinkage driver turns by a "
            "constant angle per step"
        )
    if abs(step) > 2.0 * math.pi:
        raise ValueError("angles must be less than a full turn apart")
    return values


def to_pylinkage(mechanism: Mechanism, angles: Sequence[float] | None = None):
    """``mechanism`` as a :class:`pylinkage.mechanism.Mechanism` that steps through ``angles``.

    ``angles`` are absolute crank angles in radians, evenly spaced (a pylinkage driver turns
    by a constant angle per step, in either direction); the default is the mechanism's
    crank-angle range in :data:`DEFAULT_STEPS` angles, both ends included, as
    ``linksmith build`` and the animations use. pylinkage turns the driver *before* it
    yields, so the linkage is built one step before ``angles[0]``:
    ``linkage.step(len(angles))`` (or ``step_fast``) then yields the joints at exactly
    ``angles``, as :func:`linksmith.simulate` gives them (joint ``k`` is pylinkage joint
    ``"j{k}"``, in the same order). Where the mechanism cannot be assembled one step
    before ``angles[0]`` (a dead centre at the start of its crank-angle range), the linkage
    is built at ``angles[0]`` with its driver's angle set one step back instead: ``step``
    then still yields ``angles``, but ``step_fast``, which reads the crank angle from the
    joints, yields from ``angles[1]`` on.

    The linkage is read by pylinkage's own loader
    (:func:`pylinkage.mechanism.mechanism_from_dict`) from
    :meth:`Mechanism.to_pylinkage_json`, with the crank-angle range set to these angles (a
    copy of the mechanism; the poses are LinkSmith's). Raises ``ValueError`` when the
    angles are not evenly spaced, or when the mechanism cannot be assembled at one of
    them (the message names the angle); ``ImportError`` without pylinkage.
    """
    plm = _pylinkage_mechanism_module()
    if not isinstance(mechanism, Mechanism):
        raise TypeError(f"mechanism must be a linksmith.Mechanism, not {type(mechanism).__name__}")
    values = _even_angles(mechanism, angles)
    step = (values[-1] - values[0]) / (values.size - 1)
    try:
        return _load(plm, mechanism, values[0] - step, step, values.size + 1)
    except ValueError:
        # Not assemblable one step before the first angle (a dead centre at the start of a
        # crank-angle range): built at the first angle, the driver set back one step.
        pass
    linkage = _load(plm, mechanism, values[0], step, values.size)
    for driver in linkage.links:
        if isinstance(driver, plm.DriverLink):
            driver.initial_angle = driver.current_angle = float(values[0] - step)
    return linkage


def _load(plm: Any, mechanism: Mechanism, start: float, step: float, count: int):
    """pylinkage's reading of the mechanism at ``start``, its driver turning by ``step``:
    the crank-angle range ``start + step * [0, count - 1]`` (at most one turn)."""
    intervals = count - 1
    turn = 2.0 * math.pi * (1.0 + 1e-12)
    if intervals * abs(step) > turn:
        # A range covers one turn at most; past it the poses repeat, and pylinkage's driver
        # goes on turning by the same step.
        intervals = max(1, int(turn / abs(step)))
    spec = json.loads(mechanism.to_json())
    spec["crank_angle_range"] = [start, start + intervals * step]
    moved = Mechanism.from_json(json.dumps(spec), "to_pylinkage")
    return plm.mechanism_from_dict(json.loads(moved.to_pylinkage_json(intervals + 1)))


def _joint_of(linkage: Any, which: Any, role: str) -> int:
    """The index in ``linkage.joints`` of ``which`` (an index, a joint id or a joint)."""
    joints = list(linkage.joints)
    if isinstance(which, (int, np.integer)) and not isinstance(which, bool):
        k = int(which)
        if not -len(joints) <= k < len(joints):
            raise ValueError(f"{role} {k} is out of range for {len(joints)} joints")
        return k % len(joints)
    for k, joint in enumerate(joints):
        if joint is which or joint.id == which:
            return k
    raise ValueError(f"{role} {which!r} is not a joint of the linkage")


def _describe(joint: Any) -> str:
    return f"joint {joint.id!r} ({type(joint).__name__})"


def from_pylinkage(
    linkage: Any,
    target: int | str | Any | None = None,
    units: str | None = None,
) -> Mechanism:
    """A :class:`linksmith.Mechanism` from a pylinkage linkage of revolute joints.

    ``linkage`` is a :class:`pylinkage.mechanism.Mechanism` (what :func:`to_pylinkage`
    returns and :func:`pylinkage.mechanism.mechanism_from_json` loads) made of
    ``GroundJoint`` and ``RevoluteJoint`` joints, links (``Link``, a ``GroundLink``) and
    exactly one ``DriverLink`` (the crank: its motor joint is the pivot, the other joint
    the tip) or ``ArcDriverLink`` (its ``arc_start``/``arc_end`` become the mechanism's
    ``crank_angle_range``), or a :class:`pylinkage.Linkage` of ``Ground``, ``Crank``,
    ``RRRDyad`` and ``FixedDyad`` components (converted with
    :func:`pylinkage.dyads.to_mechanism` first).

    Joint ``k`` of the result is ``linkage.joints[k]`` at its current position; every
    link becomes bars between its joints (a ternary link a rigid triangle, a larger one
    triangulated from its two joints placed first), except between two ground joints. The crank angle is absolute as in
    pylinkage, so the result simulated at angle ``t`` has its tip where pylinkage's driver
    at angle ``t`` puts it; the driver's angular velocity and initial angle are not kept.
    ``target`` (an index, a joint id or a joint) defaults to the last joint that is
    neither on the ground nor the crank's tip (the tip when there is no other).

    Raises ``ValueError`` naming the joint or link for anything else (prismatic and
    tracker joints, other components, a second driver, joints without a position), and
    LinkSmith's own ``ValueError`` when the result is not a valid one-degree-of-freedom
    mechanism.
    """
    plm = _pylinkage_mechanism_module()
    linkage = _as_mechanism(linkage, plm)

    joints = list(linkage.joints)
    if not joints:
        raise ValueError("the pylinkage linkage has no joints")
    index = {}
    for k, joint in enumerate(joints):
        if joint.id in index:
            raise ValueError(f"two joints of the linkage have the id {joint.id!r}")
        index[joint.id] = k
    ground = []
    positions = []
    for joint in joints:
        if isinstance(joint, plm.GroundJoint):
            ground.append(True)
        elif type(joint) is plm.RevoluteJoint:
            ground.append(False)
        else:
            raise ValueError(f"{_describe(joint)}: linksmith takes ground and revolute joints only")
        x, y = joint.position
        if x is None or y is None:
            raise ValueError(f"{_describe(joint)} has no position; assemble the linkage first")
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(
                f"{_describe(joint)} is at ({x}, {y}): the linkage is not assembled (it "
                "locked); set its joints to an assembled pose first"
            )
        positions.append([float(x), float(y)])

    bodies: list = []  # the joint indices of every link but the ground link, in order
    crank = None
    arc = None
    for link in linkage.links:
        kind = type(link)
        members = [index.get(j.id) for j in link.joints]
        if any(k is None for k in members):
            raise ValueError(f"link {link.id!r} holds a joint that is not in linkage.joints")
        if kind is plm.GroundLink:
            continue
        if kind in (plm.DriverLink, plm.ArcDriverLink):
            if crank is not None:
                raise ValueError(
                    f"link {link.id!r} is a second driver: linksmith mechanisms have one crank"
                )
            motor = link.motor_joint
            if len(members) != 2 or motor is None or motor.id not in index:
                raise ValueError(
                    f"driver link {link.id!r} must join a ground motor joint and one other joint"
                )
            pivot = index[motor.id]
            tip = members[1] if members[0] == pivot else members[0]
            crank = [pivot, tip]
            if kind is plm.ArcDriverLink:
                arc = [float(link.arc_start), float(link.arc_end)]
        elif kind is not plm.Link:
            raise ValueError(
                f"link {link.id!r} is a {kind.__name__}: linksmith takes ground links, "
                "links and one driver"
            )
        bodies.append(list(dict.fromkeys(members)))
    if crank is None:
        raise ValueError("the pylinkage linkage has no driver link (crank)")

    edges = _edges(bodies, ground, crank[1])

    if target is None:
        # The crank tip only turns on a circle: the last other moving joint.
        free = [k for k, g in enumerate(ground) if not g and k != crank[1]]
        target_index = free[-1] if free else crank[1]
    else:
        target_index = _joint_of(linkage, target, "target")

    spec = {
        "positions": positions,
        "ground": ground,
        "edges": edges,
        "crank": crank,
        "target": target_index,
    }
    if getattr(linkage, "name", None):
        spec["name"] = str(linkage.name)
    if units is not None:
        spec["units"] = units
    if arc is not None:
        spec["crank_angle_range"] = arc
    try:
        return Mechanism.from_json(json.dumps(spec), "pylinkage linkage")
    except ValueError as error:
        names = ", ".join(f"{k}={j.id!r}" for k, j in enumerate(joints))
        raise ValueError(f"{error} (joints by index: {names})") from error


def _edges(bodies: list, ground: list, tip: int) -> list:
    """Binary links for rigid bodies (lists of joint indices), without redundant ones.

    A body of two or three joints is every pair (a bar, a rigid triangle). A larger one is
    held by its two joints that are placed first (going out from the ground and the crank
    tip, a joint being placed once two of the joints it shares a body with are) and a bar
    from each other joint to both: rigid, and not over-constrained. Pairs of ground joints
    are left out (the frame holds them)."""
    n = len(ground)
    neighbours: list = [set() for _ in range(n)]
    for body in bodies:
        for j in body:
            neighbours[j].update(k for k in body if k != j)
    placed = {k: 0 for k in range(n) if ground[k]}
    placed.setdefault(tip, 1)
    rounds = 2
    while True:
        newly = [j for j in range(n) if j not in placed and len(neighbours[j] & placed.keys()) >= 2]
        if not newly:
            break
        for j in newly:
            placed[j] = rounds
        rounds += 1
    edges: list = []
    seen: set = set()

    def add(i: int, j: int) -> None:
        key = (min(i, j), max(i, j))
        if not (ground[i] and ground[j]) and key not in seen:
            seen.add(key)
            edges.append([i, j])

    for body in bodies:
        if len(body) <= 3:
            for a in range(len(body)):
                for b in range(a + 1, len(body)):
                    add(body[a], body[b])
            continue
        first = sorted(body, key=lambda j: (placed.get(j, math.inf), body.index(j)))
        add(first[0], first[1])
        for j in body:
            if j not in first[:2]:
                add(j, first[0])
                add(j, first[1])
    return edges


def _as_mechanism(linkage: Any, plm: Any):
    """``linkage`` as a ``pylinkage.mechanism.Mechanism`` (a components ``Linkage`` is
    converted by pylinkage, after checking that it holds only revolute components)."""
    if isinstance(linkage, plm.Mechanism):
        return linkage
    try:
        from pylinkage.simulation import Linkage
    except ImportError:  # pragma: no cover - depends on the pylinkage version
        Linkage = None
    if Linkage is not None and isinstance(linkage, Linkage):
        from pylinkage.actuators import Crank
        from pylinkage.components import Ground
        from pylinkage.dyads import FixedDyad, RRRDyad, to_mechanism

        for component in linkage.components:
            if type(component) not in (Ground, Crank, RRRDyad, FixedDyad):
                raise ValueError(
                    f"component {getattr(component, 'name', component)!r} is a "
                    f"{type(component).__name__}: linksmith takes Ground, Crank, RRRDyad "
                    "and FixedDyad components only"
                )
        return to_mechanism(linkage)
    raise TypeError(
        "from_pylinkage takes a pylinkage.mechanism.Mechanism or a pylinkage.Linkage, not "
        f"{type(linkage).__name__}"
    )
