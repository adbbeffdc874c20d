"""The requirements file: the issue's form is read; each kind of mistake gives one error naming
its line and key, exit code 2, and nothing is written."""

import textwrap

import pytest

from robust_cli.main import main
from robust_core.params import KC_MOVING, SimParams
from verify.spec import SpecError, spec_from_text

ISSUE_FORM = """\
scenario = "moving-chest"
samples = 200
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 400.0
high = 1200.0
[requirements.force_band]
stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"
[requirements.phase_margin]
analysis = "phase_margin_deg >= 45"
"""


def test_the_issue_form_is_read():
    spec = spec_from_text(ISSUE_FORM)
    assert spec.scenario == "moving-chest" and spec.samples == 200
    (p,) = spec.parameters
    assert (p.key, p.distribution, p.low, p.high) == ("contact.tissue_stiffness_N_per_m", "uniform", 400.0, 1200.0)
    assert p.nominal == SimParams().contact.tissue_stiffness_N_per_m  # the scenario's (default) value
    assert spec.requirements["force_band"].unit == "N"
    assert spec.requirements["phase_margin"].unit == "deg"


def test_every_distribution_and_the_kc_alias():
    spec = spec_from_text(
        ISSUE_FORM
        + textwrap.dedent("""\
        [parameters."impedance.Kz"]
        distribution = "normal"
        mean = 100.0
        std = 20.0
        low = 50.0
        high = 150.0
        [parameters."contact.registration_error_m"]
        distribution = "triangular"
        mode = 0.0
        low = -0.005
        high = 0.005
        [parameters."contact.tissue_damping_N_s_per_m"]
        distribution = "lognormal"
        mu = 2.708
        sigma = 0.3
        low = 5.0
        high = 40.0
        """)
    )
    nominal = {p.key: p.nominal for p in spec.parameters}
    assert nominal["impedance.Kz"] == KC_MOVING[2]  # the moving scenario's Kz
    assert nominal["contact.registration_error_m"] == 0.0


BAD = [
    (
        "unknown signal",
        'stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"',
        'stl = "always[scan] (F_z >= 3.0)"',
        8,
        "unknown signal(s) 'F_z'",
    ),
    (
        "unknown parameter",
        '[parameters."contact.tissue_stiffness_N_per_m"]',
        '[parameters."contact.stiffness"]',
        3,
        "unknown parameter 'contact.stiffness'",
    ),
    (
        "malformed formula",
        'stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"',
        'stl = "always[scan] (F_zU >= 3.0 and"',
        8,
        "malformed formula",
    ),
    (
        "distribution outside bounds",
        'distribution = "uniform"',
        'distribution = "normal"\nmean = 1500.0\nstd = 100.0',
        3,
        "mean 1500.0 is outside its bounds",
    ),
    ("N <= 0", "samples = 200", "samples = 0", 2, "samples: must be >= 1"),
    (
        "bound outside the parameter's domain",
        "low = 400.0",
        "low = -5.0",
        5,
        "contact.tissue_stiffness_N_per_m must be > 0",
    ),
    (
        "unknown analysis quantity",
        'analysis = "phase_margin_deg >= 45"',
        'analysis = "phase_margn_deg >= 45"',
        10,
        "unknown analysis quantity",
    ),
]


@pytest.mark.parametrize("what, old, new, line, message", BAD, ids=[b[0] for b in BAD])
def test_one_mistake_one_error_with_its_line(what, old, new, line, message):
    assert old in ISSUE_FORM
    with pytest.raises(SpecError) as info:
        spec_from_text(ISSUE_FORM.replace(old, new), "spec.toml")
    (error,) = info.value.errors
    assert error.startswith(f"spec.toml:{line}: "), error
    assert message in error


@pytest.mark.parametrize("what, old, new, line, message", BAD, ids=[b[0] for b in BAD])
def test_cli_exits_2_with_one_message_and_writes_nothing(tmp_path, capsys, what, old, new, line, message):
    spec = tmp_path / "spec.toml"
    spec.write_text(ISSUE_FORM.replace(old, new))
    out = tmp_path / "out"
    assert main(["verify", str(spec), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_cli_rejects_samples_le_0_and_a_toml_syntax_error(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(ISSUE_FORM)
    assert main(["verify", str(spec), "--out", str(tmp_path / "o"), "--samples", "-3"]) == 2
    assert "--samples must be > 0, got -3" in capsys.readouterr().err
    spec.write_text(ISSUE_FORM.replace("samples = 200", "samples = = 200"))
    assert main(["verify", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not valid TOML" in err[0] and "line 2" in err[0]
    assert not (tmp_path / "o").exists()


def test_two_mistakes_two_errors():
    text = ISSUE_FORM.replace("samples = 200", "samples = 0").replace('"phase_margin_deg >= 45"', '"pm >= 45"')
    with pytest.raises(SpecError) as info:
        spec_from_text(text)
    assert len(info.value.errors) == 2


def test_list_signals(capsys):
    assert main(["verify", "--list-signals"]) == 0
    out = capsys.readouterr().out
    for name, unit in (
        ("F_zU", "N"),
        ("F_true", "N"),
        ("contact", "bool"),
        ("tracking_error", "m"),
        ("phase_margin_deg", "deg"),
    ):
        assert any(line.split()[:2] == [name, unit] for line in out.splitlines()), name
