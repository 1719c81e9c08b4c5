"""Folder libraries at fleet size: the listing as columns, name ranges in the manifest
(docs/library-format.md, "The listing as columns", "Name ranges")."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_helpers import REPO, run
from storage_helpers import sample_record

from dmpctl.errors import LibraryError, NotFoundError
from dmpctl.storage import Library
from dmpctl.storage.columns import NO_INT, entries, merged, to_table
from dmpctl.storage.folder import MANIFEST

SHIPPED = REPO / "library" / "primitives.h5"

#: Index entries the typed columns cannot all hold: each must come back key for key.
ODD_ENTRIES = {
    "plain": {"kind": "discrete", "n_dims": 7, "n_kernels": 50, "duration": 2.0, "rmse": 1e-3,
              "tags": ["a", "b"], "created": "2026-01-01T00:00:00Z"},
    "bare": {"kind": "discrete"},
    "int_duration": {"kind": "discrete", "duration": 2, "rmse": 0},
    "float_dims": {"kind": "discrete", "n_dims": 7.0, "n_kernels": True},
    "huge": {"kind": "discrete", "n_dims": NO_INT, "n_kernels": 2**62},
    "empty_created": {"kind": "discrete", "created": "", "tags": []},
    "odd_tags": {"kind": "discrete", "tags": "x", "created": None},
    "unicode": {"kind": "rhythmic", "period": -0.0, "created": "2026-01-01 \u00e9t\u00e9",
                "tags": ["\u00e9"]},
    "more": {"kind": "discrete", "n_steps": 3, "primitives": ["a", "b"], "blend": {"x": [1]}},
}  # fmt: skip


def test_columns_give_back_every_index_entry_key_for_key() -> None:
    table = to_table(ODD_ENTRIES)
    assert table["name"].tolist() == sorted(n.encode() for n in ODD_ENTRIES)
    back = entries(table)
    assert back == ODD_ENTRIES
    for name, entry in ODD_ENTRIES.items():  # types too (2 is not 2.0, True is not 1)
        assert [type(v) for v in back[name].values()] == [type(entry[k]) for k in back[name]]
    assert str(back["unicode"]["period"]) == "-0.0"


def test_merged_applies_removals_and_newest_wins() -> None:
    old = to_table({"a": {"kind": "discrete", "n_dims": 1}, "b": {"kind": "discrete"}})
    mid = to_table({"a": {"kind": "discrete", "n_dims": 2}, "c": {"kind": "discrete"}})
    new = to_table({"b": {"kind": "discrete", "n_dims": 3}})
    rows = merged([old, mid, new], [set(), {"b"}, {"a"}])
    assert entries(rows) == {"b": {"kind": "discrete", "n_dims": 3}, "c": {"kind": "discrete"}}
    rows = merged([old, mid], [set(), {"b", "zz_never_stored"}])
    assert entries(rows) == {"a": {"kind": "discrete", "n_dims": 2}, "c": {"kind": "discrete"}}
    assert len(merged([], [])) == 0


def _index(name: str, **more) -> dict:
    """``ODD_ENTRIES[name]`` as a write's index (the library fills in ``kind``)."""
    return {k: v for k, v in ODD_ENTRIES[name].items() if k != "kind"} | more


def _folder(tmp_path: Path) -> Library:
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"p{i:03d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(20)})
    lib.put("rhythm", sample_record(99, n_kernels=3, n_dims=2), index=_index("unicode"))
    return lib


def test_segments_store_the_listing_h5py_reads(tmp_path: Path) -> None:
    """Read with plain h5py (not dmpctl's reader): the listing equals the JSON index."""
    lib = _folder(tmp_path)
    for name in json.loads((lib.path / MANIFEST).read_text())["segments"]:
        with h5py.File(lib.path / name, "r") as f:
            index = json.loads(f["index"][()].decode().split("\0")[0])
            rows = f["listing/primitives"][()]
            assert [n.decode() for n in rows["name"]] == sorted(index["primitives"])
            assert entries(rows) == index["primitives"]
            assert len(f["listing/tasks"]) == 0


