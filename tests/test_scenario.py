"""Scenario TOML files: schema (unknown keys/tables, wrong types), defaults, and the dump/load round trip."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import tomli_w

from gripforce.errors import ConfigError, ParameterError
from gripforce.params import SOFT, Gripper, Workpiece
from gripforce.scenario import BASE_TABLES, dump_toml, from_table, load_tables, replace_checked


def _write(tmp_path, text, name="scenario.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_base_tables():
    assert BASE_TABLES == {"gripper": Gripper, "workpiece": Workpiece}


def test_empty_file_gives_defaults(tmp_path):
    out = load_tables(_write(tmp_path, ""), BASE_TABLES)
    assert set(out) == {"gripper", "workpiece"}
    assert out["gripper"] == Gripper()
    assert out["workpiece"] == SOFT  # the default workpiece is soft (spec §3 values)


def test_partial_tables_take_defaults(tmp_path):
    p = _write(tmp_path, "[gripper]\nk_s = 3e4\nb_s = 15\n[workpiece]\nk_w = 2345.0\n")
    out = load_tables(p, BASE_TABLES)
    g, w = out["gripper"], out["workpiece"]
    assert (g.k_s, g.b_s) == (3e4, 15.0)
    assert type(g.b_s) is float  # TOML integer converted to float
    assert g.R_a == 2.32 and g.m_r == 0.3  # spec §3 defaults for the missing keys
    assert w.k_w == 2345.0
    assert (w.b_w, w.m_w) == (100.0, 0.1)  # spec §3 defaults


def test_only_one_table_present(tmp_path):
    out = load_tables(_write(tmp_path, "[workpiece]\nm_w = 0.5\n"), BASE_TABLES)
    assert out["gripper"] == Gripper()
    assert out["workpiece"] == Workpiece(m_w=0.5)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[workpiece]\nk_x = 1.0\n", "k_x"),
        ("[gripper]\ninductance = 0.24e-3\n", "inductance"),  # a CLI flag name, not a field (that is L_a)
        ("[gripper]\nR_a = 2.0\nsection = 'x'\n", "section"),  # a ClassVar, not a field
        ("[workpiece]\n[workpiece.extra]\nk_w = 1.0\n", "extra"),  # nested table
    ],
)
def test_unknown_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as info:
        load_tables(_write(tmp_path, text), BASE_TABLES)
    assert key in str(info.value)


@pytest.mark.parametrize("table", ["controller", "Gripper", "work_piece"])
def test_unknown_table(tmp_path, table):
    with pytest.raises(ConfigError) as info:
        load_tables(_write(tmp_path, f"[{table}]\nx = 1\n"), BASE_TABLES)
    assert table in str(info.value)


def test_unknown_top_level_key(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_tables(_write(tmp_path, "k_w = 500.0\n"), BASE_TABLES)
    assert "k_w" in str(info.value)


@pytest.mark.parametrize(
    ("section", "key", "toml_value"),
    [
        ("workpiece", "k_w", '"500"'),
        ("workpiece", "b_w", "true"),
        ("workpiece", "m_w", "[0.1]"),
        ("workpiece", "k_w", "{ v = 1 }"),
        ("gripper", "R_a", '"abc"'),
        ("gripper", "b_s", "false"),
        ("gripper", "k_t", "1979-05-27"),
    ],
)
def test_wrong_type_names_key(tmp_path, section, key, toml_value):
    p = _write(tmp_path, f"[{section}]\n{key} = {toml_value}\n")
    with pytest.raises((ConfigError, ParameterError)) as info:
        load_tables(p, BASE_TABLES)
    assert key in str(info.value)


@pytest.mark.parametrize(
    ("section", "key", "toml_value"),
    [("workpiece", "k_w", "-500.0"), ("workpiece", "m_w", "0.0"), ("workpiece", "b_w", "nan"), ("gripper", "b_s", "0")],
)
def test_bad_value_names_key(tmp_path, section, key, toml_value):
    with pytest.raises(ParameterError) as info:
        load_tables(_write(tmp_path, f"[{section}]\n{key} = {toml_value}\n"), BASE_TABLES)
    assert f"{section}.{key}" in str(info.value)


@pytest.mark.parametrize("value", ["5", "'abc'", "[1.0]", "0", "false", "''", "[]"])
def test_section_that_is_not_a_table(tmp_path, value):
    # `workpiece = <scalar or array>` is a wrong type for a table, whatever the value (also falsy ones).
    with pytest.raises(ConfigError) as info:
        load_tables(_write(tmp_path, f"workpiece = {value}\n"), BASE_TABLES)
    assert "workpiece" in str(info.value)


def test_invalid_toml(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_tables(_write(tmp_path, "[workpiece\nk_w = 1\n"), BASE_TABLES)
    assert "TOML" in str(info.value)


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError) as info:
        load_tables(missing, BASE_TABLES)
    assert "nope.toml" in str(info.value)


def test_dump_round_trip_defaults(tmp_path):
    tables = {"gripper": Gripper(), "workpiece": SOFT}
    text = dump_toml(tables, header="reference gripper\nsoft workpiece")
    assert text.startswith("# reference gripper\n# soft workpiece\n")
    tomllib.loads(text)  # valid TOML
    out = load_tables(_write(tmp_path, text), BASE_TABLES)
    assert out == tables


@pytest.mark.parametrize("seed", range(5))
def test_dump_round_trip_random_exact(tmp_path, make_case, seed):
    g, w = make_case(seed)
    tables = {"gripper": g, "workpiece": w}
    out = load_tables(_write(tmp_path, dump_toml(tables)), BASE_TABLES)
    assert out["gripper"] == g  # bit-exact floats
    assert out["workpiece"] == w


def test_dump_matches_tomli_w(tmp_path):
    # The dumped text parses to the same mapping that an independent TOML writer produces.
    g = Gripper(J_m=1.234567890123e-7, B_m=0.0, k_s=123456.789)
    w = Workpiece(k_w=2345.0, b_w=432.0, m_w=0.23)
    mine = tomllib.loads(dump_toml({"gripper": g, "workpiece": w}))
    theirs = tomllib.loads(tomli_w.dumps({"gripper": g.to_dict(), "workpiece": w.to_dict()}))
    assert mine == theirs


def test_dump_plain_mappings_and_values():
    text = dump_toml({"t": {"f": 1.5, "i": 3, "s": 'a"b\\c', "b": True, "l": [1.0, 2.0], "e": 1e-300}})
    assert tomllib.loads(text) == {"t": {"f": 1.5, "i": 3, "s": 'a"b\\c', "b": True, "l": [1.0, 2.0], "e": 1e-300}}
    with pytest.raises(TypeError):
        dump_toml({"t": {"x": object()}})


def test_tomli_w_written_file_loads(tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(tomli_w.dumps({"gripper": {"k_s": 4e4}, "workpiece": {"k_w": 777.0, "b_w": 0.0}}).encode())
    out = load_tables(p, BASE_TABLES)
    assert out["gripper"].k_s == 4e4
    assert (out["workpiece"].k_w, out["workpiece"].b_w) == (777.0, 0.0)


def test_replace_checked_and_from_table():
    w = replace_checked(SOFT, "workpiece", {"k_w": 900.0})
    assert w == Workpiece(k_w=900.0)
    with pytest.raises(ConfigError) as info:
        replace_checked(SOFT, "workpiece", {"kw": 1.0})
    assert "kw" in str(info.value)
    assert "k_w" in str(info.value)  # lists the valid keys
    with pytest.raises(ParameterError):
        replace_checked(SOFT, "workpiece", {"k_w": -1.0})
    assert from_table(Gripper, "gripper", None) == Gripper()
    assert from_table(Workpiece, "workpiece", {"b_w": 0}) == Workpiece(b_w=0.0)
    with pytest.raises(ConfigError):
        replace_checked(SOFT, "workpiece", [("k_w", 1.0)])


def test_loaded_plant_matches_reference(tmp_path, ref):
    # A file-built plant equals one built from the same numbers by hand (spec §2 matrices).
    from gripforce.plant import Plant

    out = load_tables(_write(tmp_path, "[gripper]\nm_r = 0.4\n[workpiece]\nk_w = 2345.0\nb_w = 432.0\n"), BASE_TABLES)
    plant = Plant(gripper=out["gripper"], workpiece=out["workpiece"])
    A, B, C = ref.matrices(Gripper(m_r=0.4), Workpiece(k_w=2345.0, b_w=432.0))
    np.testing.assert_allclose(plant.A, A, rtol=1e-14)
    np.testing.assert_allclose(plant.B, B, rtol=1e-14)
    np.testing.assert_allclose(plant.C, C, rtol=1e-14)
