"""The MCAP record scan: chunks of same-length messages read at once give the loop's result."""

from __future__ import annotations

import pytest

import dmpctl.io.mcap as mc

S = 1_000_000_000


def _write(path, lengths, n_channels, chunk_size, compression="ZSTD"):
    """Messages k = 0.. on channel k % n_channels, payload k's bytes, of lengths[k % len]."""
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType[compression])
        w.start()
        sid = w.register_schema("demo/Blob", "jsonschema", b"{}")
        ids = [w.register_channel(f"/c{i}", "json", sid) for i in range(n_channels)]
        for k in range(300):
            size = lengths[k % len(lengths)]
            payload = bytes((k + j) % 256 for j in range(size))
            w.add_message(ids[k % n_channels], S + k * 10_000_000, payload, S + k)
        w.finish()
    return path.read_bytes()


def _as_lists(sc):
    return sc.counts, sc.log_times, sc.datas, sc.error


@pytest.mark.parametrize(
    ("lengths", "n_channels", "fast"),
    [((40,), 1, True), ((40,), 2, True), ((40, 41), 1, False), ((40,), 3, True)],
)
def test_same_length_chunks_scan_as_the_record_loop(
    tmp_path, monkeypatch, lengths, n_channels, fast
):
    data = _write(tmp_path / "a.mcap", lengths, n_channels, chunk_size=2048)
    calls = []
    real = mc.same_length_messages

    def spy(buf, off):
        out = real(buf, off)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(mc, "same_length_messages", spy)
    got = mc.scan(data, keep=lambda ch, schema: ch.topic != "/c2")
    monkeypatch.setattr(mc, "same_length_messages", lambda buf, off: None)
    want = mc.scan(data, keep=lambda ch, schema: ch.topic != "/c2")
    assert _as_lists(got) == _as_lists(want)
    assert sum(got.counts.values()) == 300 and got.error is None
    assert len(calls) > 5 and all(calls) == fast  # several chunks, each read at once (or not)
    assert got.log_times[1][:2] == [S, S + n_channels * 10_000_000]


def test_a_damaged_chunk_ofsame_length_messages_stops_the_scan_as_before(tmp_path, monkeypatch):
    data = bytearray(_write(tmp_path / "a.mcap", (40,), 1, 2048, compression="NONE"))
    at = data.index(bytes((200 + j) % 256 for j in range(40)))  # message 200's payload
    data[at] ^= 0xFF
    got = mc.scan(bytes(data), keep=lambda ch, schema: True)
    monkeypatch.setattr(mc, "same_length_messages", lambda buf, off: None)
    assert _as_lists(got) == _as_lists(mc.scan(bytes(data), keep=lambda ch, schema: True))
    assert got.error == "CRC mismatch in a chunk"
    assert 0 < sum(got.counts.values()) < 200