def test_the_listing_is_read_from_the_columns_and_equals_a_library_file(tmp_path: Path) -> None:
    lib = _folder(tmp_path)
    file_lib = Library(tmp_path / "lib.h5")
    lib.copy_to(file_lib)
    lib.remove("p003")
    file_lib.remove("p003")
    assert lib.summaries() == file_lib.summaries()
    assert lib.names() == file_lib.names()
    cols = lib.listing_columns()["primitives"]
    assert entries(cols) == entries(file_lib.listing_columns()["primitives"])
    kernels = cols["n_kernels"][cols["name"] != b"rhythm"]
    assert cols["n_kernels"].dtype == np.int64 and (kernels == 3).all()


def _strip_listing(path: Path) -> None:
    """What an older dmpctl's segment looks like: no /listing."""
    with h5py.File(path, "r+") as f:
        del f["listing"]


def test_segments_without_a_listing_read_as_before(tmp_path: Path) -> None:
    lib = _folder(tmp_path)
    expected = run("inspect", "--library", lib.path).output
    for seg in json.loads((lib.path / MANIFEST).read_text())["segments"]:
        _strip_listing(lib.path / seg)
    assert run("inspect", "--library", lib.path).output == expected
    lib.compact()  # converts: the merged segment has its listing again
    (seg,) = json.loads((lib.path / MANIFEST).read_text())["segments"]
    with h5py.File(lib.path / seg, "r") as f:
        assert len(f["listing/primitives"]) == 21
    assert run("inspect", "--library", lib.path).output == expected


def test_a_stale_listing_is_ignored(tmp_path: Path) -> None:
    """A listing whose row count differs from the entries (another tool edited the segment)
    is not used: the JSON index, itself checked against the groups, decides."""
    lib = _folder(tmp_path)
    seg = json.loads((lib.path / MANIFEST).read_text())["segments"][0]
    with h5py.File(lib.path / seg, "r+") as f:
        rows = f["listing/primitives"][()]
        del f["listing/primitives"]
        f["listing/primitives"] = rows[:5]
    assert lib.names() == sorted([*(f"p{i:03d}" for i in range(20)), "rhythm"])


def test_inspect_of_a_folder_prints_what_the_library_file_prints(tmp_path: Path) -> None:
    fleet = f"{tmp_path / 'fleet'}/"
    assert run("cp", "--all", "--to", fleet, "--library", SHIPPED).exit_code == 0
    Library(fleet).put("odd", sample_record(5), index=_index("more", n_dims=7.0))
    Library(SHIPPED).copy_to(tmp_path / "lib.h5")
    Library(tmp_path / "lib.h5").put("odd", sample_record(5), index=_index("more", n_dims=7.0))
    from_folder = run("inspect", "--library", fleet)
    from_file = run("inspect", "--library", tmp_path / "lib.h5")
    assert from_folder.exit_code == from_file.exit_code == 0
    assert from_folder.output == from_file.output
    lines = from_folder.output.splitlines()
    assert any(line.startswith("arm_reach ") for line in lines)
    (odd,) = [line for line in lines if line.startswith("odd ")]
    assert odd.split()[:3] == ["odd", "discrete", "7.0"]  # another tool's float, shown as is


def test_a_lookup_reads_only_the_segments_that_decide_it(tmp_path: Path) -> None:
    """An entry in the newest segment is found without checking the older ones."""
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"a{i}": sample_record(i, n_kernels=3, n_dims=2) for i in range(40)})
    lib.put("new", sample_record(1, n_kernels=3, n_dims=2))
    first = json.loads((lib.path / MANIFEST).read_text())["segments"][0]
    with h5py.File(lib.path / first, "r+") as f:
        f.attrs["format_version"] = np.int64(99)
    assert lib.get("new").data["K"] == 156.25
    with pytest.raises(LibraryError, match="library format version 99 is not supported"):
        lib.get("a1")
    with pytest.raises(LibraryError, match="library format version 99 is not supported"):
        lib.names()


def _manifest(lib: Library) -> dict:
    return json.loads((lib.path / MANIFEST).read_text())


