"""metrics.csv as numpy assembles it (`run.metrics_csv`) against the plain writer it replaced: one `_fmt`
call per value, a row at a time (the reference below), over generated metrics."""

import csv
import io

import numpy as np
import pytest

from amarlc.experiments import run


def reference_csv(seeds, m, cols) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["seed", "episode", *cols])
    for si, s in enumerate(seeds):
        for e in range(m.shape[1]):
            buf.write(",".join([str(s), str(e), *(run._fmt(x) for x in m[si, e].tolist())]) + "\n")
    return buf.getvalue().encode()


def generated(rng, seeds: int, episodes: int, columns: int) -> np.ndarray:
    m = np.empty((seeds, episodes, columns))
    for c in range(columns):
        kind = c % 6
        if kind == 0:  # counts (steps, time)
            m[:, :, c] = rng.integers(0, 300, (seeds, episodes))
        elif kind == 1:  # flags, 0/1
            m[:, :, c] = rng.integers(0, 2, (seeds, episodes))
        elif kind == 2:  # a learned policy's few battery values
            m[:, :, c] = rng.choice(rng.normal(100, 30, 7), (seeds, episodes))
        elif kind == 3:  # rewards of every size
            m[:, :, c] = rng.normal(size=(seeds, episodes)) * 10.0 ** rng.integers(-9, 14, (seeds, episodes))
        elif kind == 4:  # whole numbers far apart, negative too
            m[:, :, c] = rng.integers(-2 ** 40, 2 ** 40, (seeds, episodes))
        else:  # whole and fractional mixed
            m[:, :, c] = rng.integers(-5, 5, (seeds, episodes)) / rng.choice([1, 2, 3], (seeds, episodes))
    return m


@pytest.mark.parametrize("episodes", [1, 9, 10, 11, 100, 1001, 70_000])
def test_metrics_csv_is_the_plain_writers_byte_for_byte(episodes):
    rng = np.random.default_rng(episodes)
    m = generated(rng, 2, episodes, 12)
    cols = ["steps", "time", "battery", "risk", "goals", "complete", "violated", "depleted", "damaged", "reward",
            "battery_r1", "battery_r2"]
    assert run.metrics_csv([3, 17], m, cols) == reference_csv([3, 17], m, cols)


def test_metrics_csv_writes_odd_values_as_the_plain_writer():
    m = np.array([[[np.nan, np.inf, -np.inf, -0.0, 2.0 ** 60, -(2.0 ** 53), 1e-300, 123456789.0, 0.5, -7.0]]]).T
    m = m.reshape(1, 10, 1)
    assert run.metrics_csv([0], m, ["x"]) == reference_csv([0], m, ["x"])
    empty = np.zeros((1, 0, 2))
    assert run.metrics_csv([0], empty, ["a", "b"]) == reference_csv([0], empty, ["a", "b"]) == b"seed,episode,a,b\n"


def test_a_runs_files_are_the_same_whether_finish_reads_the_metrics_back_or_not(tmp_path, monkeypatch):
    from amarlc.experiments import report
    from amarlc.marl.config import TrainConfig

    monkeypatch.setattr(report, "curves_picture", lambda *a, **k: b"")  # no test here compares the picture

    setup = run.set_up("examples/map-b/mission.req", None, "none")
    folder = tmp_path / "run"
    run.start(folder, setup, "iql", TrainConfig(episodes=300), [0, 1], False)
    trained = {s: run.train_seed(folder, s) for s in (0, 1)}
    run.finish(folder, trained)
    in_memory = {f: (folder / f).read_bytes() for f in ("metrics.csv", "summary.json")}
    run.finish(folder)  # read back from tables/seed-K.npz
    assert in_memory == {f: (folder / f).read_bytes() for f in ("metrics.csv", "summary.json")}
    assert in_memory["metrics.csv"] == reference_csv(*run.load_metrics(folder))


@pytest.mark.parametrize("seeds", [[0], [12345, -7, 3]])
def test_metrics_csv_rows_of_any_seed_and_width_are_the_plain_writers(seeds):
    """The compiled assembly (`csv_rows`) with seeds of several digits or negative, one column (its texts end the
    row), a column of one value, and episode numbers across the digits' boundaries (9 -> 10, 99 -> 100, ...)."""
    rng = np.random.default_rng(len(seeds))
    for columns in (1, 3):
        m = generated(rng, len(seeds), 1002, columns)
        m[:, :, -1] = 42.0 if columns == 3 else m[:, :, -1]
        cols = [f"c{k}" for k in range(columns)]
        assert run.metrics_csv(seeds, m, cols) == reference_csv(seeds, m, cols)


def test_columns_of_whole_numbers_printed_by_the_compiled_loop_are_the_plain_writers():
    """`csv_rows` prints a column of whole numbers itself (`run._whole`: finite, under 2^53 in size) and copies the
    texts of the others: columns at and past the boundary (2^53 - 1 printed, 2^53 and up formatted), negative
    numbers and -0.0, a whole column beside one with a fraction, a column that is whole but for one value, and every
    column whole; each column's widest text sizes the output."""
    big = 2.0 ** 53
    m = np.array([[[big - 1, -(big - 1), big, -0.0, 0.5, 7.0, -3.0],
                   [0.0, 123456789012.0, 1.0, -0.0, 2.0, 7.0, -10.0],
                   [-1.0, 5.0, -big, 0.0, -4.0, 7.25, -200.0]]])
    cols = [f"c{k}" for k in range(m.shape[2])]
    assert [run._whole(m[0, :, c]) for c in range(m.shape[2])] == [True, True, False, True, False, False, True]
    assert run.metrics_csv([5], m, cols) == reference_csv([5], m, cols)
    whole = np.array([[[3.0, -12.0], [1e15, 0.0], [-99999.0, -0.0]]])
    assert run.metrics_csv([0, 1], np.concatenate([whole, whole[:, ::-1]]), ["a", "b"]) == \
        reference_csv([0, 1], np.concatenate([whole, whole[:, ::-1]]), ["a", "b"])


@pytest.mark.parametrize("distinct", [1, 3, 127, 128, 129, 5000, 70_000])
def test_distinct_values_numbers_each_rows_bits_by_their_first_row(distinct):
    """`csv_rows.distinct_values` against a dict of the bits: the first row of each distinct value in the order met
    and each row's number among them, across the table's doublings (it starts at 256 slots, half of them usable),
    with 0.0 and -0.0 and NaNs of two payloads told apart by their bits."""
    from amarlc.experiments.csv_rows import distinct_values

    rng = np.random.default_rng(distinct)
    pool = rng.normal(size=distinct) * 10.0 ** rng.integers(-5, 5, distinct)
    pool[: min(4, distinct)] = [0.0, -0.0, np.nan, np.frombuffer(np.int64(0x7FF8000000000001).tobytes())[0]][
        : min(4, distinct)]
    values = pool[rng.integers(0, distinct, 3 * distinct + 50)]
    first, where = distinct_values(values)
    seen: dict[int, int] = {}
    expected_first, expected_where = [], []
    for i, b in enumerate(values.view(np.int64).tolist()):
        if b not in seen:
            seen[b] = len(seen)
            expected_first.append(i)
        expected_where.append(seen[b])
    assert first.tolist() == expected_first and where.tolist() == expected_where
