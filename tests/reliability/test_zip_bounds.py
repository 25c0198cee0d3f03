"""Issue 23, item 5: `.fis` archives are checked from their directories before anything is
expanded (member count and declared sizes over the whole request, the compression ratio), and
members are read within the request's byte budget. The probe's request (64 zips of 8 members
of 4 MB each, 2.1 MB in all) took the API from 388 MB to 2.41 GB."""

from __future__ import annotations

import io
import random
import tracemalloc
import zipfile

import pytest

from service.kit.errors import InvalidInput
from service.models import artifacts


def _zip(members: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def _refusal(uploads: list[tuple[str, bytes]]) -> str:
    with pytest.raises(InvalidInput) as raised:
        artifacts.fis_files(uploads)
    assert [entry["field"] for entry in raised.value.errors] == ["files"]
    return str(raised.value.detail)


def test_the_probes_bomb_is_refused_without_expanding_it() -> None:
    bomb = _zip({f"m{i}.fis": b"\x00" * artifacts.MAX_FIS_BYTES for i in range(8)})
    uploads = [(f"b{i}.zip", bomb) for i in range(64)]
    tracemalloc.start()
    try:
        detail = _refusal(uploads)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert "times its compressed size" in detail
    assert peak < 4 << 20, peak  # nothing expanded: the directories only


def test_members_count_over_the_whole_request() -> None:
    small = _zip({f"a{i}.fis": b"[System]\n" for i in range(40)})
    detail = _refusal([("one.zip", small), ("two.zip", small)])
    assert f"at most {artifacts.MAX_FIS_FILES}" in detail


def test_declared_sizes_count_over_the_whole_request(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(artifacts, "MAX_UNZIPPED_BYTES", 300_000)
    text = bytes(random.Random(0).choices(range(32, 127), k=110_000))  # barely compressible
    archive = _zip({"a.fis": text, "b.fis": text})
    detail = _refusal([("one.zip", archive), ("two.zip", archive)])
    assert "300000 bytes in all" in detail


def test_a_member_that_lies_about_its_size_is_cut_at_the_budget(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    data = bytes(random.Random(1).choices(range(32, 127), k=10_000))
    archive = bytearray(_zip({"a.fis": data}))
    # Halve the declared size in the central directory: the reader must not trust it.
    info = zipfile.ZipFile(io.BytesIO(bytes(archive))).infolist()[0]
    directory = bytes(archive).rindex(b"PK\x01\x02")
    archive[directory + 24 : directory + 28] = (info.file_size // 2).to_bytes(4, "little")
    monkeypatch.setattr(artifacts, "MAX_FIS_BYTES", info.file_size // 2 + 10)
    detail = _refusal([("lying.zip", bytes(archive))])
    assert "larger than" in detail or "not a readable zip" in detail


def test_sane_archives_still_import() -> None:
    files = artifacts.fis_files(
        [("m.zip", _zip({"m_out2.fis": b"[System]\nb", "m_out1.fis": b"[System]\na"}))]
    )
    assert files == [("m_out1.fis", "[System]\na"), ("m_out2.fis", "[System]\nb")]
