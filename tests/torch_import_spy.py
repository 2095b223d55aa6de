"""The OpenMP wait policy a module leaves in place when it first imports torch, seen from a fresh interpreter."""

import os
import subprocess
import sys
from pathlib import Path

import srtd_torchrl.threads as threads_module

ROOT = Path(__file__).resolve().parents[1]
# Report OMP_WAIT_POLICY at the moment anything first imports torch, then stop.
SPY = """
import importlib, os, sys
class Spy:
    def find_spec(self, name, path=None, target=None):
        if name == "torch":
            print("at torch import:", os.environ.get("OMP_WAIT_POLICY"), flush=True)
            os._exit(0)
sys.path[:0] = sys.argv[2:]
sys.meta_path.insert(0, Spy())
importlib.import_module(sys.argv[1])
print("torch never imported", flush=True)
"""


def run_without_a_policy(code: str, *args: str, **env: str) -> subprocess.CompletedProcess:
    """Run ``python -c code *args`` in a fresh interpreter with the user's policy variables cleared and ``env`` set;
    it must succeed."""
    clean = {k: v for k, v in os.environ.items() if k not in threads_module.POLICY_VARIABLES}
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120,
                          env=clean | env, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def policy_at_torch_import(module: str, *, path: Path | None = None, **env: str) -> str:
    """``"at torch import: <policy>"`` for importing ``module`` (from ``path`` if given) with the user's policy
    variables cleared and ``env`` set."""
    done = run_without_a_policy(SPY, module, *([str(path)] if path else []), **env)
    return done.stdout.strip().splitlines()[-1]
