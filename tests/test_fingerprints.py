"""Every shipped scenario gives the result stored in tests/data/fingerprints.json
(written by tests/fingerprints.py on the code before a change that must not
change results: redundancy for n > m left n = m alone)."""

import json

import pytest
from fingerprints import FILE, cases, environment, fingerprint, run

STORED = json.loads(FILE.read_text())
SAME_ENVIRONMENT = STORED["environment"] == environment()


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(cases()))
def test_the_scenario_gives_its_stored_result(key):
    """Bitwise (the SHA-256 of its arrays) where the environment is the one
    that stored it; elsewhere its sums to 1e-9 relative, since another CPU,
    numpy or drake may round the last bits differently."""
    stored, now = STORED["results"][key], fingerprint(run(cases()[key]))
    assert now["samples"] == stored["samples"]
    if SAME_ENVIRONMENT:
        assert now["sha256"] == stored["sha256"], (now["sums"], stored["sums"])
    else:
        for name, value in stored["sums"].items():
            assert now["sums"][name] == pytest.approx(value, rel=1e-9, abs=1e-9), name
