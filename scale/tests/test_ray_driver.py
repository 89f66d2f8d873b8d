"""The Ray driver on a local Ray with 2 CPUs: a 4-shard atlas and a 4-shard eval, each with one
worker killed mid-shard, and a 3-shard embedding index (its shards at a file:// object-store
URL) give exactly what a single `linksmith` process gives."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"
BIN = os.environ.get("LINKSMITH_BIN", str(ROOT / "target" / "debug" / "linksmith"))

# Under CI (.ci/run installs Ray and builds the binary) a missing piece fails the run.
try:
    import ray  # noqa: F401
except ImportError:
    if os.environ.get("CI"):
        raise
    pytest.skip("Ray is not installed (pip install ray)", allow_module_level=True)
if not os.path.exists(BIN):
    if os.environ.get("CI"):
        raise FileNotFoundError(f"no linksmith binary at {BIN}")
    pytest.skip(f"no linksmith binary at {BIN} (set LINKSMITH_BIN)", allow_module_level=True)


def driver(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "scale"), RAY_USAGE_STATS_ENABLED="0")
    if "--" in args:
        k = args.index("--")
        args = [*args[:k], "--num-cpus", "2", "--bin", BIN, *args[k:]]
    else:
        args = [*args, "--num-cpus", "2", "--bin", BIN]
    return subprocess.Popen([sys.executable, "-m", "linksmith_scale", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().split(b"\0")
    except OSError:
        return []


def parent(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def kill_a_shard_worker(job, found, stop):
    """Waits (until `stop` is set) for a `linksmith JOB ... --shard 2/4` process started by a
    Ray worker and kills that worker (SIGKILL), recording (worker pid, shard pid) in `found`."""
    while not stop.is_set():
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            argv = cmdline(int(entry))
            if len(argv) > 2 and argv[0].endswith(b"linksmith") and argv[1] == job.encode() \
                    and b"2/4" in argv:
                worker = parent(int(entry))
                if worker and any(b"ray" in a or b"default_worker" in a for a in cmdline(worker)):
                    os.kill(worker, signal.SIGKILL)
                    found.append((worker, int(entry)))
                    return
        time.sleep(0.01)


def run_with_a_kill(job, args):
    found, stop = [], threading.Event()
    killer = threading.Thread(target=kill_a_shard_worker, args=(job, found, stop))
    killer.start()
    proc = driver(*args)
    try:
        out, err = proc.communicate(timeout=600)
    finally:
        stop.set()
        killer.join()
    assert proc.returncode == 0, err.decode()[-3000:]
    assert found, "no shard worker was seen running, so none was killed"
    worker, shard = found[0]
    # The shard process died with its worker (it must not write beside the retry).
    time.sleep(0.2)
    assert not cmdline(shard) or b"2/4" not in cmdline(shard)
    return out.decode()


def snapshot(root):
    files = {}
    for path in sorted(Path(root).rglob("*")):
        if path.is_file():
            files[str(path.relative_to(root))] = path.read_bytes()
    return files


def test_sharded_atlas_with_a_killed_worker_is_the_single_process_atlas(tmp_path):
    single = tmp_path / "single"
    subprocess.run([BIN, "atlas", "generate", "--count", "20000", "--seed", "3", "--out", str(single)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = run_with_a_kill("atlas", ["atlas", "--count", "20000", "--seed", "3", "--shards", "4",
                                    "--out", str(tmp_path / "ray")])
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["summary"]["count"] == 20000
    a, b = snapshot(single), snapshot(tmp_path / "ray")
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name] == b[name], f"{name} differs"
    # The parts are removed after the merge.
    assert not (tmp_path / "ray.parts").exists()


@pytest.mark.skipif(not (SHARED / "benchmarks" / "micp8").is_dir() and not os.environ.get("CI"),
                    reason="no ../shared/benchmarks")
def test_sharded_eval_with_a_killed_worker_merges_to_the_single_process_summary(tmp_path):
    atlas = tmp_path / "atlas"
    subprocess.run([BIN, "atlas", "generate", "--count", "20000", "--seed", "3", "--out", str(atlas)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    suite = str(SHARED / "benchmarks" / "micp8")
    single = subprocess.run([BIN, "eval", "--suite", suite, "--atlas", str(atlas), "--preset", "fast",
                             "--json"], check=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    merged_file = tmp_path / "eval.jsonl"
    run_with_a_kill("eval", ["eval", "--suite", suite, "--atlas", str(atlas), "--shards", "4",
                             "--out", str(merged_file), "--", "--preset", "fast"])

    def lines(text):
        out = []
        for line in text.splitlines():
            value = json.loads(line)
            value.pop("seconds", None)
            value.pop("median_seconds", None)
            out.append(value)
        return out

    expected = lines(single.stdout.decode())
    merged = lines(merged_file.read_text())
    assert len(expected) == 9 and expected[-1]["summary"] is True
    assert merged == expected


def test_sharded_index_is_the_whole_index(tmp_path):
    atlas = tmp_path / "atlas"
    subprocess.run([BIN, "atlas", "generate", "--count", "20000", "--seed", "3", "--out", str(atlas)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    whole = tmp_path / "whole"
    subprocess.run([BIN, "index", "--atlas", str(atlas), "--out", str(whole)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # The shards go through an object-store URL (file://, object_store's local file system:
    # the code path of s3:// and gs://): uploaded by the workers, downloaded by the merge.
    bucket = tmp_path / "bucket"
    proc = driver("index", "--atlas", str(atlas), "--shards", "3", "--out", str(tmp_path / "merged"),
                  "--work", f"file://{bucket}/index-shards")
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err.decode()[-3000:]
    assert json.loads(out.decode().strip().splitlines()[-1])["count"] == 20000
    assert snapshot(whole) == snapshot(tmp_path / "merged")
    assert (bucket / "index-shards" / "index-00001-of-00003" / "index.json").exists()
    assert b"are kept" in err
