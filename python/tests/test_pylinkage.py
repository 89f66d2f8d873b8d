"""The pylinkage bridge: linksmith.to_pylinkage and linksmith.from_pylinkage.

pylinkage's own solver steps the linkage that to_pylinkage builds and its joint paths are
compared with linksmith.simulate at the same crank angles, to 1e-6 of the mechanism's size
(the largest coordinate over the motion, as scripts/check_pylinkage.py measures it).
Skipped when pylinkage is not installed, except under CI (CI set), where that fails.
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

try:
    import pylinkage
    from pylinkage import mechanism as plm
except ImportError:
    if os.environ.get("CI"):
        raise
    pytest.skip("pylinkage is not installed", allow_module_level=True)

import linksmith
from linksmith import _pylinkage

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TOLERANCE = 1e-6  # relative to the mechanism's size
NAMES = ["fourbar", "jansen"]


def example(name: str) -> linksmith.Mechanism:
    """An example mechanism of the repository."""
    return linksmith.Mechanism.load(EXAMPLES / f"{name}.json")


def size(paths: np.ndarray) -> float:
    """The largest coordinate over the motion (at least 1)."""
    return max(float(np.nanmax(np.abs(paths))), 1.0)


def pylinkage_paths(linkage, steps: int, fast: bool) -> np.ndarray:
    """pylinkage's joint paths over ``steps`` steps, ``[n, T, 2]`` like linksmith.simulate."""
    if fast:
        frames = linkage.step_fast(steps)
    else:
        frames = np.array(list(linkage.step(steps)), dtype=float)
    return np.asarray(frames, dtype=float).transpose(1, 0, 2)


def link_lengths(mechanism: linksmith.Mechanism) -> np.ndarray:
    """Length of every link, in edge order."""
    p = mechanism.positions
    return np.array([np.hypot(*(p[i] - p[j])) for i, j in mechanism.edges])


def crank_angle(mechanism: linksmith.Mechanism) -> float:
    """The crank angle of the stored configuration."""
    pivot, tip = mechanism.crank
    dx, dy = mechanism.positions[tip] - mechanism.positions[pivot]
    return math.atan2(dy, dx)


def assert_paths_equal(got: np.ndarray, expected: np.ndarray) -> None:
    assert got.shape == expected.shape
    assert np.isfinite(got).all() and np.isfinite(expected).all()
    worst = float(np.abs(got - expected).max())
    assert worst <= TOLERANCE * size(expected), worst


ANGLES = {
    "default": None,
    "offset-turn": np.linspace(0.3, 0.3 + 2 * np.pi, 90),
    "backwards": np.linspace(2.0, 2.0 - 2 * np.pi, 75),
    "partial": np.linspace(-1.0, 0.5, 40),
    "two-turns": np.linspace(0.0, 4 * np.pi, 241),
}


@pytest.mark.parametrize("fast", [False, True], ids=["step", "step_fast"])
@pytest.mark.parametrize("which", list(ANGLES))
@pytest.mark.parametrize("name", NAMES)
def test_pylinkage_paths_equal_simulate_at_the_same_angles(name, which, fast):
    mechanism = example(name)
    angles = ANGLES[which]
    linkage = linksmith.to_pylinkage(mechanism, angles)
    if angles is None:
        angles = np.linspace(*mechanism.crank_angle_range, _pylinkage.DEFAULT_STEPS)
    assert isinstance(linkage, plm.Mechanism)
    assert [j.id for j in linkage.joints] == [f"j{k}" for k in range(mechanism.joints)]
    expected = linksmith.simulate(mechanism, angles)[0]
    assert_paths_equal(pylinkage_paths(linkage, len(angles), fast), expected)


