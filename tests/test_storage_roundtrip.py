"""Records survive the library and its JSON export bit for bit and type for type."""

from __future__ import annotations

import json
import math
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from storage_helpers import sample_record

from dmpctl.errors import DataError, UsageError
from dmpctl.storage import NAME_RULE, Library, Record, check_name
from dmpctl.storage.names import RESERVED_KEYS
from dmpctl.storage.record import INT64_MAX, INT64_MIN

# -- strategies ------------------------------------------------------------------------

# Every float64 bit pattern: NaN payloads, -0.0, subnormals, infinities.
any_float = st.integers(0, 2**64 - 1).map(lambda b: struct.unpack("<d", struct.pack("<Q", b))[0])
floats = st.one_of(st.floats(), any_float)
text = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12
)
shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)
int_arrays = hnp.arrays(np.int64, shapes, elements=st.integers(INT64_MIN, INT64_MAX))
float_arrays = int_arrays.map(lambda a: a.view(np.float64))
values = st.one_of(
    floats,
    st.integers(INT64_MIN, INT64_MAX),
    st.booleans(),
    text,
    st.lists(text, max_size=4).map(tuple),
    int_arrays,
    float_arrays,
)
keys = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True).filter(
    lambda k: k not in RESERVED_KEYS
)
json_leaf = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(allow_nan=False,
    allow_infinity=False), text,
)  # fmt: skip
json_values = st.recursive(
    json_leaf,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(text, inner, max_size=3),
    max_leaves=8,
)
records = st.builds(
    Record,
    kind=st.sampled_from(["discrete", "rhythmic", "cartesian", "task"]),
    data=st.dictionaries(keys, values, max_size=8),
    meta=st.dictionaries(text, json_values, max_size=4),
)


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def assert_identical(a: Record, b: Record) -> None:
    """Field by field, so a failure says which value differs."""
    assert a.kind == b.kind
    assert set(a.data) == set(b.data)
    for key, x in a.data.items():
        y = b.data[key]
        assert type(x) is type(y), key
        if isinstance(x, np.ndarray):
            assert (x.dtype, x.shape) == (y.dtype, y.shape), key
            assert x.tobytes() == y.tobytes(), key
        elif isinstance(x, float):
            assert bits(x) == bits(y), key
        else:
            assert x == y, key
    assert json.dumps(dict(a.meta), sort_keys=True) == json.dumps(dict(b.meta), sort_keys=True)
    assert a == b


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(st.dictionaries(st.from_regex(r"[a-z][a-z0-9_.-]{0,10}", fullmatch=True), records,
                       min_size=1, max_size=3))  # fmt: skip
