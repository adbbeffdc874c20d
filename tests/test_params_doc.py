"""The README's parameter table is the one generated from the declarations (issue 26, item 1),
and it says what the paper, the datasheets and the parameter set's own checks say."""

from __future__ import annotations

import dataclasses

import pytest

from robust_core import params_doc
from robust_core.params import ParameterError, SimParams


def _rows() -> dict[str, dict[str, str]]:
    return {r["key"]: r for r in params_doc.parameter_rows()}


def test_the_committed_readme_table_is_the_generated_one():
    text = params_doc.README.read_text(encoding="utf-8")
    assert params_doc.readme_section(text) == params_doc.parameter_table(), (
        "README.md's parameter table is stale: run python -m robust_core.params_doc"
    )


def test_one_row_per_parameter_key_in_declaration_order_each_described():
    rows = params_doc.parameter_rows()
    assert [r["key"] for r in rows] == list(SimParams().flat())  # the keys --set accepts
    assert [r["key"] for r in rows if not r["description"]] == []


def test_rows_say_what_the_paper_and_the_datasheets_say():
    rows = _rows()
    # Fig. 8's static-scan stiffness, N/m on x y z and Nm/rad on i j k, eq. (7)
    assert rows["impedance.Kc"]["default"] == "(3000, 3000, 200, 150, 10, 150)"
    assert rows["impedance.Kc"]["unit"] == "N/m, N.m/rad"
    # Section III: 256 x 460 px images at 20 Hz
    assert (rows["image.n_columns"]["default"], rows["image.n_rows"]["default"]) == ("256", "460")
    assert (rows["image.frame_rate_Hz"]["default"], rows["image.frame_rate_Hz"]["unit"]) == ("20", "Hz")
    # Franka's datasheet: 1000 Nm/s torque rate; the contact FMU refuses fewer than 2 or more than 4096 samples
    assert (rows["impedance.torque_rate_limit_Nm_per_s"]["default"], rows["impedance.Kc"]["fmu"]) == (
        "1000",
        "PandaImpedance.Kc",
    )
    assert rows["contact.n_face_samples"]["range"] == "[2, 4096]"
    k = rows["contact.tissue_stiffness_N_per_m"]
    assert (k["unit"], k["range"], k["fmu"]) == ("N/m", "> 0", "PhantomContact.k")
    assert rows["contact.model"]["range"] == "`kelvin-voigt` \\| `hunt-crossley`"


def test_a_declared_fmu_unit_and_the_unit_in_the_name_agree():
    # the project's rule puts each parameter's unit in its name; the FMU declares it again
    both = [(k, r["unit"], params_doc.name_unit(k.split(".")[1])) for k, r in _rows().items() if r["fmu"]]
    checked = [(k, u, n) for k, u, n in both if n is not None]
    assert len(checked) >= 20
    assert [c for c in checked if c[1] != c[2]] == []


def test_a_stated_lower_bound_is_the_one_the_parameter_set_enforces():
    # each one-sided bound, read from the table's text, refuses a value just past it (on it, for >)
    sim, checked = SimParams(), []
    for group in dataclasses.fields(SimParams):
        for f in dataclasses.fields(getattr(sim, group.name)):
            key, default = f"{group.name}.{f.name}", getattr(getattr(sim, group.name), f.name)
            op, _, bound = _rows()[key]["range"].partition(" ")
            if op not in ("≥", ">"):
                continue
            lo = float(bound)
            if isinstance(default, int) or (isinstance(default, tuple) and isinstance(default[0], int)):
                outside = int(lo) - 1 if op == "≥" else int(lo)
            else:
                outside = lo - 1e-9 * max(1.0, abs(lo)) if op == "≥" else lo
            value = tuple(outside for _ in default) if isinstance(default, tuple) else outside
            with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
                sim.with_values({key: value})
            checked.append(key)
    assert len(checked) >= 30, checked


def test_write_readme_replaces_a_stale_table_between_the_markers(tmp_path):
    table = params_doc.parameter_table()
    stale = table.replace("| 712 |", "| 700 |")
    assert stale != table
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{params_doc.BEGIN}\n{stale}\n{params_doc.END}\n\nafter\n", encoding="utf-8")
    assert params_doc.write_readme(readme) is True
    text = readme.read_text(encoding="utf-8")
    assert params_doc.readme_section(text) == table and text.endswith("\n\nafter\n") and text.startswith("# x\n\n")
    assert params_doc.write_readme(readme) is False
