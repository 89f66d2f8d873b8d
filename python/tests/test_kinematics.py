"""simulate, simulate_with_grad, the curve metrics, Mechanism and Atlas."""

import json
import weakref

import numpy as np
import pytest

import linksmith
from conftest import ROOT, lsref, shared

FOURBAR = (ROOT / "examples" / "fourbar.json").read_text()


def alphabet_solutions():
    return json.loads(shared("benchmarks", "link-alphabet-solutions.json").read_text())["solutions"]


def test_simulate_equals_the_reference_on_the_26_alphabet_mechanisms():
    reference = lsref()
    solutions = alphabet_solutions()
    mechanisms = [linksmith.Mechanism.from_json(json.dumps(s["mechanism"])) for s in solutions]
    worst = 0.0
    for solution, mechanism in zip(solutions, mechanisms):
        start, end = solution["crank_angle_range"]
        angles = np.linspace(start, end, 2000)
        expected = reference.simulate(solution["mechanism"], angles)  # [T, n, 2]
        got = linksmith.simulate(mechanism, angles)[0]  # [n, T, 2]
        assert got.shape == (mechanism.joints, 2000, 2)
        worst = max(worst, float(np.abs(got - expected.transpose(1, 0, 2)).max()))
    assert worst <= 1e-9, worst
    # The whole alphabet as one batch of mixed sizes gives the same paths, padded with NaN.
    angles = np.linspace(0, 2 * np.pi, 300)
    batch = linksmith.simulate(mechanisms, angles)
    assert batch.shape == (26, max(m.joints for m in mechanisms), 300, 2)
    for b, mechanism in enumerate(mechanisms):
        one = linksmith.simulate(mechanism, angles)[0]
        np.testing.assert_array_equal(batch[b, : mechanism.joints], one)
        assert np.isnan(batch[b, mechanism.joints :]).all()


def test_a_locking_mechanism_is_nan_from_the_lock_on():
    spec = json.loads(FOURBAR)
    # A coupler too short to reach the rocker over the whole turn.
    spec["positions"][1] = [25.0, 0.0]
    mechanism = linksmith.Mechanism.from_json(json.dumps(spec))
    paths = linksmith.simulate(mechanism, np.linspace(0, 2 * np.pi, 400))[0]
    moving = paths[mechanism.target]
    locked = np.isnan(moving[:, 0])
    assert locked.any() and not locked[0]
    first = int(np.argmax(locked))
    assert locked[first:].all()


def test_links_arrays_import_and_simulate_like_the_links_reference():
    data = np.load(shared("benchmarks", "links-reference-32.npz"))
    mechanisms = linksmith.Mechanism.from_links(
        data["A"], data["x0"], data["node_type"], joint_counts=data["n_joints"].tolist()
    )
    assert len(mechanisms) == 32
    # `traj` is an exact float64 simulation from its first configuration, `x0` that
    # configuration rounded to float32: from `traj[:, :, 0]` the paths agree to 1e-9.
    exact = [m.with_positions(data["traj"][b, : m.joints, 0].tolist()) for b, m in enumerate(mechanisms)]
    paths = linksmith.simulate(exact, data["thetas"])
    for b, mechanism in enumerate(mechanisms):
        n = mechanism.joints
        assert np.abs(paths[b, :n] - data["traj"][b, :n]).max() <= 1e-9


def central_differences(f, positions, h=1e-6):
    grad = np.zeros_like(positions)
    for index in np.ndindex(*positions.shape):
        plus, minus = positions.copy(), positions.copy()
        plus[index] += h
        minus[index] -= h
        grad[index] = (f(plus) - f(minus)) / (2 * h)
    return grad


@pytest.mark.parametrize("loss", ["weights", "chamfer", "ordered"])
def test_gradients_match_finite_differences(loss):
    mechanism = linksmith.Mechanism.from_json(FOURBAR)
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    rng = np.random.default_rng(3)
    # Off any symmetry of the mechanism: ties between nearest points are kinks.
    curve = np.c_[21.3 + 8 * np.cos(angles + 0.1), 44.1 + 5 * np.sin(angles + 0.1)]
    curve += 0.05 * rng.normal(size=curve.shape)
    weights = rng.normal(size=(1, mechanism.joints, 64, 2))
    kwargs = {"weights": weights} if loss == "weights" else {"loss": loss, "curve": curve}

    def value(positions):
        moved = mechanism.with_positions(positions.tolist())
        return linksmith.simulate_with_grad(moved, angles, **kwargs)[0][0]

    values, gradients = linksmith.simulate_with_grad(mechanism, angles, **kwargs)
    assert gradients.shape == (1, mechanism.joints, 2)
    numeric = central_differences(value, mechanism.positions)
    np.testing.assert_allclose(gradients[0], numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())
    if loss == "weights":
        paths = linksmith.simulate(mechanism, angles)
        assert values[0] == pytest.approx(float((weights * paths).sum()), rel=1e-12)


