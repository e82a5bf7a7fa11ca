"""Mutation testing of the core in one process: mutmut 2's mutants, each run against the fast tests of its module.

    python bench/mutation_run.py --out results.json MODULE [MODULE ...]     # in a copy of the tree (bench/mutation.sh)
    python bench/mutation_run.py --out after.json --only-survivors before.json MODULE ...

mutmut runs a new pytest process per mutant (about 30 s here, most of it importing JAX and compiling); this driver
imports JAX once and, for each mutant, writes the mutated module, drops the project's modules and the test modules
from `sys.modules` and calls `pytest.main` (`-x`: the first failure kills it), so a mutant costs its tests' own
compiles. The native verifier (`symrl._verify`) stays loaded. A mutant whose tests run past `--timeout` seconds
counts as killed by timeout. It mutates files in place: run it only in a copy of the tree, never the checkout.

Writes one JSON record per mutant: module, line number, the original and mutated line, and its status
(killed, survived, timeout).
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import signal
import sys
import time
from pathlib import Path

# module -> the fast tests that cover it (pytest arguments); files that do not exist are dropped
M, C = "tests/methods/test_methods.py", "tests/methods/test_core_values.py"
TESTS = {
    "symrl/methods/losses.py": [C, M, "-k",
                                "numpy or coupled_ratio or learning_rate or ppo_loss or ratio_is or batched_shapes"],
    "symrl/train/gae.py": [C, M, "-k", "gae or batched_shapes"],
    "symrl/train/ppo.py": [C, M, "-k", "learning_rate or ppo_loss or ratio_is or value_loss or sgd or optimizer"],
    "symrl/methods/sym.py": [C, M, "-k", "sym or marl"],
    "symrl/methods/emlp.py": [C, M, "-k", "emlp or symmetric_statistics"],
    "symrl/methods/aug.py": [C, M, "-k", "aug"],
    "symrl/methods/marl.py": [C, M, "-k", "marl or symmetric_statistics"],
    "symrl/methods/mirror.py": [C, M, "-k", "mirror or symmetric_statistics or network_shapes"],
    "symrl/methods/ppo.py": [C, M, "-k", "ppo or fused or symmetry_error or symmetric_statistics or network_shapes"],
    "symrl/symmetry/operators.py": ["tests/symmetry/test_symmetry.py", C, M, "-k",
                                    "not (mirror_loss_drives or policy_equivariance or critic_invariance or fused)"],
    "symrl/methods/networks.py": [C, M, "-k",  # the networks and the normaliser
        "numpy or normaliser or critic or fused or mean or network_shapes or declared or mlp or sampling"],
    "symrl/methods/base.py": [C, M, "-k",
                              "symmetry_error or fused or aug or equivariance or ppo_loss or defaults or declared"],
}
ORDER = list(TESTS)


class Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise Timeout()


def _purge():
    for name in list(sys.modules):
        top = name.split(".")[0]
        if (top == "symrl" and name != "symrl._verify") or top in ("conftest", "planted", "probe_inputs") \
                or top.startswith("test_") or top == "tests":
            del sys.modules[name]


def run_tests(args: list[str], timeout: float) -> str:
    import pytest

    _purge()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(int(timeout))
    try:
        rc = pytest.main(["-x", "-qq", "--tb=no", "--no-header", "-p", "no:cacheprovider", "-W", "ignore", *args])
    except Timeout:
        return "timeout"
    finally:
        signal.alarm(0)
    if rc == 0:
        return "survived"
    if rc in (1, 2, 3):  # a test failed, collection failed (the mutant breaks an import), an internal error
        return "killed"
    raise RuntimeError(f"pytest exited {rc} (no tests collected?) for {args}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", default=ORDER)
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=240.0)
    ap.add_argument("--only-survivors", help="a results file: run only the mutants that survived there")
    ap.add_argument("--budget", type=float, default=float("inf"), help="stop starting mutants after this many s")
    a = ap.parse_args()
    from mutmut import ALL, Context, list_mutations, mutate

    os.environ.setdefault("SYMRL_JAX_CACHE", os.path.abspath(".jaxcache"))
    keep = None
    if a.only_survivors:
        keep = {(r["module"], r["line_number"], r["index"]) for r in json.loads(Path(a.only_survivors).read_text())
                if r["status"] != "killed"}
    out = Path(a.out)
    results = json.loads(out.read_text()) if out.exists() else []
    done = {(r["module"], r["line_number"], r["index"]) for r in results}
    start = time.time()
    sys.path.insert(0, os.getcwd())
    for module in a.modules:
        tests = [t for t in TESTS[module] if not t.startswith("tests/") or Path(t.split("::")[0]).exists()]
        path = Path(module)
        source = path.read_text()
        if run_tests(tests, a.timeout) != "survived":
            raise SystemExit(f"{module}: the tests fail without a mutation")
        ids = list_mutations(Context(source=source, filename=module, mutation_id=ALL))
        for mid in ids:
            key = (module, mid.line_number + 1, mid.index)
            if key in done or (keep is not None and key not in keep):
                continue
            if time.time() - start > a.budget:
                print("budget spent", flush=True)
                break
            mutated, n = mutate(Context(source=source, filename=module, mutation_id=mid))
            if n != 1:
                continue
            new_line = next((line for line in difflib.ndiff(source.splitlines(), mutated.splitlines())
                             if line.startswith("+ ")), "+ ")[2:]
            t0 = time.time()
            try:
                path.write_text(mutated)
                status = run_tests(tests, a.timeout)
            finally:
                path.write_text(source)
            rec = dict(module=module, line_number=mid.line_number + 1, index=mid.index, line=mid.line.strip(),
                       mutated=new_line.strip(), status=status, seconds=round(time.time() - t0, 1))
            results.append(rec)
            out.write_text(json.dumps(results, indent=1))
            print(f"MUTANT {status:8s} {module}:{rec['line_number']} {rec['mutated']}", flush=True)
    _purge()


if __name__ == "__main__":
    main()