@pytest.mark.parametrize("name", NAMES)
def test_round_trip_through_pylinkage(name):
    mechanism = example(name)
    back = linksmith.from_pylinkage(linksmith.to_pylinkage(mechanism))
    assert isinstance(back, linksmith.Mechanism)
    assert back.ground == mechanism.ground
    assert back.edges == mechanism.edges
    assert back.crank == mechanism.crank
    assert back.target == mechanism.target
    assert back.name == mechanism.name
    # Another pose (the start of the range, one step back) of the same mechanism.
    np.testing.assert_allclose(link_lengths(back), link_lengths(mechanism), rtol=1e-9)
    angles = np.linspace(0.0, 2 * np.pi, 200)
    assert_paths_equal(
        linksmith.simulate(back, angles)[0], linksmith.simulate(mechanism, angles)[0]
    )


@pytest.mark.parametrize("name", NAMES)
def test_round_trip_at_the_stored_angle_gives_the_stored_positions(name):
    # Stepped once, the linkage is at angles[0] (absolute crank angles on both sides).
    mechanism = example(name)
    start = crank_angle(mechanism)
    linkage = linksmith.to_pylinkage(mechanism, start + np.linspace(0.0, 1.0, 11))
    next(iter(linkage.step(1)))
    back = _pylinkage.from_pylinkage(linkage, target=mechanism.target, units=mechanism.units)
    scale = size(mechanism.positions)
    np.testing.assert_allclose(back.positions, mechanism.positions, atol=1e-9 * scale, rtol=0)
    assert back.units == mechanism.units
    assert back.edges == mechanism.edges


def test_from_pylinkage_of_pylinkages_own_fourbar():
    linkage = plm.fourbar(crank=1.0, coupler=3.0, rocker=3.0, ground=4.0, initial_angle=0.4)
    driver = linkage._driver_links[0]
    mechanism = linksmith.from_pylinkage(linkage)
    assert sum(mechanism.ground) == 2 and mechanism.joints == 4
    pivot, tip = mechanism.crank
    assert linkage.joints[pivot] is driver.motor_joint
    assert linkage.joints[tip] is driver.output_joint
    assert mechanism.target not in (pivot, tip) and not mechanism.ground[mechanism.target]
    steps = 150
    angles = 0.4 + driver.angular_velocity * np.arange(1, steps + 1)
    assert_paths_equal(
        pylinkage_paths(linkage, steps, fast=False), linksmith.simulate(mechanism, angles)[0]
    )


def test_from_pylinkage_of_a_components_linkage():
    g1 = pylinkage.Ground(0.0, 0.0, name="G1")
    g2 = pylinkage.Ground(4.0, 0.0, name="G2")
    crank = pylinkage.Crank(anchor=g1, radius=1.0, angular_velocity=0.1, name="crank")
    dyad = pylinkage.RRRDyad(crank.output, g2, distance1=3.0, distance2=3.0, name="dyad")
    mechanism = linksmith.from_pylinkage(pylinkage.Linkage([g1, g2, crank, dyad], name="dyads"))
    assert mechanism.ground == [True, True, False, False]
    assert mechanism.crank == (0, 2) and mechanism.target == 3
    np.testing.assert_allclose(link_lengths(mechanism), [1.0, 3.0, 3.0])


def joints_and_links():
    """Joints of a four-bar whose crank turns through |t| <= 1.586 (a triple rocker), and a
    coupler point E, as pylinkage joints."""
    o1 = plm.GroundJoint("O1", position=(0.0, 0.0))
    o2 = plm.GroundJoint("O2", position=(4.0, 0.0))
    a = plm.RevoluteJoint("A", position=(2.0, 0.0))
    h = math.sqrt(4.0 - 0.4375**2)
    b = plm.RevoluteJoint("B", position=(2.4375, h))
    e = plm.RevoluteJoint("E", position=(3.0, 2.5))
    return o1, o2, a, b, e


