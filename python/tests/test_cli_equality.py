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


def test_pose_memory_agent_figures_equal_the_cli(cache_dir):
    """The pose-aware memory agent (odometry poses, S_o's evidence, the control searching
    where the memory is not trusted): the same figures from Python and the command."""
    cli = cli_eval(cache_dir, "--agent", "pose-memory", "--split", "test", "--sample", "12",
                   "--alone")
    py = navmem.evaluate("pose-memory", split="test", sample=12, alone=True,
                         cache_dir=cache_dir)
    assert py == cli
    assert py["agent"] == "pose-memory" and py["overall"]["episodes"] == 12


def test_control_figures_equal_the_cli_and_differ_from_the_baseline(cache_dir):
    """The equal-budget no-memory control is its own agent (weights/baseline_control)."""
    cli = cli_eval(cache_dir, "--agent", "control", "--split", "val", "--sample", "30")
    py = navmem.evaluate("control", split="val", sample=30, cache_dir=cache_dir)
    assert py == cli and py["agent"] == "control"
    base = navmem.evaluate("baseline", split="val", sample=30, cache_dir=cache_dir)
    assert base["overall"] != py["overall"]


def test_baseline_figures_equal_the_cli(cache_dir):
    cli = cli_eval(cache_dir, "--agent", "baseline", "--split", "val", "--sample", "30")
    assert navmem.evaluate("baseline", split="val", sample=30, cache_dir=cache_dir) == cli


def test_evaluate_on_a_dataset_equals_the_cli_and_the_builtin_path(cache_dir, tmp_path):
    """A built-in room exported in SAVN's layout with its features (`navmem export
    --features`): navmem.evaluate(dataset=...) gives `navmem eval --dataset`'s figures,
    and those of the built-in rooms."""
    root = os.path.join(os.path.dirname(__file__), "..", "..")
    with open(os.path.join(root, "episodes", "test.json")) as f:
        shipped = json.load(f)
    eps = [e for e in shipped["episodes"] if e["scene"] == "FloorPlan26"][:6]
    episodes = tmp_path / "episodes.json"
    episodes.write_text(json.dumps({**shipped, "episodes": eps}))
    data = tmp_path / "data"
    out = subprocess.run([navmem_bin(), "export", "--scenes", "FloorPlan26", "--features",
                          "feats.hdf5", "--out", str(data)], capture_output=True, text=True,
                         env={**os.environ, "NAVMEM_CACHE": cache_dir}, timeout=900)
    assert out.returncode == 0, out.stderr
    kw = dict(split="test", episodes=str(episodes), seeds=2, alone=True, cache_dir=cache_dir)
    py = navmem.evaluate("baseline", dataset=str(data), features="feats.hdf5", **kw)
    assert py["overall"]["episodes"] == 6
    assert py == cli_eval(cache_dir, "--agent", "baseline", "--split", "test", "--episodes",
                          str(episodes), "--seeds", "2", "--alone", "--dataset", str(data),
                          "--features", "feats.hdf5")
    assert py == navmem.evaluate("baseline", **kw)
    with pytest.raises(ValueError, match="nope.hdf5"):
        navmem.evaluate("baseline", dataset=str(data), features="nope.hdf5", **kw)
