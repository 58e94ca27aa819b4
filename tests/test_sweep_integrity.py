"""Sweep output you can trust (issue #11): checksummed parts, verified resume, the identity, a full disk.

Reference values and where they come from: every "equal to an uninterrupted run" check compares, bit for bit,
with the same sweep run once from scratch in this process into a fresh directory (issue #11 asks for results
that are the same bits as an uninterrupted run whatever happened in between). The damage done to the files
(flipped bytes, swapped parts, a full disk, a version change) is made by the tests, never by the code tested.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from gripforce import cli
from gripforce.sweep.storage import IntegrityError, Store, part_record

# 12 cases of vss-ao with noise, in parts of 4: part 1 holds cases 4..7.
SMALL = ["--controller", "vss-ao", "--k-w", "100:10000:6", "--b-w", "100:1000:2", "--noise-std", "0.01",
         "--seed", "3", "--chunk-size", "4", "--quiet", "--no-plots"]


def _run_cli(argv, capsys):
    try:
        rc = cli.main(["sweep", *argv])
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _frame(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


def _assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


@pytest.fixture(scope="module")
def small_reference(tmp_path_factory):
    """The SMALL sweep run once, uninterrupted, through the CLI: (directory, results, part bytes)."""
    out = tmp_path_factory.mktemp("ref") / "o"
    assert cli.main(["sweep", *SMALL, "--out", str(out)]) == 0
    parts = {p.name: p.read_bytes() for p in (out / "parts").glob("part-*.parquet")}
    return out, _frame(out), parts


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


# ------------------------------------------------------------------------------------------- the manifest
def test_manifest_records_each_part(small_reference):
    import hashlib

    out, df, _ = small_reference
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "complete" and len(m["chunks"]) == 3
    for c in m["chunks"]:
        data = (out / c["file"]).read_bytes()
        assert c["sha256"] == hashlib.sha256(data).hexdigest()  # hashlib on the file, independently of the writer
        assert c["rows"] == 4 and c["case_last"] - c["case_first"] == 3
        got = pd.read_parquet(out / c["file"])["case"].tolist()
        assert got == list(range(c["case_first"], c["case_last"] + 1))
    assert m["results"]["sha256"] == hashlib.sha256((out / "results.parquet").read_bytes()).hexdigest()
    assert m["results"]["rows"] == len(df) == 12
    assert not (out / "parts" / "checksums.jsonl").exists()  # folded into the manifest at the end
    assert m["sweep"]["kernel"]["terminations"][0] == "completed"


# ---------------------------------------------------------------------------------- flipped bytes, swaps
@pytest.mark.parametrize("keep_results", [True, False])
def test_flipped_byte_is_recomputed(small_reference, tmp_path, capsys, keep_results):
    """One byte of part 1 flipped at 15 positions (header, pages, footer), one at a time, then --resume: the part
    is recomputed every time, with a message, and the results equal the uninterrupted run. With
    ``keep_results`` the finished sweep's results.parquet is left alone (it is good); without, it is deleted and
    assembled again from the parts."""
    import numpy as np

    src, want, parts = small_reference
    good = parts["part-000001.parquet"]
    positions = np.linspace(0, len(good) - 1, 15).astype(int)
    assert len(set(positions)) == 15
    for k, pos in enumerate(positions):
        out = _copy(src, tmp_path / f"o{k}")
        p = out / "parts" / "part-000001.parquet"
        data = bytearray(good)
        data[pos] ^= 0xFF
        p.write_bytes(bytes(data))
        results_before = (out / "results.parquet").read_bytes()
        if not keep_results:
            (out / "results.parquet").unlink()
        rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
        assert rc == 0, err
        assert "recomputing part-000001.parquet (its SHA-256 differs from the manifest's)" in err
        assert "Traceback" not in err
        assert p.read_bytes() == good  # recomputed to the same bits
        m = json.loads((out / "manifest.json").read_text())
        assert m["timing"]["chunks_run"] == 1 and m["timing"]["chunks_resumed"] == 2
        if keep_results:
            assert (out / "results.parquet").read_bytes() == results_before  # never rewritten
        _assert_same(_frame(out), want)


def test_swapped_parts_are_detected(small_reference, tmp_path, capsys):
    src, want, parts = small_reference
    out = _copy(src, tmp_path / "o")
    a, b = out / "parts" / "part-000000.parquet", out / "parts" / "part-000002.parquet"
    a.write_bytes(parts["part-000002.parquet"])  # same row count, other cases
    b.write_bytes(parts["part-000000.parquet"])
    assert pd.read_parquet(a)["case"].tolist() == [8, 9, 10, 11]  # the swap did put the wrong cases there
    (out / "results.parquet").unlink()
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    assert "recomputing part-000000.parquet" in err and "recomputing part-000002.parquet" in err
    _assert_same(_frame(out), want)
    assert sorted(_frame(out)["case"]) == list(range(12))


def test_assembly_refuses_a_part_that_changed(small_reference, tmp_path):
    """Assembly reads a part only if its bytes match the record this run holds (the swap after verification)."""
    src, _, parts = small_reference
    out = _copy(src, tmp_path / "o")
    from gripforce.sweep.chunk import schema
    from gripforce.sweep.spec import Chunk, SweepSpec

    m = json.loads((out / "manifest.json").read_text())
    spec = SweepSpec(controllers=("vss-ao",))  # k_w and b_w are fixed columns: the schema of SMALL
    store = Store(out)

    plan = [Chunk(id=c["id"], block=0, controller=c["controller"], start=c["start"], stop=c["stop"],
                  case0=c["case0"]) for c in m["chunks"]]
    records = {c["id"]: c for c in m["chunks"]}
    (out / "parts" / "part-000001.parquet").write_bytes(parts["part-000002.parquet"])
    with pytest.raises(IntegrityError, match=r"part-000001\.parquet changed on disk"):
        store.assemble(plan, records, schema(spec), 12)
    assert (out / "results.parquet").read_bytes()  # the old results are untouched
    assert not list(out.glob(".*tmp*"))


def test_damaged_records_never_pass(small_reference, tmp_path):
    src, _, _ = small_reference
    out = _copy(src, tmp_path / "o")
    from gripforce.sweep.spec import Chunk

    store = Store(out)
    m = json.loads((out / "manifest.json").read_text())
    c = m["chunks"][1]
    ch = Chunk(id=1, block=0, controller="vss-ao", start=4, stop=8, case0=4)
    assert store.verify_part(ch, c) is None
    assert store.verify_part(ch, None) == "no checksum recorded"
    for key, bad in (("rows", 5), ("case_first", 3), ("sha256", "0" * 64), ("sha256", "xyz"), ("file", "x")):
        why = store.verify_part(ch, {**c, key: bad})
        assert why is not None, key
    assert part_record(ch, None)["case_last"] == 7


def test_resume_of_a_finished_sweep_repairs_bad_results(small_reference, tmp_path, capsys):
    src, want, _ = small_reference
    out = _copy(src, tmp_path / "o")
    r = out / "results.parquet"
    data = bytearray(r.read_bytes())
    data[len(data) // 2] ^= 0x01
    r.write_bytes(bytes(data))
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    assert "results.parquet does not match the manifest" in err
    _assert_same(_frame(out), want)
    assert json.loads((out / "manifest.json").read_text())["timing"]["chunks_run"] == 0  # parts were good


def test_journal_recovers_records_of_a_killed_run(small_reference, tmp_path, capsys):
    """A run killed after writing parts but before its last manifest: the journal's records verify the parts;
    a cut last line (the kill mid-append) costs only its part."""
    src, want, _ = small_reference
    out = _copy(src, tmp_path / "o")
    m = json.loads((out / "manifest.json").read_text())
    lines = [json.dumps(c) for c in m["chunks"]]
    for c in m["chunks"]:
        c["sha256"] = None
    m["status"] = "running"
    m["results"] = None
    (out / "manifest.json").write_text(json.dumps(m))
    (out / "results.parquet").unlink()
    (out / "parts" / "checksums.jsonl").write_text(lines[0] + "\n" + lines[1] + "\n" + lines[2][:40])
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    assert "recomputing part-000002.parquet (no checksum recorded)" in err
    t = json.loads((out / "manifest.json").read_text())["timing"]
    assert (t["chunks_resumed"], t["chunks_run"]) == (2, 1)
    _assert_same(_frame(out), want)


# --------------------------------------------------------------------------------------------- identity
def test_resume_across_versions_is_refused_with_the_diff(small_reference, tmp_path, capsys, monkeypatch):
    import gripforce
    from gripforce import _cache
    from gripforce.sim import engine

    src, _, _ = small_reference
    out = _copy(src, tmp_path / "o")
    before = (out / "manifest.json").read_bytes()
    on_disk = json.loads(before)["sweep"]["kernel"]
    monkeypatch.setattr(gripforce, "__version__", "9.9.9")
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and "different sweep" in err and "Traceback" not in err
    assert f"kernel.gripforce_version: on disk {on_disk['gripforce_version']!r}, now '9.9.9'" in err
    monkeypatch.undo()
    monkeypatch.setattr(_cache, "source_hash", lambda: "f" * 64)
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and f"kernel.source_hash: on disk {on_disk['source_hash']!r}, now {'f' * 64!r}" in err
    monkeypatch.undo()
    monkeypatch.setattr(engine, "METRIC_OPTIONS", (0.3, 40.0, 0.02))
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and "kernel.metric_options.hf_cutoff_Hz: on disk 50.0, now 40.0" in err
    monkeypatch.undo()
    assert (out / "manifest.json").read_bytes() == before  # a refused resume touches nothing
    assert _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)[0] == 0  # the same code resumes


# -------------------------------------------------------------------------------------------- full disk
def _inject_enospc(monkeypatch, after: int, what: str = "parts") -> list[int]:
    """Make the (after+1)-th write of a part (or the results) fail with ENOSPC, as a full disk does."""
    from gripforce.sweep import storage

    calls = [0]
    real = storage.Store.write_atomic

    def write_atomic(self, path, data):
        if path.parent.name == what or what == "any":
            calls[0] += 1
            if calls[0] > after:
                tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
                tmp.write_bytes(data[: len(data) // 2])  # half written, as when the disk fills up mid-write
                try:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                except OSError as exc:
                    tmp.unlink()
                    raise storage._write_failed(path, exc) from None
        return real(self, path, data)

    monkeypatch.setattr(storage.Store, "write_atomic", write_atomic)
    return calls


def test_full_disk_while_writing_parts(small_reference, tmp_path, capsys, monkeypatch):
    _, want, parts = small_reference
    out = tmp_path / "o"
    _inject_enospc(monkeypatch, after=1)
    rc, _, err = _run_cli([*SMALL, "--out", str(out)], capsys)
    assert rc == 2 and "the disk is full" in err and "--resume" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    monkeypatch.undo()
    names = sorted(p.name for p in (out / "parts").iterdir())
    assert len(names) == 2 and names[0] == "checksums.jsonl", names  # one part (the first done), no temporary
    assert (out / "parts" / names[1]).read_bytes() == parts[names[1]]
    assert not (out / "results.parquet").exists()
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    assert json.loads((out / "manifest.json").read_text())["timing"]["chunks_resumed"] == 1
    _assert_same(_frame(out), want)


def test_full_disk_while_assembling(small_reference, tmp_path, capsys, monkeypatch):
    from gripforce.sweep import storage

    _, want, _ = small_reference
    out = tmp_path / "o"

    def full(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(storage._HashingSink, "write", full)
    rc, _, err = _run_cli([*SMALL, "--out", str(out)], capsys)
    assert rc == 2 and "results.parquet" in err and "the disk is full" in err and "Traceback" not in err
    monkeypatch.undo()
    assert not (out / "results.parquet").exists() and not list(out.glob(".*tmp*"))
    assert len(list((out / "parts").glob("part-*.parquet"))) == 3
    rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    assert json.loads((out / "manifest.json").read_text())["timing"]["chunks_run"] == 0
    _assert_same(_frame(out), want)


def _mount_tmpfs(d: Path, size: str) -> bool:
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)], capture_output=True)
    return r.returncode == 0


def test_full_disk_on_a_real_tmpfs(small_reference, tmp_path, capsys):
    """A real full file system (a 64 KiB tmpfs: the parts do not fit; needs root), then more space and
    --resume: the same bits."""
    _, want, parts = small_reference
    mnt = tmp_path / "mnt"
    if not _mount_tmpfs(mnt, "64k"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        out = mnt / "o"
        rc, _, err = _run_cli([*SMALL, "--out", str(out)], capsys)
        assert rc == 2 and "the disk is full" in err and "Traceback" not in err, err
        kept = [p.name for p in (out / "parts").glob("part-*.parquet")] if (out / "parts").is_dir() else []
        assert not (out / "results.parquet").exists() and not list(out.rglob(".*tmp*"))
        for name in kept:  # whatever is kept is exactly what an uninterrupted run writes
            assert (out / "parts" / name).read_bytes() == parts[name]
        subprocess.run(["mount", "-o", "remount,size=16m", str(mnt)], check=True)
        rc, _, err = _run_cli([*SMALL, "--out", str(out), "--resume"], capsys)
        assert rc == 0, err
        _assert_same(_frame(out), want)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)
