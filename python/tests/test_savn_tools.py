"""navmem's SAVN-format data as SAVN's own tools read and write it: graphs through
networkx's node_link_data (both the older ``links`` key and the newer ``edges`` key),
features and target words through h5py, and SAVN's episode set-up, which takes a
shortest path to every object ``visible_object_map.json`` lists."""

import json
import os
import subprocess

import h5py
import networkx as nx
import numpy as np

from test_cli_equality import navmem_bin

# SAVN's living-room targets (navmem_task::targets): a dataset of living rooms only
# needs only their words.
LIVING_ROOM_TARGETS = ["Pillow", "Laptop", "Television", "GarbageCan", "Box", "Bowl"]


def run(cache_dir, *args, timeout=900):
    out = subprocess.run([navmem_bin(), *args], capture_output=True, text=True,
                         env={**os.environ, "NAVMEM_CACHE": cache_dir,
                              "HDF5_USE_FILE_LOCKING": "FALSE"}, timeout=timeout)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_a_dataset_made_by_savn_tools_trains_and_every_listed_object_has_a_path(
        cache_dir, tmp_path):
    data = tmp_path / "data"
    # One training and one validation living room, with the default encoder's features.
    run(cache_dir, "export", "--scenes", "FloorPlan201,FloorPlan221", "--features",
        "feats.hdf5", "--out", str(data))
    for i, scene in enumerate(["FloorPlan201_physics", "FloorPlan221_physics"]):
        folder = data / scene
        graph = nx.node_link_graph(json.loads((folder / "graph.json").read_text()),
                                   edges="links")
        visible = json.loads((folder / "visible_object_map.json").read_text())
        assert visible, scene
        start = next(iter(graph.nodes))
        for object_id, states in visible.items():
            # SAVN's shortest_path_to_target: a path from the start to one of the states.
            assert states, f"{scene}: {object_id} is listed with no state"
            lengths = [nx.shortest_path_length(graph, start, s) for s in states
                       if nx.has_path(graph, start, s)]
            assert lengths, f"{scene}: no path to {object_id}"
        # The graph written again as networkx writes it, with either key for the edges.
        key = "links" if i == 0 else "edges"
        (folder / "graph.json").write_text(json.dumps(nx.node_link_data(graph, edges=key)))
        # The features written again as h5py writes them (float32 (1, C, H, W) per key).
        with h5py.File(folder / "feats.hdf5", "r") as src, \
                h5py.File(folder / "resnet18_featuremap.hdf5", "w") as dst:
            for k in src.keys():
                dst.create_dataset(k, data=np.asarray(src[k], dtype=np.float32))
        os.remove(folder / "feats.hdf5")
    # SAVN's glove_map<D>d.hdf5 holding the living rooms' targets only.
    glove = tmp_path / "glove_map16d.hdf5"
    rng = np.random.default_rng(0)
    with h5py.File(glove, "w") as f:
        for name in LIVING_ROOM_TARGETS:
            f.create_dataset(name, data=rng.standard_normal(16).astype(np.float32))
    out = tmp_path / "run"
    summary = json.loads(run(cache_dir, "--dataset", str(data), "--glove", str(glove),
                             "train", "baseline", "--frames", "1600", "--checkpoint-every",
                             "1600", "--val-episodes", "2", "--json", "--out", str(out)))
    assert summary["summary"]["last_validation"]["figures"]["episodes"] == 2, summary
    assert "embed_dim = 16" in (out / "config.toml").read_text()
    # navmem reads the graphs it did not write: the same rooms' episodes come back.
    episodes = json.loads(run(cache_dir, "--dataset", str(data), "gen-episodes", "--split",
                              "val", "-o", str(tmp_path / "val.json")) and
                          (tmp_path / "val.json").read_text())
    assert episodes["episodes"] and all(e["scene"] == "FloorPlan221"
                                        for e in episodes["episodes"])
