"""Shared fixtures: a small generated atlas, the CLI binary, the shared benchmark data."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"


def shared(*parts: str) -> Path:
    """A file of ../shared; skips the test when it is missing (fails under CI)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing (CI needs the shared benchmarks)")
        pytest.skip(f"{path} is missing")
    return path


def lsref():
    """The plain numpy reference the results are re-checked with."""
    tools = str(shared("tools", "lsref.py").parent)
    if tools not in sys.path:
        sys.path.insert(0, tools)
    import lsref as module

    return module


@pytest.fixture(scope="session")
def atlas_dir(tmp_path_factory) -> Path:
    import linksmith

    path = tmp_path_factory.mktemp("atlas") / "atlas"
    linksmith.Atlas.generate(path, 3000, seed=11, min_joints=5, max_joints=10, progress=None)
    return path


@pytest.fixture(scope="session")
def full_atlas(tmp_path_factory):
    """The same mechanisms as `atlas`, in the full layout (curves stored, lent zero-copy)."""
    import linksmith

    path = tmp_path_factory.mktemp("atlas-full") / "atlas"
    return linksmith.Atlas.generate(
        path, 3000, seed=11, min_joints=5, max_joints=10, layout="full", progress=None
    )


@pytest.fixture(scope="session")
def atlas(atlas_dir):
    import linksmith

    return linksmith.Atlas.open(atlas_dir)


@pytest.fixture(scope="session")
def cli() -> str:
    """The `linksmith` binary: $LINKSMITH_BIN, else target/debug or target/release."""
    candidates = [os.environ.get("LINKSMITH_BIN")]
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    candidates += [str(target / "debug" / "linksmith"), str(target / "release" / "linksmith")]
    candidates.append(shutil.which("linksmith"))
    for candidate in candidates:
        if candidate and Path(candidate).is_file():
            return candidate
    if os.environ.get("CI"):
        pytest.fail("no linksmith binary: build it with `cargo build` or set LINKSMITH_BIN")
    pytest.skip("no linksmith binary")


def run_cli(binary: str, *args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([binary, *args], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result
