"""``verify(spec)`` from Python and pytest: the result reads like the issue's example, and a
second call (same process or a fresh one) reuses the first run instead of running again."""

import pytest

from verify import api, engine, verify
from verify.pytest_plugin import verify_spec  # noqa: F401  (the fixture, as a user's conftest gets it)

# every test here is slow: 1 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

SPEC = """scenario = "flat-press"
samples = 3
probability_threshold = 0.75  # 0 of 3 samples bounds P(violation) by 0.708 only
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 400.0
high = 1200.0
[requirements.force_band]
stl = "always[5.0:6.0] (F_true >= 3.0 and F_true <= 10.0)"
"""


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "flat.toml"
    path.write_text(SPEC)
    return path


def test_verify_result_reads_like_the_issue_and_is_cached(spec_file, tmp_path, monkeypatch):
    monkeypatch.setenv("ROBUST_VERIFY_CACHE", str(tmp_path / "cache"))
    result = verify(spec_file)
    # 400..1200 N/m at Kz = 200 N/m, dz = 40 mm: 5.3..6.9 N once settled (5-6 s), inside the band everywhere
    assert result["force_band"].p_violation == 0.0
    assert result["force_band"].p_violation_upper < 0.71  # 0 of 3: 1 - 0.025^(1/3)
    assert result["force_band"].rho_nominal > 0 and result.holds
    assert verify(spec_file) is result  # in-process memo

    calls = []
    monkeypatch.setattr(engine, "run_verify", lambda *a, **k: calls.append(1) or pytest.fail("ran again"))
    api._MEMO.clear()  # a fresh process: only the cache folder is left
    again = verify(spec_file)
    assert not calls and again.verdict == result.verdict
    with pytest.raises(KeyError, match="no requirement 'nope'"):
        again["nope"]


def test_the_fixture_shares_one_run_between_tests(spec_file, verify_spec):  # noqa: F811 (the fixture)
    a = verify_spec(spec_file)
    assert verify_spec(spec_file) is a
    assert a["force_band"].p_violation_upper < 0.71
