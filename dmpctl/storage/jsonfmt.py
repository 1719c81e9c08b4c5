"""One entry as a JSON document that converts back bit for bit (docs/library-format.md, "JSON").

Floats are written as JSON numbers with Python's shortest round-trip repr
(``0.1`` reads back as exactly the same double in any correctly rounding
parser); non-finite values, which JSON lacks, are strings: ``"Infinity"``,
``"-Infinity"``, ``"NaN"`` (the standard quiet NaN, bits 0x7ff8000000000000)
and ``"NaN:<16 hex digits>"`` for any other NaN bit pattern.
"""

from __future__ import annotations

import json
import math
import struct
from typing import Any

import numpy as np

from dmpctl.core.caps import check_nesting
from dmpctl.errors import DataError
from dmpctl.storage.checks import array_size_problem
from dmpctl.storage.names import NAMESPACES, check_name, namespace_of
from dmpctl.storage.record import INT64_MAX, INT64_MIN, Record, check_index

JSON_FORMAT = "dmpctl-entry"
JSON_VERSION = 1
_QUIET_NAN = 0x7FF8000000000000


def _bad(reason: str) -> DataError:
    return DataError(f"not a dmpctl entry JSON document ({reason})")


def encode_float(x: float) -> float | str:
    """A JSON value for ``x``: the number itself, or a string for non-finite values."""
    if math.isfinite(x):
        return x
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    return "NaN" if bits == _QUIET_NAN else f"NaN:{bits:016x}"


def decode_float(v: Any, where: str) -> float:
    """Inverse of :func:`encode_float`."""
    if isinstance(v, bool):
        raise _bad(f"{where}: expected a number, got {json.dumps(v)}")
    if isinstance(v, int | float):
        return float(v)
    if v == "Infinity":
        return math.inf
    if v == "-Infinity":
        return -math.inf
    if v == "NaN":
        return struct.unpack("<d", struct.pack("<Q", _QUIET_NAN))[0]
    if isinstance(v, str) and v.startswith("NaN:") and len(v) == 20:
        try:
            x = struct.unpack("<d", struct.pack("<Q", int(v[4:], 16)))[0]
        except ValueError:
            x = 0.0
        if math.isnan(x):
            return x
    raise _bad(f"{where}: expected a number, got {json.dumps(v)}")


def _encode_value(value: Any) -> dict:
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        if value.dtype == np.float64:
            values = flat.tolist()
            if not np.isfinite(flat).all():
                values = [encode_float(x) for x in values]
        else:
            values = flat.tolist()
        return {
            "type": "array",
            "dtype": value.dtype.name,
            "shape": list(value.shape),
            "values": values,
        }
    if isinstance(value, bool):
        return {"type": "bool", "value": value}
    if isinstance(value, int):
        return {"type": "int", "value": value}
    if isinstance(value, float):
        return {"type": "float", "value": encode_float(value)}
    if isinstance(value, str):
        return {"type": "str", "value": value}
    return {"type": "str_tuple", "value": list(value)}


def _decode_value(item: Any, where: str) -> Any:
    if not isinstance(item, dict) or "type" not in item:
        raise _bad(f"{where}: expected an object with a 'type'")
    kind = item["type"]
    if kind == "array":
        return _decode_array(item, where)
    if "value" not in item:
        raise _bad(f"{where}: no 'value'")
    v = item["value"]
    if kind == "float":
        return decode_float(v, where)
    if kind == "int" and type(v) is int and INT64_MIN <= v <= INT64_MAX:
        return v
    if kind == "bool" and isinstance(v, bool):
        return v
    if kind == "str" and isinstance(v, str):
        return v
    if kind == "str_tuple" and isinstance(v, list) and all(isinstance(s, str) for s in v):
        return tuple(v)
    if kind in ("float", "int", "bool", "str", "str_tuple"):
        raise _bad(f"{where}: {json.dumps(v)[:40]} is not a valid {kind}")
    raise _bad(f"{where}: unknown type {kind!r}")


