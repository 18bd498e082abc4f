"""Data files written in pieces (`io.DataWriter`): the same file as `write_data`, and nothing
left behind by a writer that does not finish."""

import numpy as np
import pytest

from jaxosc import load_data
from jaxosc.io import DataWriter, Outputs, write_data

ARRAYS = {
    "omega": np.linspace(1.0, 1.2, 301),
    "maxima": np.random.default_rng(0).normal(size=(301, 8)),
    "status": np.arange(301, dtype=np.int32) % 3,
}
MORE = {"cxa_amplitude": np.array([0.1, np.nan, 0.3]), "cxa_stable": np.array([True, False, True])}
META = {"command": "test", "params": {"m1": 1.0}, "elapsed_s": 1.5}


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        assert a[k].dtype == b[k].dtype


def test_pieces_make_the_file_write_data_makes(tmp_path):
    write_data(tmp_path / "whole.npz", {**ARRAYS, **MORE}, META)
    writer = DataWriter(tmp_path / "pieces.npz")
    writer.add(ARRAYS)
    writer.add(MORE)
    assert not (tmp_path / "pieces.npz").exists()  # in place only once closed
    writer.close(META)
    whole, whole_meta = load_data(tmp_path / "whole.npz")
    pieces, pieces_meta = load_data(tmp_path / "pieces.npz")
    # both against what was written (write_data goes through the same writer)
    _same(whole, {**ARRAYS, **MORE})
    _same(pieces, {**ARRAYS, **MORE})
    assert whole_meta == pieces_meta and pieces_meta["params"] == {"m1": 1.0}
    assert {k: pieces_meta[k] for k in META} == META and "environment" in pieces_meta
    with np.load(tmp_path / "pieces.npz") as plain:  # NumPy's own reader, one entry a name
        assert sorted(plain.files) == sorted([*ARRAYS, *MORE, "metadata"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pieces.npz", "whole.npz"]
    assert pieces.keys() == {*ARRAYS, *MORE}
    with pytest.raises(ValueError, match="already closed"):
        writer.add(MORE)
    twice = DataWriter(tmp_path / "twice.npz")
    twice.add(ARRAYS)
    with pytest.raises(ValueError, match="already holds omega"):
        twice.add({"omega": np.zeros(3)})  # refused before anything is written
    twice.add(MORE)
    twice.close(META)
    _same(load_data(tmp_path / "twice.npz")[0], {**ARRAYS, **MORE})
    with pytest.raises(ValueError, match="already holds metadata"):
        write_data(tmp_path / "meta.npz", {"metadata": np.zeros(1)}, META)
    assert not (tmp_path / "meta.npz").exists()


def test_unfinished_writer_leaves_the_previous_file(tmp_path):
    target = tmp_path / "data.npz"
    write_data(target, MORE, META)
    with DataWriter(target) as writer:  # left without close: given up
        writer.add(ARRAYS)
    writer = DataWriter(target)
    writer.add(ARRAYS)
    writer.abort()
    with pytest.raises(ValueError, match="Object arrays"):
        DataWriter(target).add({"bad": np.array([object()])})  # an error gives the file up
    assert [p.name for p in tmp_path.iterdir()] == ["data.npz"]
    _same(load_data(target)[0], MORE)


def test_discarded_outputs_remove_a_file_still_being_written(tmp_path):
    outputs = Outputs()
    writer = DataWriter(tmp_path / "data.npz", outputs=outputs)
    writer.add(ARRAYS)
    assert len(list(tmp_path.iterdir())) == 1  # the partial file
    outputs.discard()  # the command ended (an error, Ctrl-C) before the writer finished
    assert list(tmp_path.iterdir()) == []
    done = DataWriter(tmp_path / "data.npz", outputs=outputs)
    done.add(ARRAYS)
    done.close(META)
    assert outputs.pending == [tmp_path / "data.npz"] and not (tmp_path / "data.npz").exists()
    outputs.commit()
    _same(load_data(tmp_path / "data.npz")[0], ARRAYS)
