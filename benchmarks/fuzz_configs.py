"""Fuzz the experiment-file reader: structured mutations of every shipped experiment file.

Each case mutates one file (src/ndso/experiments/*.yaml, examples/*.yaml): a key deleted,
duplicated, retyped or renamed, a value replaced by an extreme number, a bad string, a deep or
aliased structure; writes it to a temporary file next to the original (so relative URDF paths
resolve) and loads and builds it (never simulates). A failure is an exception that is not an
``NDSOError``, or a case slower than ``--timeout`` seconds. Not part of CI (a test runs 200 cases).

    python benchmarks/fuzz_configs.py --cases 10000 --seed 0
"""

from __future__ import annotations

import argparse
import copy
import glob
import os
import random
import sys
import tempfile
import time
import traceback

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXTREME = [0, -1, 1e308, -1e308, 1e-308, 5e-324, 2**63, -(2**53) - 1, 10**30, float("nan"), float("inf"),
           "-inf", ".nan", 1e12, 1e-12, 3, True, None, "", "pi/0", "9" * 80, "(" * 60 + "1" + ")" * 60,
           "-" * 300 + "1", "1e999", "__import__('os')", "../../etc", "/abs/path", "a\x00b", "x" * 500,
           [], {}, [1, 2], [[1]], {"a": 1}, "L", "exact:osqp", "lvi-pdnn-perturbed"]  # fmt: skip


def shipped_files() -> list[str]:
    return sorted(glob.glob(os.path.join(ROOT, "src", "ndso", "experiments", "*.yaml"))) + sorted(
        glob.glob(os.path.join(ROOT, "examples", "*.yaml"))
    )


def _paths(doc, prefix=()):
    """Every (path, value) of a nested dict/list document."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


def _parent(doc, path):
    for p in path[:-1]:
        doc = doc[p]
    return doc


def mutate(doc: dict, rng: random.Random) -> dict | str:
    """One structured mutation of a parsed document (or a raw text for the YAML-level attacks)."""
    doc = copy.deepcopy(doc)
    paths = [p for p, _ in _paths(doc) if p]
    kind = rng.choice(["delete", "duplicate", "retype", "extreme", "rename", "string", "nest", "raw", "extreme"])
    if kind == "raw":
        return rng.choice([
            "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
                f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=False)),
            "id: &a [*a]\n", "id: " + "[" * 2000 + "]" * 2000 + "\n", "id: " + "9" * 5000 + "\n",
            "id: !!python/object/apply:os.system [echo]\n", "\x00\xff", "id: x\nid: y\n", "- 1\n- 2\n", "",
            "? [a, b]\n: 1\n", "id: 2020-01-01\n", "id: !!binary aGVsbG8=\n",
        ])  # fmt: skip
    path = rng.choice(paths)
    parent, key = _parent(doc, path), path[-1]
    if kind == "delete":
        del parent[key]
    elif kind == "duplicate" and isinstance(parent, dict):
        parent[f"{key}"] = copy.deepcopy(parent[key])
        other = rng.choice(paths)
        try:
            _parent(doc, other)[other[-1]] = copy.deepcopy(parent[key])
        except (KeyError, IndexError, TypeError):
            pass
    elif kind == "retype":
        v = parent[key]
        parent[key] = [v] if not isinstance(v, list) else {"x": v}
    elif kind in ("extreme", "string"):
        parent[key] = rng.choice(EXTREME)
    elif kind == "rename" and isinstance(parent, dict):
        parent[rng.choice(["", "rho_vv", "../x", "L", "R", "seed", "gamma", "name", "\t"])] = parent.pop(key)
    elif kind == "nest":
        v = parent[key]
        for _ in range(rng.choice([2, 40])):
            v = [v]
        parent[key] = v
    return doc


def dump(doc) -> str:
    try:
        return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        return "id: [unclosed\n"


def run_case(text: str, folder: str) -> None:
    """Load and build one case; raises whatever the loader raises."""
    from ndso.config import build_experiment, load_yaml, validate_experiment

    fd, path = tempfile.mkstemp(suffix=".yaml", dir=folder, prefix=".fuzz-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", errors="surrogatepass") as fh:
            fh.write(text)
        build_experiment(validate_experiment(load_yaml(path)))
    finally:
        os.unlink(path)


def fuzz(cases: int, seed: int = 0, timeout: float = 10.0, verbose: bool = False) -> dict:
    """Run ``cases`` mutations; return {cases, failures, slow, refused, accepted, examples}."""
    from ndso.exceptions import NDSOError

    rng = random.Random(seed)
    files = shipped_files()
    docs = []
    for f in files:
        with open(f, encoding="utf-8") as fh:
            docs.append((f, yaml.safe_load(fh)))
    for f in files:  # untimed: a fresh installation compiles the builds' kernels here, not inside a timed case
        with open(f, encoding="utf-8") as fh:
            run_case(fh.read(), os.path.dirname(f))
    stats = {"cases": 0, "failures": 0, "slow": 0, "refused": 0, "accepted": 0, "examples": []}
    for i in range(cases):
        f, doc = docs[i % len(docs)]
        m = mutate(doc, rng)
        text = m if isinstance(m, str) else dump(m)
        t0 = time.perf_counter()
        try:
            run_case(text, os.path.dirname(f))
            stats["accepted"] += 1
        except NDSOError:
            stats["refused"] += 1
        except Exception as exc:  # noqa: BLE001 - a failure of the hardening: count and keep one example
            stats["failures"] += 1
            if len(stats["examples"]) < 10:
                stats["examples"].append((os.path.basename(f), text[:300], traceback.format_exc(limit=3)[-600:]))
            if verbose:
                print(f"FAIL {os.path.basename(f)}: {type(exc).__name__}: {exc}", file=sys.stderr)
        dt = time.perf_counter() - t0
        if dt > timeout:
            stats["slow"] += 1
            stats["failures"] += 1
        stats["cases"] += 1
    return stats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds a case may take")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    s = fuzz(args.cases, args.seed, args.timeout, args.verbose)
    print(f"{s['cases']} cases over {len(shipped_files())} files in {time.perf_counter() - t0:.0f} s: "
          f"{s['failures']} failures ({s['slow']} slow), {s['refused']} refused with an NDSOError, "
          f"{s['accepted']} accepted")  # fmt: skip
    for name, text, tb in s["examples"]:
        print(f"--- {name}\n{text}\n{tb}")
    return 1 if s["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
