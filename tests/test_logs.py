"""The log format (issue #15 items 1 and 4): round trips, plain pandas reading, and every class of bad log.

Bad logs are run through the CLI (``gripforce calibrate --log FILE``, in process through ``main``, and once as a
real subprocess): each must exit 2 with one line on stderr naming the row and the column.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from gripforce import __version__
from gripforce.cli import main
from gripforce.errors import ConfigError, ParameterError
from gripforce.logs import Log, check_saturation, read_log, sidecar_path, write_log
from gripforce.params import HARD, Gripper

TS = 1e-4
N = 2000


def good_columns(n: int = N) -> dict[str, np.ndarray]:
    """A plausible contact log: the time base, a PRBS-like input, a positive force with noise."""
    rng = np.random.default_rng(0)
    t = np.arange(n) * TS
    u = 1.0 + 0.8 * np.repeat(rng.choice([-1.0, 1.0], size=n // 10 + 1), 10)[:n]
    return {"time_s": t, "u_V": u, "force_N": 10.0 + 0.01 * rng.standard_normal(n) + np.sin(40 * t)}


def test_round_trip_every_column_csv_and_parquet(tmp_path):
    cols = good_columns()
    rng = np.random.default_rng(1)
    log = Log(**cols, position_m=rng.standard_normal(N) * 1e-3, current_A=rng.standard_normal(N),
              phase=np.where(np.arange(N) < 500, "approach", "squeeze"), sample_period_s=TS,
              gripper=Gripper(k_s=3e4), workpiece=HARD, u_max_V=12.0, force_max_N=50.0, note='bench 3, "soft" pad')
    for name in ("run.csv", "run.parquet"):
        back = read_log(write_log(log, tmp_path / name)[0])
        for c in ("time_s", "u_V", "force_N", "position_m", "current_A"):
            assert np.array_equal(getattr(back, c), getattr(log, c)), c  # bit for bit
        assert list(back.phase) == list(log.phase)
        assert back.sample_period_s == TS and back.gripper == Gripper(k_s=3e4) and back.workpiece == HARD
        assert (back.u_max_V, back.force_max_N, back.note, back.gripforce_version) == (12.0, 50.0, log.note,
                                                                                      __version__)


def test_plain_pandas_reads_the_csv_and_metadata_is_beside_it(tmp_path):
    cols = good_columns()
    write_log(Log(**cols, sample_period_s=TS, gripper=Gripper(), note="n"), tmp_path / "run.csv")
    df = pd.read_csv(tmp_path / "run.csv")  # no options: no comment lines, units in the names
    assert list(df.columns) == ["time_s", "u_V", "force_N"]
    for c, v in cols.items():
        assert np.array_equal(df[c].to_numpy(), v)
    meta = json.loads(sidecar_path(tmp_path / "run.csv").read_text())
    assert meta["sample_period_s"] == TS and meta["gripper"]["k_s"] == Gripper().k_s and meta["note"] == "n"
    assert meta["gripforce_version"] == __version__
    assert read_log(df).sample_period_s == pytest.approx(TS, rel=1e-12)  # a DataFrame is a log too


def test_parquet_metadata_is_a_key_value_field(tmp_path):
    write_log(Log(**good_columns(), sample_period_s=TS, workpiece=HARD), tmp_path / "run.parquet")
    meta = json.loads(pq.read_schema(tmp_path / "run.parquet").metadata[b"gripforce"])
    assert meta["format"] == "gripforce-log" and meta["workpiece"] == HARD.to_dict()


def test_without_sidecar_ts_is_the_mean_interval(tmp_path):
    cols = good_columns()
    pd.DataFrame(cols).to_csv(tmp_path / "own.csv", index=False)  # a user's own logger: no sidecar
    log = read_log(tmp_path / "own.csv")
    assert log.sample_period_s == pytest.approx((cols["time_s"][-1] - cols["time_s"][0]) / (N - 1), rel=1e-15)
    assert log.gripper is None and log.note == ""


def test_sampling_tolerance_boundary():
    t = np.arange(N) * TS
    for dev, ok in ((0.0009, True), (0.0011, False)):
        tt = t.copy()
        tt[700:] += dev * TS  # one interval off by dev * Ts
        if ok:
            Log(time_s=tt, u_V=np.ones(N), force_N=np.ones(N), sample_period_s=TS)
        else:
            with pytest.raises(ConfigError, match="row 700, column time_s"):
                Log(time_s=tt, u_V=np.ones(N), force_N=np.ones(N), sample_period_s=TS)
    # a clock that runs 0.2 % slow passes every interval check against itself but not against the metadata
    with pytest.raises(ConfigError, match="row 1, column time_s"):
        Log(time_s=t * 1.002, u_V=np.ones(N), force_N=np.ones(N), sample_period_s=TS)


def test_saturation_threshold_is_the_stated_run_length():
    cols = good_columns()
    for length, bad in ((9, False), (10, True)):
        u = cols["u_V"].copy()
        u[300:300 + length] = 24.0
        log = Log(**{**cols, "u_V": u})
        if bad:
            with pytest.raises(ConfigError, match="row 300, column u_V"):
                check_saturation(log)
        else:
            check_saturation(log)
    check_saturation(Log(**{**cols, "u_V": np.where(cols["u_V"] > 1, 12.0, 0.0)}), u_max_V=24.0)  # a 12 V PRBS
    with pytest.raises(ConfigError, match="column u_V"):
        check_saturation(Log(**{**cols, "u_V": np.where(cols["u_V"] > 1, 12.0, 0.0)}), u_max_V=12.0)


def test_api_errors():
    cols = good_columns()
    with pytest.raises(ConfigError, match="column force_N has 10 rows"):
        Log(**{**cols, "force_N": np.ones(10)})
    with pytest.raises(ConfigError, match="one-dimensional"):
        Log(**{**cols, "u_V": np.ones((N, 2))})
    with pytest.raises(ParameterError, match="u_max_V"):
        Log(**cols, u_max_V=-1.0)
    with pytest.raises(ConfigError, match=r"path or a pandas\.DataFrame"):
        read_log(42)
    with pytest.raises(ConfigError, match="unknown log type"):
        read_log("run.txt")


# ------------------------------------------------------------------------------------ bad logs, via the CLI
def _csv(path, cols: dict, header: list[str] | None = None, rows_edit=None) -> None:
    names = header or list(cols)
    lines = [",".join(names)]
    rows = [[repr(float(v)) for v in r] for r in zip(*cols.values(), strict=True)]
    if rows_edit:
        rows_edit(rows)
    lines += [",".join(r) for r in rows]
    path.write_text("\n".join(lines) + "\n")


def _edit(k: int, j: int, text: str):
    def f(rows):
        rows[k][j] = text
    return f


def _cols_with(**changes) -> dict[str, np.ndarray]:
    cols = good_columns()
    for key, (rows, value) in changes.items():
        arr = cols[key].copy()
        arr[rows] = value
        cols[key] = arr
    return cols


def _unsorted() -> dict[str, np.ndarray]:
    c = good_columns()
    c["time_s"] = c["time_s"].copy()
    c["time_s"][[57, 58]] = c["time_s"][[58, 57]]
    return c


def _duplicate() -> dict[str, np.ndarray]:
    c = good_columns()
    c["time_s"] = c["time_s"].copy()
    c["time_s"][131] = c["time_s"][130]
    return c


def _nonuniform() -> dict[str, np.ndarray]:
    c = good_columns()
    c["time_s"] = c["time_s"].copy()
    c["time_s"][900:] += 0.05 * TS
    return c


def _clipped() -> dict[str, np.ndarray]:
    c = good_columns()
    c["force_N"] = c["force_N"].copy()
    c["force_N"][1500:1530] = 30.0  # a flat top above everything else
    return c


G = good_columns()
# name -> (writer, words the one-line message must contain)
BAD = {
    "missing-column": (lambda p: _csv(p, {"time_s": G["time_s"], "u_V": G["u_V"]}), ("header", "force_N", "missing")),
    "misnamed-case": (lambda p: _csv(p, G, ["time_s", "u_V", "Force_N"]), ("header, column 3", "'force_N'")),
    "misnamed-format": (lambda p: _csv(p, G, ["time_s", "u_V", "force [N]"]), ("column 3", "'force_N'")),
    "unknown-column": (lambda p: _csv(p, {**G, "temp_C": G["u_V"]}), ("column 4", "temp_C", "unknown column")),
    "duplicate-column": (lambda p: _csv(p, {**G, "x": G["u_V"]}, ["time_s", "u_V", "force_N", "u_V"]),
                         ("column 4", "duplicate")),
    "wrong-unit-time": (lambda p: _csv(p, G, ["time_ms", "u_V", "force_N"]), ("column 1", "wrong unit 'ms'", "time_s")),
    "wrong-unit-force": (lambda p: _csv(p, G, ["time_s", "u_V", "force_kN"]), ("column 3", "wrong unit 'kN'")),
    "wrong-unit-voltage": (lambda p: _csv(p, G, ["time_s", "u_mV", "force_N"]), ("column 2", "wrong unit 'mV'")),
    "no-unit": (lambda p: _csv(p, G, ["time", "u_V", "force_N"]), ("column 1", "no unit", "time_s")),
    "unsorted": (lambda p: _csv(p, _unsorted()), ("row 58, column time_s", "unsorted")),
    "duplicate-time": (lambda p: _csv(p, _duplicate()), ("row 131, column time_s", "duplicate")),
    "non-uniform": (lambda p: _csv(p, _nonuniform()), ("row 900, column time_s", "not uniform", "0.1 %")),
    "nan": (lambda p: _csv(p, _cols_with(force_N=(123, np.nan))), ("row 123, column force_N", "NaN")),
    "inf": (lambda p: _csv(p, _cols_with(u_V=(7, np.inf))), ("row 7, column u_V", "inf")),
    "text": (lambda p: _csv(p, G, rows_edit=_edit(44, 2, "12.3N")), ("row 44, column force_N", "'12.3N'")),
    "empty": (lambda p: _csv(p, G, rows_edit=_edit(45, 1, "")), ("row 45, column u_V", "empty")),
    "ragged": (lambda p: _csv(p, G, rows_edit=lambda rows: rows[46].pop()), ("row 46", "2 field(s)")),
    "too-few": (lambda p: _csv(p, {k: v[:6] for k, v in G.items()}), ("row 6, column time_s", "at least 10")),
    "too-few-to-calibrate": (lambda p: _csv(p, {k: v[:300] for k, v in G.items()}),
                             ("row 300, column time_s", "at least 500")),
    "u-saturated": (lambda p: _csv(p, _cols_with(u_V=(slice(1000, 1040), 24.0))),
                    ("row 1000, column u_V", "amplifier limit 24 V")),
    "u-beyond-limit": (lambda p: _csv(p, _cols_with(u_V=(1200, -30.0))), ("row 1200, column u_V", "beyond")),
    "force-clipped": (lambda p: _csv(p, _clipped()), ("row 1500, column force_N", "clipped")),
    "contact-lost": (lambda p: _csv(p, _cols_with(force_N=(slice(600, 650), 0.0))),
                     ("row 600, column force_N", "not in contact")),
    "empty-file": (lambda p: p.write_text(""), ("no header",)),
}


def _sidecar(meta: dict):
    def write(p):
        _csv(p, G)
        sidecar_path(p).write_text(json.dumps(meta))
    return write


BAD.update({
    "sidecar-ts-disagrees": (_sidecar({"sample_period_s": 2e-4}), ("row 1, column time_s", "metadata")),
    "sidecar-unknown-key": (_sidecar({"Ts": 1e-4}), ("unknown metadata key", "Ts")),
    "sidecar-bad-gripper": (_sidecar({"gripper": {"k_s": -5.0}}), ("gripper.k_s",)),
    "sidecar-full-scale": (_sidecar({"force_max_N": 10.5}), ("column force_N", "full scale 10.5 N")),
    "sidecar-not-json": (lambda p: (_csv(p, G), sidecar_path(p).write_text("{oops")), ("sidecar",)),
})


def _parquet_nan(p):
    c = _cols_with(force_N=(77, np.nan))
    write_log(Log(**good_columns()), p)
    tbl = pq.read_table(p).to_pandas()
    tbl["force_N"] = c["force_N"]
    tbl.to_parquet(p)


BAD["parquet-nan"] = (_parquet_nan, ("row 77, column force_N",))
BAD["parquet-missing"] = (lambda p: pd.DataFrame({"time_s": G["time_s"], "u_V": G["u_V"]}).to_parquet(p),
                          ("force_N", "missing"))


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_log_exits_2_naming_row_and_column(case, tmp_path, capsys):
    writer, words = BAD[case]
    path = tmp_path / ("log.parquet" if case.startswith("parquet") else "log.csv")
    writer(path)
    status = main(["calibrate", "--log", str(path), "--reference-workpiece", "5000,100,0.1"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and err.startswith("gripforce calibrate: error: "), err
    assert str(path) in err or case.startswith("sidecar"), err
    for w in words:
        assert w in err, (w, err)


def test_bad_log_real_process_has_no_traceback(tmp_path):
    path = tmp_path / "log.csv"
    BAD["nan"][0](path)
    proc = subprocess.run([sys.executable, "-m", "gripforce.cli", "calibrate", "--log", str(path),
                           "--reference-workpiece", "5000,100,0.1"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "row 123, column force_N" in proc.stderr


@pytest.mark.parametrize(("argv", "words"), [
    (["calibrate"], ("--log",)),
    (["calibrate", "--log", "missing.csv"], ("cannot read log", "missing.csv")),
    (["calibrate", "--log", "x.csv", "--reference-workpiece", "1,2"], ("K_W,B_W,M_W",)),
    (["calibrate", "--log", "x.csv", "--write-excitation", "u.txt"], ("--write-excitation",)),
    (["calibrate", "--log", "x.csv", "--time-tolerance", "0.7"], ("--time-tolerance",)),
])
def test_usage_errors_exit_2(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err


def test_calibration_takes_the_callers_amplifier_limit():
    from gripforce.calibration import CalibrationProblem

    cols = good_columns()
    log = Log(**{**cols, "u_V": 30.0 * cols["u_V"] / np.max(cols["u_V"])})  # a 48 V amplifier, up to 30 V
    with pytest.raises(ConfigError, match="column u_V"):
        CalibrationProblem([log], reference=HARD)  # the default limit is 24 V
    assert CalibrationProblem([log], reference=HARD, u_max_V=48.0).names == ("M", "B", "K_u", "k_s", "b_s")


def test_settling_onto_the_largest_force_is_not_clipping():
    """A noise-free first-order approach reaches its final value exactly (in floating point) and stays there."""
    n = 6000
    y = 18.0 - 18.0 * 0.99 ** np.arange(n)  # 18.0 exactly once 0.99^k is below half an ulp of 18
    assert np.sum(y == y.max()) >= 10  # a flat top at the maximum
    check_saturation(Log.from_samples(u_V=np.full(n, 1.0), force_N=y, sample_period_s=TS))
    noisy = y + 0.01 * np.random.default_rng(0).standard_normal(n)
    with pytest.raises(ConfigError, match="clipped"):
        check_saturation(Log.from_samples(u_V=np.full(n, 1.0), force_N=np.minimum(noisy, 15.0), sample_period_s=TS))
    # A quantised sensor (0.05 N steps) repeats values all the time, its largest one included: not clipping.
    check_saturation(Log.from_samples(u_V=np.full(n, 1.0), force_N=np.round(noisy / 0.05) * 0.05,
                                      sample_period_s=TS))