def _spoil(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = np.int64(99)


def test_the_manifest_ranges_spare_a_lookup_the_segments_outside_them(tmp_path: Path) -> None:
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"a{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(40)})
    lib.put_many({f"b{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(3)})
    old, new = _manifest(lib)["segments"]
    assert _manifest(lib)["ranges"] == {
        old: {"primitives": ["a00", "a39"], "tasks": None},
        new: {"primitives": ["b00", "b02"], "tasks": None},
    }
    _spoil(lib.path / new)  # outside the range of "a07": never read for it
    assert lib.get("a07").data["K"] == 156.25
    assert lib.exists("a99") is False  # inside the old range only
    with pytest.raises(LibraryError, match="library format version 99"):
        lib.get("b01")


def test_a_lookup_opens_only_the_segments_whose_ranges_hold_the_name(tmp_path: Path) -> None:
    """``get``, ``exists`` and ``summary`` open no segment outside the name's range (one
    of 40 at 10^6 entries); a missing name's suggestions still come from every segment."""
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"a{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(40)})
    lib.put_many({f"b{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(12)})
    lib.put_many({f"c{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(3)})
    old, new, newest = _manifest(lib)["segments"]
    (lib.path / new).write_bytes(b"not an HDF5 file")  # never opened for an a or a c
    (lib.path / newest).unlink()  # nor this one for an a
    assert lib.get("a07").data["K"] == 156.25
    assert lib.exists("a07") and not lib.exists("a99")
    assert lib.summary("a07")["n_kernels"] == 3
    lib.check_new(["a99", "a98"])
    with pytest.raises(LibraryError, match=f"{new}: not a dmpctl library"):
        lib.get("b01")
    with pytest.raises(LibraryError, match="no such library file"):
        lib.get("c01")
    with pytest.raises(LibraryError, match=f"{new}: not a dmpctl library"):
        lib.names()  # the listing reads every segment


def test_a_missing_name_of_a_lookup_suggests_from_every_segment(tmp_path: Path) -> None:
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"reach_{i}": sample_record(i, n_kernels=3, n_dims=2) for i in range(3)})
    lib.put("wipe", sample_record(9, n_kernels=3, n_dims=2))
    for missing, close in (("reach_7", "'reach_0'"), ("wipr", "'wipe'"), ("a", None)):
        with pytest.raises(NotFoundError) as info:
            lib.get(missing)
        message = str(info.value)
        assert message.startswith(f"no primitive named {missing!r} in {lib.path}"), message
        assert (close in message) if close else "did you mean" not in message


def test_ranges_follow_removals_and_merges(tmp_path: Path) -> None:
    """A segment that removes a name covers it; merges carry their ranges."""
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"n{i:02d}": sample_record(i, n_kernels=3, n_dims=2) for i in range(40)})
    lib.remove("n00")  # a small segment after a large one: not merged
    manifest = _manifest(lib)
    assert set(manifest["ranges"]) == set(manifest["segments"])
    assert manifest["ranges"][manifest["segments"][-1]]["primitives"] == ["n00", "n00"]
    assert not lib.exists("n00") and lib.exists("n01")
    lib.compact()
    (seg,) = _manifest(lib)["segments"]
    assert _manifest(lib)["ranges"] == {seg: {"primitives": ["n01", "n39"], "tasks": None}}
    assert lib.names() == [f"n{i:02d}" for i in range(1, 40)]


def test_a_manifest_without_ranges_reads_as_before(tmp_path: Path) -> None:
    """An older dmpctl's manifest has no ranges: every segment is consulted; the next
    write gives its own segment a range and keeps the others unknown."""
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put_many({f"a{i}": sample_record(i, n_kernels=3, n_dims=2) for i in range(30)})
    manifest = _manifest(lib)
    del manifest["ranges"]
    (lib.path / MANIFEST).write_text(json.dumps(manifest))
    assert lib.names() == sorted(f"a{i}" for i in range(30))
    assert lib.get("a3").data["K"] == 156.25
    lib.put("z", sample_record(1, n_kernels=3, n_dims=2))
    after = _manifest(lib)
    assert list(after["ranges"]) == [after["segments"][-1]]
    _spoil(lib.path / after["segments"][0])  # no range: it must be read, and is
    with pytest.raises(LibraryError, match="library format version 99"):
        lib.get("a3")


@pytest.mark.parametrize(
    "ranges",
    [[], {"seg-0000000001.h5": {"primitives": ["a"]}}, {"x": {"primitives": None, "tasks": 3}}],
)
def test_malformed_ranges_are_one_error(tmp_path: Path, ranges) -> None:
    lib = Library(f"{tmp_path / 'fleet'}/")
    lib.put("a", sample_record(1, n_kernels=3, n_dims=2))
    manifest = _manifest(lib) | {"ranges": ranges}
    (lib.path / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(LibraryError) as info:
        lib.names()
    assert str(info.value) == f"{lib.path}: manifest.json is malformed (ranges)"


@pytest.mark.parametrize(
    "more",
    [
        {},  # ASCII: joined by numpy
        {"accent": {"kind": "discrete", "tags": ["\u00e9t\u00e9"]}},  # row by row
        {"spaced": {"kind": "discrete", "created": "2026-01-01 "}},  # rstrip decides
        {"tabbed": {"kind": "discrete", "created": "x\t"}},
        {"nul": {"kind": "discrete", "tags": ["a\u0000b"]}},  # a NUL in a cell: row by row
    ],
)
def test_the_table_equals_the_row_by_row_table(more: dict, monkeypatch) -> None:
    """``primitive_table`` prints what formatting every row's summary prints."""
    from dmpctl.cli import listing
    from dmpctl.cli.listing import PRIMITIVE_HEADER, primitive_cells, primitive_table, text_table
    from dmpctl.storage.view import summary_row

    if not more:  # all ASCII: the numpy join, never the row-by-row table
        monkeypatch.setattr(listing, "_decoded_table", None)

    given = {k: v for k, v in ODD_ENTRIES.items() if k != "unicode"} | more
    given |= {f"p{i}": {"kind": "discrete", "n_dims": i % 3, "rmse": i / 7} for i in range(30)}
    rows = [primitive_cells(summary_row(n, e)) for n, e in sorted(given.items())]
    expected = text_table([list(c) for c in zip(*rows, strict=True)], PRIMITIVE_HEADER)
    assert primitive_table(to_table(given)) == expected
    monkeypatch.undo()
    assert primitive_table(to_table({})) == text_table([[]] * 9, PRIMITIVE_HEADER)


@pytest.mark.parametrize("chunk", [1, 7, 1 << 16])
@pytest.mark.parametrize("stamped", [True, False])
def test_the_table_laid_out_in_chunks_equals_the_row_by_row_table(
    chunk: int, stamped: bool, monkeypatch
) -> None:
    """The numpy layout, in chunks of any size, with last cells of one length (every
    entry stamped) or of several (gathered): the row-by-row text, byte for byte. Values
    that compare equal but print differently (0.0 and -0.0) keep their own text."""
    from dmpctl.cli import listing
    from dmpctl.cli.listing import PRIMITIVE_HEADER, primitive_cells, primitive_table, text_table
    from dmpctl.storage.view import summary_row

    monkeypatch.setattr(listing, "_decoded_table", None)  # never the row-by-row table
    monkeypatch.setattr(listing, "CHUNK_ROWS", chunk)
    given = {}
    for i in range(40):
        entry = {"kind": ("discrete", "rhythmic")[i % 2], "n_dims": 7, "rmse": (i % 5) / 3}
        entry |= {"duration": (0.0, -0.0, 2.5)[i % 3], "tags": [["a"], ["a", "bb"], []][i % 3]}
        if i % 2:
            entry["period"] = -0.0 if i % 4 == 1 else 0.0
        if stamped or i % 3:
            entry["created"] = f"2026-12-{1 + i % 28:02d}T00:00:00Z"
        given[f"p{i:03d}"] = entry
    rows = [primitive_cells(summary_row(n, e)) for n, e in sorted(given.items())]
    expected = text_table([list(c) for c in zip(*rows, strict=True)], PRIMITIVE_HEADER)
    assert "-0.000" in expected and " 0.000" in expected
    assert primitive_table(to_table(given)) == expected


def test_merged_joins_segments_whose_names_do_not_overlap_in_name_order() -> None:
    """Segments of disjoint name ranges (a fleet's) are joined without sorting, in the
    order of their names whatever the order of the segments; overlapping ones are merged."""
    late = to_table({"c": {"kind": "discrete"}, "d": {"kind": "discrete", "n_dims": 4}})
    early = to_table({"a": {"kind": "discrete", "tags": ["long tag"]}, "b": {"kind": "discrete"}})
    empty = to_table({})
    rows = merged([late, empty, early], [set(), set(), set()])
    assert rows["name"].tolist() == [b"a", b"b", b"c", b"d"]
    assert entries(rows)["a"] == {"kind": "discrete", "tags": ["long tag"]}
    touching = to_table({"b": {"kind": "rhythmic"}})  # b in two segments: the newest wins
    rows = merged([early, late, touching], [set(), set(), set()])
    assert rows["name"].tolist() == [b"a", b"b", b"c", b"d"]
    assert entries(rows)["b"] == {"kind": "rhythmic"}
