"""jamrheo.io.write_csv: the one CSV writer of the package's tables and the results folders' scripts."""

import csv

import numpy as np
import pytest

from jamrheo import io


def read(path):
    with path.open(newline="") as handle:
        return list(csv.reader(handle))


def test_the_header_is_every_key_in_the_order_first_seen_and_a_missing_cell_is_empty(tmp_path):
    target = tmp_path / "table.csv"
    io.write_csv(target, [{"phi": 0.64, "rate": 1e-3}, {"phi": 0.65, "n": 500}])
    assert read(target) == [["phi", "rate", "n"], ["0.64", "0.001", ""], ["0.65", "", "500"]]


def test_given_columns_set_the_order_and_an_unknown_key_is_refused_leaving_the_old_file(tmp_path):
    target = tmp_path / "table.csv"
    io.write_csv(target, [{"a": 1, "b": 2}], columns=("b", "a"))
    assert read(target) == [["b", "a"], ["2", "1"]]
    before = target.read_bytes()
    with pytest.raises(ValueError):
        io.write_csv(target, [{"a": 1, "c": 3}], columns=("a", "b"))
    assert target.read_bytes() == before
    assert [path.name for path in tmp_path.iterdir()] == ["table.csv"]  # no temporary file left behind


def test_float_format_applies_to_floats_only_and_the_default_round_trips(tmp_path):
    value = 0.1 + 0.2  # 0.30000000000000004: a repr round trip keeps all 17 digits
    target = tmp_path / "table.csv"
    io.write_csv(target, [{"x": value, "y": np.float64(2.0 / 3.0), "n": 7, "flag": True, "name": "hertz"}])
    row = read(target)[1]
    assert float(row[0]) == value and float(row[1]) == 2.0 / 3.0
    io.write_csv(target, [{"x": value, "y": np.float64(2.0 / 3.0), "n": 7, "flag": True, "name": "hertz"}],
                 float_format=".4g")
    assert read(target)[1] == ["0.3", "0.6667", "7", "True", "hertz"]
