"""pytest support: ``pytest_plugins = ["verify.pytest_plugin"]`` in a conftest.py gives the
fixture ``verify_spec``, a cached :func:`verify.verify` whose runs go into one folder per test
session (``pytest``'s cache dir, so they survive between sessions too; a session folder when
the cache plugin is off), keyed on the spec, the options, the code's version and the FMUs'
checksums (``verify.api.cache_key``)::

    def test_force_band(verify_spec):
        result = verify_spec("examples/verify_moving_chest.toml", samples=200)
        assert result["force_band"].p_violation_upper < 0.01

Tests asking for the same spec and options share one run.
"""

from __future__ import annotations

import pytest

from .api import verify


@pytest.fixture(scope="session")
def verify_spec(request, tmp_path_factory):
    # pytest's cache dir when the cache plugin is on; a session folder under -p no:cacheprovider
    cache = getattr(request.config, "cache", None)
    root = cache.mkdir("robust_verify") if cache is not None else tmp_path_factory.mktemp("robust_verify")

    def run(spec_path, **options):
        from .api import cache_key
        from .engine import override
        from .spec import load_spec

        spec = override(
            load_spec(spec_path),
            **{k: options[k] for k in ("samples", "seed", "budget", "sobol_n", "workers") if k in options},
        )
        return verify(spec_path, root / cache_key(spec), **options)

    return run
