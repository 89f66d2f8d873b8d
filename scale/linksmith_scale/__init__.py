"""Run LinkSmith's shardable jobs on a Ray cluster (or a local Ray): one Ray task per shard,
each running the `linksmith` binary on its shard, then the merge on the driver.

    python -m linksmith_scale atlas --count 10000000 --seed 0 --shards 64 --out /shared/atlas-10m
    python -m linksmith_scale index --atlas /shared/atlas-10m --shards 16
    python -m linksmith_scale eval --suite /shared/micp8 --atlas /shared/atlas-10m --shards 8 \
        --out /shared/micp8.jsonl -- --preset fast

The shard work and the merges are LinkSmith's own commands (`atlas generate --shard I/N`,
`atlas merge`, `index --shard I/N`, `index --merge`, `eval --shard I/N`, `eval --merge`): this package only schedules them, so a
sharded result is the single-process result (byte for byte for an atlas). Every shard writes
its output atomically (a temporary name, renamed when complete), so a task that Ray retries
after losing its worker starts clean, and an attempt that finishes twice writes the same
bytes. Paths must be on storage that every worker and the driver see (a shared filesystem).
"""

from .driver import run_atlas, run_eval, run_index, shard_command

__all__ = ["run_atlas", "run_eval", "run_index", "shard_command"]