def test_metrics_equal_the_reference():
    reference = lsref()
    rng = np.random.default_rng(7)
    t = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    a = np.c_[np.cos(t), np.sin(2 * t)] + 0.01 * rng.normal(size=(80, 2))
    b = np.roll(a[::-1], 17, axis=0) + 0.05 * rng.normal(size=(80, 2))
    assert linksmith.chamfer(a, b[:50]) == pytest.approx(reference.chamfer(a, b[:50]), rel=1e-12)
    assert linksmith.ordered_distance(a, b) == pytest.approx(reference.ordered_distance(a, b), rel=1e-9)
    # Registration recovers a known similarity (scale 2, 30 degrees, a shift, reversed).
    angle = np.pi / 6
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    traced = np.roll((2 * a @ rotation.T + [3, -1])[::-1], 11, axis=0)
    found = linksmith.register(a, traced)
    assert found["scale"] == pytest.approx(2, rel=1e-9)
    assert found["angle"] == pytest.approx(angle, abs=1e-9)
    assert found["translation"] == pytest.approx((3, -1), abs=1e-9)
    assert found["reversed"] and found["residual"] < 1e-20
    with pytest.raises(ValueError, match="same|points"):
        linksmith.ordered_distance(a, b[:50])
    with pytest.raises(ValueError, match=r"a\[3\]"):
        bad = a.copy()
        bad[3, 0] = np.nan
        linksmith.chamfer(bad, b)


def test_mechanism_json_round_trip_and_errors():
    mechanism = linksmith.Mechanism.from_json(FOURBAR)
    again = linksmith.Mechanism.from_json(mechanism.to_json())
    assert again == mechanism
    assert mechanism.joints == 5 and mechanism.crank == (0, 1) and mechanism.target == 4
    assert mechanism.positions.shape == (5, 2) and mechanism.ground[0]
    bad = json.loads(FOURBAR)
    bad["edges"].append([4, 9])
    with pytest.raises(ValueError, match="9"):
        linksmith.Mechanism.from_json(json.dumps(bad))
    with pytest.raises(TypeError, match=r"mechanisms\[1\]"):
        linksmith.simulate([mechanism, "not one"], [0.0])
    with pytest.raises(ValueError, match=r"angles\[1\]"):
        linksmith.simulate(mechanism, [0.0, np.inf])


def test_atlas_indexing_and_zero_copy_curves(atlas, full_atlas):
    assert (atlas.layout, full_atlas.layout) == ("compact", "full")
    assert len(atlas) == 3000
    first, last = atlas[0], atlas[-1]
    assert isinstance(first, linksmith.Mechanism) and 5 <= last.joints <= 10
    with pytest.raises(IndexError):
        atlas[3000]
    for k, mechanism in enumerate(atlas):
        if k == 3:
            break
        assert mechanism == atlas[k]
    counts = atlas.joint_counts()
    assert counts.shape == (3000,) and counts[0] == first.joints
    start, stop = atlas.shard_range(0)
    # A compact atlas recomputes its curves: the full layout's stored ones, bit for bit.
    recomputed = atlas.shard_curves(0)
    assert recomputed.shape == (stop - start, 200, 2) and not recomputed.flags.writeable
    curves = full_atlas.shard_curves(0)
    assert curves.shape[0] == stop - start and curves.dtype == np.float32
    assert not curves.flags.writeable and not curves.flags.owndata
    np.testing.assert_array_equal(curves, recomputed)
    np.testing.assert_array_equal(curves[5], atlas.curve(start + 5))
    with pytest.raises(ValueError, match="full or compact"):
        linksmith.Atlas.generate(atlas.path.parent / "bad", 10, layout="half")
    # The view keeps the atlas alive.
    reopened = linksmith.Atlas.open(full_atlas.path)
    view = reopened.shard_curves(0)
    ref = weakref.ref(reopened) if hasattr(reopened, "__weakref__") else None
    del reopened
    assert float(np.abs(view).sum()) > 0
    assert ref is None or ref() is not None


def test_layers_and_build(tmp_path):
    mechanism = linksmith.Mechanism.load(ROOT / "examples" / "jansen.json")
    layering = linksmith.layers(mechanism)
    assert layering["layers"] >= 2 and not layering["violations"]
    written = linksmith.build(mechanism, tmp_path / "build")
    names = {p.name for p in map(__import__("pathlib").Path, written)}
    assert "pylinkage.json" in names and all((tmp_path / "build" / n).is_file() for n in names)
    assert not [p for p in (tmp_path / "build").iterdir() if ".tmp" in p.name]


def test_target_only_batches_and_crank_ranges():
    mechanisms = [linksmith.Mechanism.load(ROOT / "examples" / n) for n in ["fourbar.json", "jansen.json"]]
    angles = np.linspace(0, 2 * np.pi, 90)
    full = linksmith.simulate(mechanisms, angles)
    targets = linksmith.simulate(mechanisms, angles, target_only=True)
    assert targets.shape == (2, 1, 90, 2)
    for b, mechanism in enumerate(mechanisms):
        np.testing.assert_array_equal(targets[b, 0], full[b, mechanism.target])
    half = mechanisms[0].with_crank_angle_range((-1.0, 1.0))
    assert half.crank_angle_range == (-1.0, 1.0)
    assert json.loads(half.to_json())["crank_angle_range"] == [-1.0, 1.0]
    assert half.with_crank_angle_range(None).crank_angle_range == (0.0, 2 * np.pi)


def test_errors_say_their_cause_once():
    with pytest.raises(ValueError) as error:
        linksmith.Mechanism.from_json('{"positions": [[0, 0]]}')
    message = str(error.value)
    assert "ground" in message and message.count("missing field") == 1, message