def test_ternary_links_ground_links_and_the_target():
    o1, o2, a, b, e = joints_and_links()
    linkage = plm.Mechanism(
        "ternary",
        joints=[o1, o2, a, b, e],
        links=[
            plm.GroundLink("ground", joints=[o1, o2]),
            plm.DriverLink("crank", joints=[o1, a], motor_joint=o1),
            plm.Link("coupler", joints=[a, b, e]),
            plm.Link("rocker", joints=[o2, b]),
        ],
    )
    mechanism = linksmith.from_pylinkage(linkage)
    assert mechanism.edges == [(0, 2), (2, 3), (2, 4), (3, 4), (1, 3)]
    assert mechanism.crank == (0, 2) and mechanism.target == 4
    assert mechanism.crank_angle_range == (0.0, 2 * math.pi)
    assert _pylinkage.from_pylinkage(linkage, target="B").target == 3
    assert _pylinkage.from_pylinkage(linkage, target=b).target == 3
    with pytest.raises(ValueError, match="'Z' is not a joint"):
        _pylinkage.from_pylinkage(linkage, target="Z")


def test_a_link_of_four_joints_is_triangulated_without_redundant_bars():
    o1, o2, a, b, e = joints_and_links()
    f = plm.RevoluteJoint("F", position=(1.0, 2.0))
    linkage = plm.Mechanism(
        "quaternary",
        joints=[o1, o2, a, b, e, f],
        links=[
            plm.GroundLink("ground", joints=[o1, o2]),
            plm.DriverLink("crank", joints=[o1, a], motor_joint=o1, angular_velocity=0.05),
            # Listed from the joints placed last: the body is held by A and B.
            plm.Link("coupler", joints=[e, f, a, b]),
            plm.Link("rocker", joints=[o2, b]),
        ],
    )
    mechanism = linksmith.from_pylinkage(linkage)
    assert sorted(map(sorted, mechanism.edges)) == [
        [0, 2],
        [1, 3],
        [2, 3],
        [2, 4],
        [2, 5],
        [3, 4],
        [3, 5],
    ]
    steps = 30  # the crank turns up to 1.586 rad (a triple rocker)
    angles = 0.05 * np.arange(1, steps + 1)
    expected = linksmith.simulate(mechanism, angles)[0]
    assert_paths_equal(pylinkage_paths(linkage, steps, fast=False), expected)


def test_an_arc_driver_gives_the_crank_angle_range():
    o1, o2, a, b, _ = joints_and_links()
    linkage = plm.Mechanism(
        "arc",
        joints=[o1, o2, a, b],
        links=[
            plm.GroundLink("ground", joints=[o1, o2]),
            plm.ArcDriverLink("crank", joints=[o1, a], motor_joint=o1, arc_start=-1.0, arc_end=1.2),
            plm.Link("coupler", joints=[a, b]),
            plm.Link("rocker", joints=[o2, b]),
        ],
    )
    assert linksmith.from_pylinkage(linkage).crank_angle_range == (-1.0, 1.2)


def test_other_joint_types_are_refused_by_name():
    with pytest.raises(ValueError, match=r"PrismaticJoint\): linksmith takes ground and revolute"):
        linksmith.from_pylinkage(plm.slider_crank(crank=1.0, rod=3.0))
    o1, o2, a, b, _ = joints_and_links()
    tracker = plm.TrackerJoint("T", position=(1.0, 1.0), ref_joint1_id="A", ref_joint2_id="B")
    linkage = plm.Mechanism(
        "tracker",
        joints=[o1, o2, a, b, tracker],
        links=[
            plm.GroundLink("ground", joints=[o1, o2]),
            plm.DriverLink("crank", joints=[o1, a], motor_joint=o1),
            plm.Link("coupler", joints=[a, b]),
            plm.Link("rocker", joints=[o2, b]),
        ],
    )
    with pytest.raises(ValueError, match=r"joint 'T' \(TrackerJoint\)"):
        linksmith.from_pylinkage(linkage)


