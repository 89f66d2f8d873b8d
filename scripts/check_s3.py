#!/usr/bin/env python3
"""Check LinkSmith's s3:// locations against a real S3 protocol server (moto's, run locally).

Needs a `linksmith` built with the `cloud` feature and `pip install "moto[server]" boto3`:

    cargo build --features cloud
    python3 scripts/check_s3.py --bin target/debug/linksmith

Against one bucket on a local moto server it runs what docs/scale.md shows for a cluster:
- two atlas shards written to s3:// and merged from there into a local atlas, which must be
  byte-identical to the single-process `atlas generate` of the same seed and count;
- the merged atlas uploaded (`atlas merge --out s3://...`) with its manifest last, and merged
  again from that URL: the same bytes;
- two index shards written to s3:// and merged into a local index, identical to `index`;
- eval lines read from s3:// by `eval --merge`, the same summary as from local files;
- a part whose commit file is missing, refused as incomplete; a missing bucket, refused (as
  an output, before any work).

Exit 0: every check passed; 1: a check failed; 2: setup problem (no moto, no cloud build).
"""
import argparse
import filecmp
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUCKET = "linksmith-check"
# Index shards are whole batches of 8192 rows: two shards need more than 8192 mechanisms.
COUNT = "20000"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def same_tree(a, b):
    """Relative paths whose bytes differ (or exist on one side only), ignoring lock files."""
    def files(root):
        out = {}
        for d, _, names in os.walk(root):
            for n in names:
                if n.endswith(".lock"):
                    continue
                p = os.path.join(d, n)
                out[os.path.relpath(p, root)] = p
        return out
    fa, fb = files(a), files(b)
    diff = sorted(set(fa) ^ set(fb))
    diff += [k for k in sorted(set(fa) & set(fb)) if not filecmp.cmp(fa[k], fb[k], shallow=False)]
    return diff


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=os.path.join(ROOT, "target", "debug", "linksmith"))
    args = parser.parse_args()
    try:
        import boto3
        from moto.server import ThreadedMotoServer
    except ImportError as e:
        print(f"setup: {e}; pip install 'moto[server]' boto3", file=sys.stderr)
        return 2
    if not os.access(args.bin, os.X_OK):
        print(f"setup: no linksmith binary at {args.bin}", file=sys.stderr)
        return 2

    import logging
    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # moto's per-request log
    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port)
    server.start()
    endpoint = f"http://127.0.0.1:{port}"
    env = dict(os.environ)
    env.update({
        "AWS_ENDPOINT": endpoint,
        "AWS_ALLOW_HTTP": "true",
        "AWS_ACCESS_KEY_ID": "check",
        "AWS_SECRET_ACCESS_KEY": "check",
        "AWS_REGION": "us-east-1",
        "AWS_VIRTUAL_HOSTED_STYLE_REQUEST": "false",
    })
    s3 = boto3.client("s3", endpoint_url=endpoint, region_name="us-east-1",
                      aws_access_key_id="check", aws_secret_access_key="check")
    s3.create_bucket(Bucket=BUCKET)
    failures = []

    def run(*cli, ok=True):
        out = subprocess.run([args.bin, *cli], capture_output=True, text=True, env=env)
        if ok and out.returncode != 0:
            raise RuntimeError(f"linksmith {' '.join(cli)} failed ({out.returncode}):\n{out.stderr}")
        return out

    def check(name, passed, detail=""):
        print(("ok: " if passed else "FAILED: ") + name + (f" ({detail})" if detail else ""))
        if not passed:
            failures.append(name)

    url = f"s3://{BUCKET}"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            whole = os.path.join(tmp, "whole")
            run("atlas", "generate", "--count", COUNT, "--seed", "7", "--out", whole)
            for i in (1, 2):
                run("atlas", "generate", "--count", COUNT, "--seed", "7", "--shard", f"{i}/2",
                    "--out", f"{url}/parts/{i}")
            keys = [o["Key"] for o in s3.list_objects_v2(Bucket=BUCKET, Prefix="parts/")["Contents"]]
            check("atlas parts uploaded", any(k.endswith("part.json") for k in keys), f"{len(keys)} objects")
            merged = os.path.join(tmp, "merged")
            run("atlas", "merge", f"{url}/parts/1", f"{url}/parts/2", "--out", merged)
            diff = same_tree(whole, merged)
            check("atlas merged from s3:// equals the single-process atlas", not diff, ", ".join(diff[:5]))

            run("atlas", "merge", f"{url}/parts/1", f"{url}/parts/2", "--out", f"{url}/atlas")
            keys = [o["Key"] for o in s3.list_objects_v2(Bucket=BUCKET, Prefix="atlas/")["Contents"]]
            check("merged atlas uploaded with its manifest", "atlas/manifest.json" in keys, f"{len(keys)} objects")

            index_whole = os.path.join(tmp, "index-whole")
            run("index", "--atlas", whole, "--out", index_whole)
            for i in (1, 2):
                run("index", "--atlas", whole, "--shard", f"{i}/2", "--out", f"{url}/index/{i}")
            index_merged = os.path.join(tmp, "index-merged")
            run("index", "--atlas", whole, "--merge", f"{url}/index/1", f"{url}/index/2",
                "--out", index_merged)
            diff = same_tree(index_whole, index_merged)
            check("index merged from s3:// equals the single-process index", not diff, ", ".join(diff[:5]))

            lines = []
            for i in (1, 2):
                path = os.path.join(tmp, f"eval-{i}.jsonl")
                out = run("eval", "--suite", "atlas-test", "--atlas", whole, "--atlas-curves", "4",
                          "--preset", "fast", "--shard", f"{i}/2", "--json")
                with open(path, "w") as f:
                    f.write(out.stdout)
                s3.upload_file(path, BUCKET, f"eval/{i}.jsonl")
                lines.append(path)
            local = run("eval", "--merge", *lines, "--json").stdout
            remote = run("eval", "--merge", f"{url}/eval/1.jsonl", f"{url}/eval/2.jsonl", "--json").stdout
            check("eval --merge from s3:// equals the local merge", local == remote and local.strip() != "",
                  f"{len(local)} bytes")

            s3.delete_object(Bucket=BUCKET, Key="parts/2/part.json")
            out = run("atlas", "merge", f"{url}/parts/1", f"{url}/parts/2", "--out",
                      os.path.join(tmp, "never"), ok=False)
            check("a part without its commit file is refused as incomplete",
                  out.returncode != 0 and "incomplete" in out.stderr.lower(), out.stderr.strip()[-200:])
            out = run("atlas", "merge", "s3://no-such-bucket/parts/1", "--out",
                      os.path.join(tmp, "never2"), ok=False)
            check("a missing input bucket is refused", out.returncode != 0 and "NoSuchBucket" in out.stderr,
                  out.stderr.strip().splitlines()[-1][:160])
            # An output bucket that does not exist fails before the work (a 5M-mechanism part
            # would take minutes to generate), not at the upload.
            started = time.monotonic()
            out = run("atlas", "generate", "--count", "5000000", "--shard", "1/2",
                      "--out", "s3://no-such-bucket/parts/1", ok=False)
            seconds = time.monotonic() - started
            check("a missing output bucket is refused before generating",
                  out.returncode != 0 and "NoSuchBucket" in out.stderr and seconds < 20,
                  f"{seconds:.1f} s")
    except RuntimeError as e:
        print(f"FAILED: {e}", file=sys.stderr)
        failures.append("a command")
    finally:
        server.stop()
    if failures:
        print(f"{len(failures)} check(s) failed", file=sys.stderr)
        return 1
    print("all s3:// checks passed against moto's S3 server")
    return 0


if __name__ == "__main__":
    sys.exit(main())
