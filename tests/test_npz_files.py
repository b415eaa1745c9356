"""The npz files amarlc writes (checkpoints, tables, worlds): `output.write_npz` streams the arrays into the file
and must give, byte for byte, what np.save's bytes put into a zip by zipfile's own `writestr` give (the way
`npz_bytes` built them before, in memory), written whole or not at all."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

from amarlc import output
from amarlc.output import npz_bytes, write_npz


def _reference(arrays: dict, compress: bool = True, level: int | None = None) -> bytes:
    """np.save's bytes of every array, each put whole into the zip by `writestr`, fixed timestamps."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=method) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            data = io.BytesIO()
            np.lib.format.write_array(data, np.asarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, data.getvalue(), compresslevel=level if compress else None)
    return buf.getvalue()


def _arrays(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    q = rng.random((int(rng.integers(0, 3000)), int(rng.integers(1, 30))))
    q[rng.random(q.shape) < 0.7] = 0.0  # a learner's table: mostly zeros
    return {
        "Q": q, "state_key": rng.integers(0, 2 ** 62, len(q)), "row": rng.permutation(len(q)),
        "episode": np.array(int(rng.integers(0, 10 ** 6))), "metrics": rng.integers(0, 200, (500, 12)).astype(float),
        "fortran": np.asfortranarray(rng.random((4, 5))), "strided": rng.random((6, 8))[:, ::3],
        "flags": rng.random(9) < 0.5, "empty": np.zeros((0, 3)), "big_endian": np.arange(7, dtype=">i4"),
        "text": np.array(["ab", "c"]), "small": rng.integers(0, 5, (40, 25)).astype(np.int8),
    }


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("compress, level", [(True, None), (True, 1), (True, 9), (False, None)])
def test_the_streamed_npz_is_the_one_writestr_builds(tmp_path, seed, compress, level):
    arrays = _arrays(seed)
    path = tmp_path / "x.npz"
    write_npz(path, arrays, compress, level)
    expected = _reference(arrays, compress, level)
    assert path.read_bytes() == expected == npz_bytes(arrays, compress, level)
    with np.load(path) as z:
        assert sorted(z.files) == sorted(arrays)
        for k, a in arrays.items():
            assert z[k].dtype == a.dtype and z[k].shape == a.shape and np.array_equal(z[k], a), k


def test_a_large_entry_takes_zip64_fields_as_writestr_gives_them(tmp_path, monkeypatch):
    """Past zipfile's zip64 limit (lowered here, so that the test stays small) the streamed entry decides its
    zip64 fields from the size known before it opens, as writestr does."""
    monkeypatch.setattr(zipfile, "ZIP64_LIMIT", 1 << 12)
    arrays = {"Q": np.arange(4000, dtype=float), "row": np.arange(10)}
    for compress in (True, False):
        write_npz(tmp_path / "x.npz", arrays, compress, 1)
        assert (tmp_path / "x.npz").read_bytes() == _reference(arrays, compress, 1)


def test_a_write_killed_halfway_leaves_the_previous_file(tmp_path, monkeypatch):
    """Killed while an array streams in, the file is the previous one, and no temporary is left."""
    path = tmp_path / "seed-0.npz"
    write_npz(path, {"Q": np.ones((50, 4))}, False)
    before = path.read_bytes()

    class Killed(Exception):
        pass

    calls = []
    real = output._npy_header

    def header(a):
        calls.append(a.shape)
        if len(calls) == 2:
            raise Killed
        return real(a)

    monkeypatch.setattr(output, "_npy_header", header)
    with pytest.raises(Killed):
        write_npz(path, {"Q": np.zeros((60, 4)), "row": np.arange(60)}, False)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["seed-0.npz"]