def test_random_records_round_trip_bit_for_bit(batch: dict[str, Record]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        lib = Library(Path(tmp) / "lib.h5")
        lib.put_many(batch)
        for name, record in batch.items():
            assert_identical(lib.get(name, namespace=record.namespace), record)


@SETTINGS
@given(records)
def test_random_records_round_trip_through_json(record: Record) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        lib = Library(Path(tmp) / "a.h5")
        lib.put("x", record)
        text = lib.export_json("x", namespace=record.namespace)

        def refuse(token: str) -> None:
            raise AssertionError(f"non-standard JSON token {token}")

        json.loads(text, parse_constant=refuse)  # standard JSON, no NaN/Infinity tokens
        other = Library(Path(tmp) / "b.h5")
        assert other.import_json(text) == "x"
        assert_identical(other.get("x", namespace=record.namespace), record)
        assert other.export_json("x", namespace=record.namespace) == text


def test_sample_record_round_trip_and_types(tmp_path: Path) -> None:
    record = sample_record(3)
    lib = Library(tmp_path / "lib.h5")
    lib.put("reach", record)
    got = lib.get("reach")
    assert_identical(got, record)
    assert type(got.data["K"]) is float and type(got.data["names"]) is tuple
    assert got.data["weights"].dtype == np.float64 and got.data["weights"].shape == (50, 7)


def test_edge_values(tmp_path: Path) -> None:
    snan = struct.unpack("<d", struct.pack("<Q", 0x7FF0000000000001))[0]
    record = Record(
        "discrete",
        {
            "neg_zero": -0.0,
            "snan": snan,
            "neg_nan": -math.nan,
            "inf": -math.inf,
            "tiny": 5e-324,
            "big": INT64_MAX,
            "small": INT64_MIN,
            "yes": True,
            "no": False,
            "empty_str": "",
            "unicode": "ångström µ 日本",
            "empty_tuple": (),
            "blank": ("", "a"),
            "scalar_array": np.array(1.5),
            "empty": np.zeros((0, 7)),
            "ints": np.arange(5),
            "empty_ints": np.zeros((3, 0), dtype=np.int64),
            "nan_array": np.array([math.nan, -math.nan, snan, math.inf, -0.0]),
        },  # fmt: skip
        {"note": "edge values", "nested": {"x": [1, 2.5, None, True]}},
    )
    lib = Library(tmp_path / "lib.h5")
    lib.put("edge", record)
    assert_identical(lib.get("edge"), record)
    other = Library(tmp_path / "other.h5")
    other.import_json(lib.export_json("edge"), name="edge2")
    assert_identical(other.get("edge2"), record)


def test_json_document_shape(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("reach", sample_record(1))
    doc = json.loads(lib.export_json("reach"))
    assert doc["format"] == "dmpctl-entry" and doc["format_version"] == 1
    assert (doc["namespace"], doc["name"], doc["kind"]) == ("primitives", "reach", "discrete")
    assert doc["data"]["K"] == {"type": "float", "value": 156.25}
    assert doc["data"]["names"]["type"] == "str_tuple"
    weights = doc["data"]["weights"]
    assert (weights["dtype"], weights["shape"], len(weights["values"])) == ("float64", [50, 7], 350)
    assert doc["index"]["n_kernels"] == 50
    nan = Record("discrete", {"v": np.array([math.nan, math.inf])}, {})
    lib.put("nan", nan)
    assert json.loads(lib.export_json("nan"))["data"]["v"]["values"] == ["NaN", "Infinity"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1]", "not a dmpctl entry JSON document (the document is not a JSON object)"),
        ("{", "not a dmpctl entry JSON document (invalid JSON: Expecting property name "
              "enclosed in double quotes: line 1 column 2 (char 1))"),
        ('{"format": "x"}', "not a dmpctl entry JSON document ('format' is 'x', not "
                            "'dmpctl-entry')"),
        ('{"format": "dmpctl-entry", "format_version": 7}',
         "entry JSON format version 7 is not supported (this dmpctl reads version 1)"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete",'
         ' "data": {}}', "not a dmpctl entry JSON document (no 'meta' field)"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a/b", "kind": "discrete",'
         ' "data": {}, "meta": {}}', f"invalid name 'a/b': {NAME_RULE}"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete",'
         ' "data": {"K": {"type": "float", "value": "1.5"}}, "meta": {}}',
         'not a dmpctl entry JSON document (data.K: expected a number, got "1.5")'),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete",'
         ' "data": {"w": {"type": "array", "dtype": "float64", "shape": [2], "values": [1.0]}},'
         ' "meta": {}}',
         "not a dmpctl entry JSON document (data.w: 'values' must be a list of 2 numbers)"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete",'
         ' "data": {"K": {"type": "float", "value": NaN}}, "meta": {}}',
         "not a dmpctl entry JSON document (bare NaN is not JSON)"),
    ],
)  # fmt: skip
def test_import_json_refusals(tmp_path: Path, text: str, message: str) -> None:
    lib = Library(tmp_path / "lib.h5")
    with pytest.raises(DataError) as info:
        lib.import_json(text)
    assert str(info.value) == message
    assert not lib.path.exists()


@pytest.mark.parametrize(
    "name", ["a", "reach", "Reach-2.v1", "_x", "-x", "0", "a..b", "x" * 128, "a.", "A_b-C.d"]
)
def test_names_accepted(tmp_path: Path, name: str) -> None:
    assert check_name(name) == name
    lib = Library(tmp_path / "lib.h5")
    lib.put(name, sample_record(0))
    assert lib.names() == [name] and lib.exists(name)


