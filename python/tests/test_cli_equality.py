"""navmem.evaluate gives the figures the `navmem` command prints (tools/test.sh points
NAVMEM_BIN at the binary cargo test built; elsewhere the `navmem` on PATH is used)."""

import json
import os
import shutil
import subprocess

import pytest

import navmem


def navmem_bin():
    path = os.environ.get("NAVMEM_BIN") or shutil.which("navmem")
    if not path:
        pytest.skip("no navmem binary: set NAVMEM_BIN (tools/test.sh does)")
    return path


def cli_eval(cache_dir, *args):
    out = subprocess.run([navmem_bin(), "eval", *args, "--json"], capture_output=True,
                         text=True, env={**os.environ, "NAVMEM_CACHE": cache_dir}, timeout=900)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_memory_agent_figures_equal_the_cli(cache_dir):
    cli = cli_eval(cache_dir, "--agent", "memory", "--split", "test", "--sample", "16",
                   "--seeds", "2")
    py = navmem.evaluate("memory", split="test", sample=16, seeds=2, cache_dir=cache_dir)
    assert py == cli
    assert set(py["compared"]) == {"baseline", "random"}


def test_baseline_figures_equal_the_cli(cache_dir):
    cli = cli_eval(cache_dir, "--agent", "baseline", "--split", "val", "--sample", "30")
    assert navmem.evaluate("baseline", split="val", sample=30, cache_dir=cache_dir) == cli