def test_drivers_and_poses_that_cannot_be_converted():
    o1, o2, a, b, _ = joints_and_links()
    ground = plm.GroundLink("ground", joints=[o1, o2])
    coupler, rocker = plm.Link("coupler", joints=[a, b]), plm.Link("rocker", joints=[o2, b])
    with pytest.raises(ValueError, match="no driver"):
        linksmith.from_pylinkage(
            plm.Mechanism(
                "none",
                joints=[o1, o2, a, b],
                links=[ground, plm.Link("c", [o1, a]), coupler, rocker],
            )
        )
    two = plm.Mechanism(
        "two",
        joints=[o1, o2, a, b],
        links=[
            ground,
            plm.DriverLink("crank", joints=[o1, a], motor_joint=o1),
            plm.DriverLink("other", joints=[o2, b], motor_joint=o2),
            coupler,
        ],
    )
    with pytest.raises(ValueError, match="'other' is a second driver"):
        linksmith.from_pylinkage(two)
    unassembled = linksmith.to_pylinkage(example("fourbar"))
    unassembled.joints[3].set_coord(float("nan"), float("nan"))
    with pytest.raises(ValueError, match=r"joint 'j3' .* is at \(nan, nan\)"):
        linksmith.from_pylinkage(unassembled)
    with pytest.raises(TypeError, match="pylinkage.mechanism.Mechanism"):
        linksmith.from_pylinkage(example("fourbar"))


def test_an_invalid_mechanism_is_linksmiths_error_with_the_joint_ids():
    o1, o2, a, b, e = joints_and_links()
    # E hangs on one link only: not a one-degree-of-freedom mechanism.
    linkage = plm.Mechanism(
        "loose",
        joints=[o1, o2, a, b, e],
        links=[
            plm.GroundLink("ground", joints=[o1, o2]),
            plm.DriverLink("crank", joints=[o1, a], motor_joint=o1),
            plm.Link("coupler", joints=[a, b]),
            plm.Link("rocker", joints=[o2, b]),
            plm.Link("loose", joints=[b, e]),
        ],
    )
    with pytest.raises(ValueError, match=r"joints by index: 0='O1', 1='O2', 2='A', 3='B', 4='E'"):
        linksmith.from_pylinkage(linkage)


def test_angles_must_be_evenly_spaced():
    mechanism = example("fourbar")
    for angles in ([0.0, 0.1, 0.3], [1.0], [1.0, 1.0, 1.0], [0.0, float("nan")], [[0.0, 1.0]]):
        with pytest.raises(ValueError, match="angles must"):
            linksmith.to_pylinkage(mechanism, angles)
    with pytest.raises(TypeError, match="linksmith.Mechanism"):
        linksmith.to_pylinkage(json.loads(mechanism.to_json()))


def triple_rocker() -> linksmith.Mechanism:
    """A four-bar whose crank cannot turn fully (|t| <= 1.5864), used over [-1.58, 1.58]."""
    h = math.sqrt(4.0 - 0.4375**2)
    spec = {
        "positions": [[0, 0], [2, 0], [4, 0], [2.4375, h]],
        "ground": [True, False, True, False],
        "edges": [[0, 1], [1, 3], [2, 3]],
        "crank": [0, 1],
        "target": 3,
        "crank_angle_range": [-1.58, 1.58],
    }
    return linksmith.Mechanism.from_json(json.dumps(spec))


def test_a_range_starting_at_a_dead_centre():
    # One step before the range the crank cannot be assembled: the linkage is built at
    # the first angle with the driver set one step back, and step() still yields the range.
    mechanism = triple_rocker()
    angles = np.linspace(-1.58, 1.58, _pylinkage.DEFAULT_STEPS)
    before = np.r_[2 * angles[0] - angles[1], angles[:1]]
    assert np.isnan(linksmith.simulate(mechanism, before)[0][:, 0]).any()
    linkage = linksmith.to_pylinkage(mechanism)
    expected = linksmith.simulate(mechanism, angles)[0]
    assert_paths_equal(pylinkage_paths(linkage, len(angles), fast=False), expected)
    with pytest.raises(ValueError, match="lock"):
        linksmith.to_pylinkage(mechanism, np.linspace(-1.58, 2.0, 50))
