"""The Ray driver: argument parsing, one remote task per shard, progress, the merge."""

import argparse
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import time

PR_SET_PDEATHSIG = 1


def _die_with_parent():
    """In the child, before exec: receive SIGKILL when the Ray worker that started it dies,
    so a killed worker leaves no shard process behind writing beside its retry."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass  # not Linux: the retry still writes its own temporary output


def find_binary(explicit=None):
    """The linksmith binary: --bin, $LINKSMITH_BIN, or `linksmith` on PATH."""
    candidate = explicit or os.environ.get("LINKSMITH_BIN") or shutil.which("linksmith")
    if not candidate or not os.path.exists(candidate):
        raise SystemExit(
            "linksmith_scale: no linksmith binary (give --bin PATH, set LINKSMITH_BIN, "
            "or put linksmith on PATH)"
        )
    return os.path.abspath(candidate)


def shard_command(binary, job, shard, shards, **kw):
    """The command line of one shard of `job` ("atlas" or "eval")."""
    spec = f"{shard}/{shards}"
    if job == "atlas":
        argv = [binary, "atlas", "generate", "--count", str(kw["count"]), "--seed", str(kw["seed"]),
                "--shard", spec, "--out", kw["part_dir"], "--json"]
        if kw.get("chunks"):
            argv += ["--chunks", str(kw["chunks"])]
        if kw.get("joints"):
            argv += ["--joints", kw["joints"]]
        if kw.get("threads"):
            argv += ["--threads", str(kw["threads"])]
        return argv
    if job == "index":
        argv = [binary, "index", "--atlas", kw["atlas"], "--shard", spec, "--out", kw["part_dir"], "--json"]
        if kw.get("model"):
            argv += ["--model", kw["model"]]
        return argv + list(kw.get("extra", []))
    if job == "eval":
        argv = [binary, "eval", "--suite", kw["suite"], "--shard", spec, "--json"]
        if kw.get("atlas"):
            argv += ["--atlas", kw["atlas"]]
        return argv + list(kw.get("extra", []))
    raise ValueError(f"unknown job {job!r}")


def _run_shard(argv, stdout_path=None, threads=None):
    """Runs one shard's command on a worker. With `stdout_path`, its stdout goes to that file,
    written under a temporary name and renamed when the command succeeded."""
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = str(threads)
    started = time.time()
    temp = None
    out = subprocess.PIPE
    if stdout_path:
        temp = f"{stdout_path}.tmp-{os.getpid()}-{time.time_ns()}"
        out = open(temp, "wb")
    try:
        proc = subprocess.run(argv, stdout=out, stderr=subprocess.PIPE, env=env,
                              preexec_fn=_die_with_parent)
    finally:
        if temp:
            out.close()
    if proc.returncode != 0:
        if temp and os.path.exists(temp):
            os.remove(temp)
        raise RuntimeError(
            f"{' '.join(argv)} exited {proc.returncode}: {proc.stderr.decode(errors='replace')[-2000:]}"
        )
    if temp:
        os.replace(temp, stdout_path)
    return {"argv": argv, "seconds": time.time() - started, "host": os.uname().nodename,
            "stdout": None if temp else proc.stdout.decode(errors="replace")}


def _progress(total, label):
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc=label, unit="shard", file=sys.stderr)
    except ImportError:
        class Plain:
            def __init__(self):
                self.n = 0

            def update(self, k):
                self.n += k
                print(f"{label}: {self.n}/{total} shards", file=sys.stderr, flush=True)

            def close(self):
                pass

        return Plain()


def _init_ray(address, num_cpus):
    import ray

    if not ray.is_initialized():
        if address:
            # Workers of a cluster import this package from the copy Ray ships them.
            package = os.path.dirname(os.path.abspath(__file__))
            ray.init(address=address, log_to_driver=False, runtime_env={"py_modules": [package]})
        else:
            ray.init(num_cpus=num_cpus, log_to_driver=False, include_dashboard=False)
    return ray


def _run_tasks(ray, jobs, label, max_retries, cpus_per_task):
    """Submits one task per (argv, stdout_path) and waits for all, drawing a bar."""
    remote = ray.remote(max_retries=max_retries, retry_exceptions=False,
                        num_cpus=cpus_per_task)(_run_shard)
    pending = [remote.remote(argv, path, cpus_per_task) for argv, path in jobs]
    bar = _progress(len(pending), label)
    results = []
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            results.extend(ray.get(done))
            bar.update(len(done))
    finally:
        bar.close()
    return results


URL_SCHEMES = ("s3://", "gs://", "file://")


def is_url(path):
    """Whether `path` is an object-store URL, which `linksmith` reads and writes itself."""
    return str(path).startswith(URL_SCHEMES)


def _absolute(path):
    return path if is_url(path) else os.path.abspath(path)


def _start(binary, work, address, num_cpus):
    """The binary, the shards' work directory (created when local) and a connected Ray."""
    binary = find_binary(binary)
    if not is_url(work):
        os.makedirs(work, exist_ok=True)
    return binary, _init_ray(address, num_cpus)


