#!/usr/bin/env python3
"""Check that `linksmith build` writes a mechanism pylinkage can load and simulate.

For each example mechanism: run `linksmith build MECH --out TMP`, load TMP/pylinkage.json with
`pylinkage.mechanism.mechanism_from_json`, step it through the crank-angle range and compare
every joint's path with `linksmith simulate MECH --json` at the same angles.

    python3 scripts/check_pylinkage.py [--bin PATH/TO/linksmith] [MECH.json ...]

Installs pylinkage with pip when it is missing. Exit 0: compatible; 1: a real incompatibility
(load failure or paths that disagree); 2: usage or setup error.
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = 120
TOLERANCE = 1e-6  # relative to the mechanism's size


def ensure_pylinkage():
    try:
        import pylinkage  # noqa: F401
    except ImportError:
        print("pylinkage missing: installing it with pip", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "pylinkage"], check=True)
    from pylinkage.mechanism import mechanism_from_json
    return mechanism_from_json


def linksmith(binary, *args):
    cmd = (binary if binary else ["cargo", "run", "--quiet", "--release", "--"]) + list(args)
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return out.stdout


def check(binary, mech_path, mechanism_from_json):
    with tempfile.TemporaryDirectory() as tmp:
        linksmith(binary, "build", mech_path, "--out", tmp, "--steps", str(STEPS))
        path = os.path.join(tmp, "pylinkage.json")
        try:
            mech = mechanism_from_json(path)
        except Exception as error:  # a load failure is an incompatibility
            return [f"{mech_path}: mechanism_from_json failed: {error!r}"]
        exported = json.load(open(path))
    ours = json.loads(linksmith(binary, "simulate", mech_path, "--steps", str(STEPS), "--json"))
    if ours["locked"]:
        return [f"{mech_path}: locks, cannot compare"]
    paths = ours["paths"]  # [joint][t] = [x, y]
    ids = [j["id"] for j in exported["joints"]]
    size = max(abs(c) for p in paths for q in p for c in q) or 1.0
    problems = []
    by_id = {j.id: j for j in mech.joints}
    # pylinkage's first step already advances the crank: frame k is our angle k + 1.
    for k, _ in enumerate(mech.step(iterations=STEPS - 1)):
        for index, jid in enumerate(ids):
            x, y = by_id[jid].coord()
            ex, ey = paths[index][k + 1]
            if x is None or abs(x - ex) > TOLERANCE * size or abs(y - ey) > TOLERANCE * size:
                problems.append(f"{mech_path}: joint {jid} at step {k + 1}: pylinkage {(x, y)}, linksmith {(ex, ey)}")
                return problems
    print(f"ok: {mech_path}: {len(ids)} joints agree with pylinkage over {STEPS} steps")
    return problems


def main(argv):
    binary = None
    if "--bin" in argv:
        i = argv.index("--bin")
        if i + 1 >= len(argv):
            print(__doc__)
            return 2
        binary = [argv[i + 1]]
        argv = argv[:i] + argv[i + 2:]
    mechs = argv or ["examples/fourbar.json", "examples/jansen.json"]
    try:
        mechanism_from_json = ensure_pylinkage()
    except Exception as error:
        print(f"cannot set up pylinkage: {error}", file=sys.stderr)
        return 2
    problems = []
    for mech in mechs:
        try:
            problems += check(binary, mech, mechanism_from_json)
        except RuntimeError as error:
            print(error, file=sys.stderr)
            return 2
    for p in problems:
        print("INCOMPATIBLE:", p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