def _decode_array(item: dict, where: str) -> np.ndarray:
    dtype, shape, values = item.get("dtype"), item.get("shape"), item.get("values")
    if dtype not in ("float64", "int64"):
        raise _bad(f"{where}: unsupported dtype {dtype!r}")
    if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
        raise _bad(f"{where}: 'shape' must be a list of non-negative integers")
    problem = array_size_problem(tuple(shape))
    if problem is not None:  # before numpy allocates (or refuses with its own error)
        raise _bad(f"{where} has {problem}")
    if not isinstance(values, list) or len(values) != math.prod(shape):
        raise _bad(f"{where}: 'values' must be a list of {math.prod(shape)} numbers")
    if dtype == "int64":
        if not all(type(v) is int and INT64_MIN <= v <= INT64_MAX for v in values):
            raise _bad(f"{where}: int64 values must be 64-bit integers")
        return np.array(values, dtype=np.int64).reshape(shape)
    if all(type(v) is float for v in values):  # the fast path
        return np.array(values, dtype=np.float64).reshape(shape)
    out = np.empty(len(values), dtype=np.float64)
    for i, v in enumerate(values):
        out[i] = decode_float(v, f"{where}[{i}]")
    return out.reshape(shape)


def _render(value: Any, indent: str, expand: int, sort: bool = True) -> str:
    # Objects one member per line down to ``expand`` levels, everything deeper (a
    # data value, any list) on one line: readable and diffable, and a 50x7 weight
    # matrix is one line instead of 350.
    if isinstance(value, dict) and value and expand > 0:
        inner = indent + "  "
        members = [
            f"{inner}{json.dumps(k, ensure_ascii=False)}: {_render(v, inner, expand - 1, sort)}"
            for k, v in sorted(value.items())
        ]
        return "{\n" + ",\n".join(members) + "\n" + indent + "}"
    return json.dumps(value, sort_keys=sort, ensure_ascii=False, allow_nan=False)


def dumps_entry(namespace: str, name: str, record: Record, index: dict) -> str:
    """The JSON document of one entry (ends with a newline)."""
    doc = {
        "format": JSON_FORMAT,
        "format_version": JSON_VERSION,
        "namespace": namespace,
        "name": name,
        "kind": record.kind,
        "data": {k: _encode_value(v) for k, v in record.data.items()},
        "meta": dict(record.meta),
        "index": index,
    }
    depth = {"data": 1, "meta": 3, "index": 1}
    members = [
        f"  {json.dumps(k)}: {_render(v, '  ', depth.get(k, 0), k != 'data')}"
        for k, v in doc.items()
    ]
    return "{\n" + ",\n".join(members) + "\n}\n"


def loads_entry(text: str) -> tuple[str, Record, dict]:
    """Parse a document of :func:`dumps_entry`: ``(name, record, index)``.

    Nesting depth, array rank and array size are capped (:mod:`dmpctl.core.caps`)
    before anything is built from them: the parser recurses once per level.

    Raises
    ------
    DataError
        ``not a dmpctl entry JSON document (<reason>)``.
    """

    def no_constants(token: str) -> Any:
        raise _bad(f"bare {token} is not JSON")

    try:
        check_nesting(text, "lists and objects")
    except DataError as exc:
        raise _bad(str(exc)) from None
    try:
        doc = json.loads(text, parse_constant=no_constants)
    except json.JSONDecodeError as exc:
        raise _bad(f"invalid JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise _bad("the document is not a JSON object")
    if doc.get("format") != JSON_FORMAT:
        raise _bad(f"'format' is {doc.get('format')!r}, not {JSON_FORMAT!r}")
    if doc.get("format_version") != JSON_VERSION:
        raise DataError(
            f"entry JSON format version {doc.get('format_version')!r} is not supported "
            f"(this dmpctl reads version {JSON_VERSION})"
        )
    for field in ("name", "kind", "data", "meta"):
        if field not in doc:
            raise _bad(f"no {field!r} field")
    name = check_name(doc["name"], DataError)
    kind = doc["kind"]
    namespace = namespace_of(kind, DataError)
    if doc.get("namespace", namespace) != namespace or namespace not in NAMESPACES:
        raise _bad(f"kind {kind!r} does not belong in namespace {doc.get('namespace')!r}")
    if not isinstance(doc["data"], dict):
        raise _bad("'data' is not an object")
    data = {k: _decode_value(v, f"data.{k}") for k, v in doc["data"].items()}
    if not isinstance(doc["meta"], dict):
        raise _bad("'meta' is not an object")
    record = Record(kind, data, doc["meta"])
    index = check_index(doc.get("index", {}))
    return name, record, index