def _shard_paths(work, stem, shards, suffix=""):
    """Where shard i of `shards` writes: `WORK/STEM-0000i-of-0000N[SUFFIX]`."""
    names = [f"{stem}-{i:05d}-of-{shards:05d}{suffix}" for i in range(1, shards + 1)]
    if is_url(work):
        return [f"{work.rstrip('/')}/{name}" for name in names]
    return [os.path.join(work, name) for name in names]


def _remove_parts(work):
    """Removes a local work directory; parts at a URL are left (delete them with the object
    store's own tools), and the driver says so."""
    if is_url(work):
        print(f"linksmith_scale: the parts at {work} are kept (remove them with your object store's tools)",
              file=sys.stderr)
    else:
        shutil.rmtree(work, ignore_errors=True)


def run_atlas(count, seed, shards, out, address=None, binary=None, chunks=None, joints=None,
              max_retries=3, cpus_per_task=1, num_cpus=None, work=None, keep_parts=False):
    """Generates the atlas `linksmith atlas generate --count COUNT --seed SEED --out OUT`
    writes, as `shards` Ray tasks and a merge. Returns the merge's JSON summary."""
    out = _absolute(out)
    work = _absolute(work or f"{out}.parts")
    binary, ray = _start(binary, work, address, num_cpus)
    parts = _shard_paths(work, "part", shards)
    jobs = [(shard_command(binary, "atlas", i, shards, count=count, seed=seed, part_dir=parts[i - 1],
                           chunks=chunks, joints=joints, threads=cpus_per_task), None)
            for i in range(1, shards + 1)]
    _run_tasks(ray, jobs, "atlas parts", max_retries, cpus_per_task)
    merge = subprocess.run([binary, "atlas", "merge", *parts, "--out", out, "--json"],
                           stdout=subprocess.PIPE, check=True)
    if not keep_parts:
        _remove_parts(work)
    return json.loads(merge.stdout)


def run_index(atlas, shards, out=None, address=None, binary=None, model=None, extra=(), max_retries=3,
              cpus_per_task=1, num_cpus=None, work=None, keep_parts=False):
    """Builds the learned retriever's embedding index of `atlas` as `shards` Ray tasks
    (`linksmith index --shard I/N`) and their merge (`index --merge`) into `out` (default:
    where the retriever looks, inside the atlas). `extra` goes to every `linksmith index`
    (e.g. --dtype, --source; give the merge the same)."""
    if is_url(atlas):
        raise ValueError(f"--atlas {atlas}: the atlas is memory-mapped, so it must be a path every worker sees")
    atlas = os.path.abspath(atlas)
    work = _absolute(work or f"{atlas}.index-shards")
    binary, ray = _start(binary, work, address, num_cpus)
    parts = _shard_paths(work, "index", shards)
    jobs = [(shard_command(binary, "index", i, shards, atlas=atlas, part_dir=parts[i - 1], model=model,
                           extra=extra), None)
            for i in range(1, shards + 1)]
    _run_tasks(ray, jobs, "index shards", max_retries, cpus_per_task)
    argv = [binary, "index", "--atlas", atlas, "--merge", *parts, "--json", *extra]
    if model:
        argv += ["--model", model]
    if out:
        argv += ["--out", os.path.abspath(out)]
    merge = subprocess.run(argv, stdout=subprocess.PIPE, check=True)
    if not keep_parts:
        _remove_parts(work)
    return json.loads(merge.stdout)