@pytest.mark.parametrize(
    ("name", "shown"),
    [
        ("", "''"), (".hidden", "'.hidden'"), ("..", "'..'"), ("a/b", "'a/b'"),
        ("a b", "'a b'"), ("é", "'é'"), ("a\x00", "'a\\x00'"), ("a\n", "'a\\n'"),
        ("x" * 129, "'xxxxxxxxxxxxxxxxxxxx'... (129 characters)"), (5, "5 (int)"),
        (None, "None (NoneType)"),
    ],
)  # fmt: skip
def test_names_refused(tmp_path: Path, name: object, shown: str) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("ok", sample_record(0))
    before = lib.path.read_bytes()
    for call in (
        lambda: lib.put(name, sample_record(0)),  # type: ignore[arg-type]
        lambda: lib.get(name),  # type: ignore[arg-type]
        lambda: lib.rename("ok", name),  # type: ignore[arg-type]
    ):
        with pytest.raises(UsageError) as info:
            call()
        assert str(info.value) == f"invalid name {shown}: {NAME_RULE}"
    assert lib.path.read_bytes() == before


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"w": np.zeros(3, dtype=np.float32)},
         "data 'w': unsupported array dtype <f4 (use float64 or int64)"),
        ({"w": np.zeros(3, dtype=">f8")},
         "data 'w': unsupported array dtype >f8 (use float64 or int64)"),
        ({"n": np.int64(3)}, "data 'n': unsupported value type int64 (use float, int, bool, "
                             "str, tuple of str, or a float64/int64 numpy array)"),
        ({"n": [1.0]}, "data 'n': unsupported value type list (use float, int, bool, str, "
                       "tuple of str, or a float64/int64 numpy array)"),
        ({"n": 2**63}, "data 'n': int 9223372036854775808 does not fit in 64 bits"),
        ({"s": "a\x00b"}, "data 's': strings cannot contain NUL characters"),
        ({"s": ("a", 1)}, "data 's': a tuple must hold only str"),
        ({"kind": 1.0}, "invalid data key 'kind': reserved by the library format"),
        ({"a-b": 1.0}, "invalid data key 'a-b': keys are 1-64 letters, digits and '_', "
                       "not starting with a digit"),
    ],
)  # fmt: skip
def test_record_refuses_unsupported_values(data: dict, message: str) -> None:
    with pytest.raises(DataError) as info:
        Record("discrete", data, {})
    assert str(info.value) == message


def test_record_refusals_of_kind_and_meta() -> None:
    with pytest.raises(DataError, match=r"^unknown kind 'dmp' \(known kinds: cartesian, "
                                        r"discrete, parameterized, rhythmic, task\)$"):  # fmt: skip
        Record("dmp", {}, {})
    with pytest.raises(DataError, match=r"^meta\.fit\.rmse: nan is not allowed"):
        Record("discrete", {}, {"fit": {"rmse": math.nan}})
    with pytest.raises(DataError, match=r"^meta: keys must be str, not int \(1\)$"):
        Record("discrete", {}, {1: "x"})


def test_numpy_float_scalar_becomes_float() -> None:
    record = Record("discrete", {"K": np.float64(2.5), "s": np.str_("x")}, {})
    assert type(record.data["K"]) is float and type(record.data["s"]) is str


def test_large_values(tmp_path: Path) -> None:
    """Attributes too big for an object header (> 64 KiB) and big arrays still round-trip."""
    record = Record(
        "discrete",
        {
            "text": "ä" * 70_000,
            "many": tuple(f"n{i}" for i in range(20_000)),
            "big": np.arange(100_000, dtype=np.float64),
        },  # fmt: skip
        {"sources": [{"path": f"f{i}.csv", "sha256": "0" * 64} for i in range(2_000)]},
    )
    lib = Library(tmp_path / "lib.h5")
    lib.put("big", record)
    assert_identical(lib.get("big"), record)
