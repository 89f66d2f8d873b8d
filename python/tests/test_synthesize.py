"""synthesize: the same answers as the CLI, options by name, progress, the GIL, Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import linksmith
from conftest import ROOT, run_cli, shared

# Small enough for seconds on the test atlas.
SMALL = dict(retrieve=120, rerank=30, stage1_iterations=5, keep=8, stage2_iterations=40, solutions=3)
SMALL_FLAGS = [
    "--retrieve", "120", "--rerank", "30", "--stage1-iterations", "5", "--keep", "8",
    "--stage2-iterations", "40", "--solutions", "3",
]


def without_timings(design: dict) -> dict:
    design = dict(design)
    design.pop("timings")
    return design


def curves():
    """Two micp8 curves and a closed and an open letter, as (name, points, CSV path)."""
    out = []
    for name in ["eight", "moon"]:
        path = shared("benchmarks", "micp8", f"{name}.csv")
        out.append((name, np.loadtxt(path, delimiter=",", skiprows=1), path))
    letters = json.loads(shared("benchmarks", "alphabet.json").read_text())["curves"]
    for letter in ["D", "L"]:
        out.append((letter, np.array(letters[letter]), None))
    return out


@pytest.mark.parametrize("case", range(4))
def test_the_same_solutions_as_the_cli(case, atlas, atlas_dir, cli, tmp_path):
    name, points, path = curves()[case]
    if path is None:
        path = tmp_path / f"{name}.csv"
        # repr round-trips every float exactly.
        path.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in points.tolist()))
    out = run_cli(
        cli, "synth", "--target", str(path), "--atlas", str(atlas_dir), "--json", "--seed", "1",
        "--out", str(tmp_path / "cli-out"), *SMALL_FLAGS,
    )
    from_cli = json.loads(out.stdout)
    design = linksmith.synthesize(points, atlas=atlas, seed=1, name=name, progress=False, **SMALL)
    from_python = json.loads(design.to_json())
    assert without_timings(from_python) == without_timings(from_cli)
    assert len(design.solutions) == len(from_cli["solutions"]) > 0
    for solution, expected in zip(design.solutions, from_cli["solutions"]):
        assert solution.cd == expected["cd"] and solution.od == expected["od"]
        assert json.loads(solution.to_json()) == expected
        assert json.loads(solution.mechanism.to_json()) == expected["mechanism"]


def test_options_are_the_librarys(atlas):
    options = linksmith.default_options(seed=3, max_extent=None)
    assert options["seed"] == 3 and options["max_extent"] is None
    assert linksmith.default_options("reference")["keep"] == 30
    with pytest.raises(ValueError, match='unknown option "sead"'):
        linksmith.default_options(sead=1)
    with pytest.raises(ValueError, match="od_weight"):
        linksmith.synthesize(np.eye(2)[[0, 1, 0]] + [[0, 0], [0, 0], [1, 1]], atlas=atlas, od_weight=-1)
    with pytest.raises(ValueError, match="unknown preset"):
        linksmith.default_options("quick")
    with pytest.raises(ValueError, match=r"shape \[m, 2\]"):
        linksmith.synthesize(np.zeros((5, 3)), atlas=atlas)


def ellipse(n=120):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[1.5 * np.cos(t), np.sin(t) + 0.3 * np.sin(2 * t)]


def test_progress_events_and_results(atlas, tmp_path):
    events = []
    design = linksmith.synthesize(
        ellipse(), atlas=atlas, progress=events.append, front=True, out=tmp_path / "out", **SMALL
    )
    stages = [e["name"] for e in events if e["type"] == "stage"]
    assert stages[:3] == ["retrieval", "stage 1", "stage 2"], stages
    assert any(e["type"] == "candidates" for e in events)
    assert any(e["type"] == "verified" for e in events)
    best = design.solutions[0]
    assert best.min_transmission_deg >= linksmith.default_options()["min_transmission_deg"]
    assert design.front and all(s.joints <= 10 for s in design.front)
    svg = best._repr_svg_()
    assert svg.startswith("<svg") and "<animate" in svg
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert "solution-1.json" in written and "solution-1.svg" in written
    assert linksmith.Mechanism.load(tmp_path / "out" / "solution-1.json") == best.mechanism


@pytest.mark.parametrize("preset", ["fast", "thorough"])
def test_presets_time_limit_and_anytime_results(atlas, preset):
    events = []
    options = dict(SMALL)
    options.pop("keep")
    design = linksmith.synthesize(
        ellipse(), atlas=atlas, preset=preset, progress=events.append, time_limit_s=60, **options
    )
    assert design.options["time_limit_s"] == 60
    bests = [e for e in events if e["type"] == "best"]
    assert bests, [e["type"] for e in events]
    ranks = [e["solution"]["rank"] for e in bests]
    assert ranks == sorted(ranks, reverse=True) and len(set(ranks)) == len(ranks)
    assert design.solutions[0].rank <= ranks[-1]
    assert all(len(e["traced"]) > 10 and e["elapsed_s"] >= 0 for e in bests)
    with pytest.raises(ValueError, match="time limit"):
        linksmith.synthesize(ellipse(), atlas=atlas, progress=False, time_limit_s=0, **SMALL)
    with pytest.raises(ValueError, match="unknown preset"):
        linksmith.synthesize(ellipse(), atlas=atlas, progress=False, preset="quick", **SMALL)


def test_the_gil_is_released_while_it_works(atlas):
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    thread = threading.Thread(target=count)
    thread.start()
    started = time.monotonic()
    # Long enough to count ticks in (refinement got faster: 150 iterations took 0.48 s).
    linksmith.synthesize(ellipse(), atlas=atlas, progress=False, **dict(SMALL, stage2_iterations=1500))
    ended = time.monotonic()
    stop.set()
    thread.join()
    during = [t for t in ticks if started < t < ended]
    # A thread blocked on the GIL for the whole run would tick once or twice; one that only
    # competes for the CPU with the synthesis still ticks a good share of its 200 per second.
    assert ended - started > 0.5
    assert len(during) > 0.1 * (ended - started) / 0.005, (len(during), ended - started)


def test_ctrl_c_raises_keyboard_interrupt_and_leaves_no_files(atlas_dir, tmp_path):
    out = tmp_path / "out"
    script = textwrap.dedent(
        f"""
        import signal, sys, numpy as np, linksmith
        # A shell that starts jobs in the background hands them SIGINT ignored, and Python
        # then installs no handler for it: install Python's own, as an interactive run has.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
        def progress(event):
            if event["type"] == "stage" and event["name"] == "stage 1":
                print("started", flush=True)
        linksmith.synthesize(np.c_[np.cos(t), np.sin(2 * t)], atlas={str(atlas_dir)!r},
            progress=progress, out={str(out)!r}, retrieve=3000, rerank=1000, keep=500,
            stage2_iterations=5000)
        print("finished", flush=True)
        """
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=tmp_path,
    )
    assert child.stdout.readline().strip() == "started"
    time.sleep(0.3)
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=60)
    assert child.returncode != 0, (stdout, stderr)
    assert "KeyboardInterrupt" in stderr, stderr
    assert "finished" not in stdout
    assert time.monotonic() - sent < 30
    assert not out.exists() or not any(out.iterdir())