def run_eval(suite, shards, out, address=None, binary=None, atlas=None, extra=(), max_retries=3,
             cpus_per_task=1, num_cpus=None, work=None):
    """Evaluates `suite` as `shards` Ray tasks (`linksmith eval --shard I/N --json`) and writes
    the merged lines (`eval --merge`: every curve in suite order, each sweep's summary) to
    `out`. Returns the summary lines."""
    if is_url(out) or (work and is_url(work)):
        raise ValueError("eval shards write their lines to local files: give --out and --work as paths")
    out = os.path.abspath(out)
    work = os.path.abspath(work or f"{out}.shards")
    binary, ray = _start(binary, work, address, num_cpus)
    files = _shard_paths(work, "eval", shards, ".jsonl")
    jobs = [(shard_command(binary, "eval", i, shards, suite=suite, atlas=atlas, extra=extra), files[i - 1])
            for i in range(1, shards + 1)]
    _run_tasks(ray, jobs, "eval shards", max_retries, cpus_per_task)
    merged = subprocess.run([binary, "eval", "--merge", *files, "--json"], stdout=subprocess.PIPE,
                            check=True)
    temp = f"{out}.tmp-{os.getpid()}"
    with open(temp, "wb") as f:
        f.write(merged.stdout)
    os.replace(temp, out)
    lines = [json.loads(line) for line in merged.stdout.decode().splitlines() if line.strip()]
    return [line for line in lines if line.get("summary") is True]


def main(argv):
    parser = argparse.ArgumentParser(prog="python -m linksmith_scale", description=__doc__)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--shards", type=int, required=True, help="Ray tasks, one per shard")
    common.add_argument("--out", help="the result (required for atlas and eval; for index, default: "
                        "where the learned retriever looks)")
    common.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    common.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: all)")
    common.add_argument("--cpus-per-task", type=int, default=1,
                        help="CPUs each shard asks Ray for and uses (its thread count)")
    common.add_argument("--max-retries", type=int, default=3,
                        help="times a shard is re-run after its worker dies")
    common.add_argument("--bin", help="linksmith binary (default: $LINKSMITH_BIN or PATH)")
    common.add_argument("--work", help="directory of the shards' outputs (default: beside --out)")
    jobs = parser.add_subparsers(dest="job", required=True)
    atlas = jobs.add_parser("atlas", parents=[common], help="generate an atlas as shards + merge")
    atlas.add_argument("--count", type=int, required=True)
    atlas.add_argument("--seed", type=int, default=0)
    atlas.add_argument("--chunks", type=int, help="chunks the parts share (linksmith's default)")
    atlas.add_argument("--joints", help="joint counts, e.g. 5..20")
    atlas.add_argument("--keep-parts", action="store_true")
    ix = jobs.add_parser("index", parents=[common], help="build an embedding index as shards + merge",
                         epilog="arguments after -- go to every `linksmith index` (e.g. --dtype f32)")
    ix.add_argument("--atlas", required=True)
    ix.add_argument("--model", help="model directory (default: the built-in model)")
    ix.add_argument("--keep-parts", action="store_true")
    ev = jobs.add_parser("eval", parents=[common], help="evaluate a suite as shards + merge",
                         epilog="arguments after -- go to every `linksmith eval` (e.g. --preset fast)")
    ev.add_argument("--suite", required=True)
    ev.add_argument("--atlas", help="atlas directory (default: linksmith's default atlas)")
    extra = []
    if "--" in argv:
        k = argv.index("--")
        argv, extra = argv[:k], argv[k + 1:]
    args = parser.parse_args(argv)
    if args.shards < 1:
        parser.error(f"--shards must be at least 1, got {args.shards}")
    common_kw = dict(address=args.address, binary=args.bin, max_retries=args.max_retries,
                     cpus_per_task=args.cpus_per_task, num_cpus=args.num_cpus, work=args.work)
    if args.job in ("atlas", "eval") and not args.out:
        parser.error(f"{args.job} needs --out")
    try:
        if args.job == "index":
            print(json.dumps(run_index(args.atlas, args.shards, args.out, model=args.model, extra=extra,
                                       keep_parts=args.keep_parts, **common_kw)))
        elif args.job == "atlas":
            summary = run_atlas(args.count, args.seed, args.shards, args.out, chunks=args.chunks,
                                joints=args.joints, keep_parts=args.keep_parts, **common_kw)
            print(json.dumps(summary))
        else:
            for line in run_eval(args.suite, args.shards, args.out, atlas=args.atlas, extra=extra,
                                 **common_kw):
                print(json.dumps(line))
    except subprocess.CalledProcessError as e:
        print(f"linksmith_scale: {' '.join(e.cmd)} exited {e.returncode}", file=sys.stderr)
        return 1
    except RuntimeError as e:
        print(f"linksmith_scale: {e}", file=sys.stderr)
        return 1
    return 0
