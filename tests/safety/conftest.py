"""Shared, session-cached safety sets (the exact recursion takes seconds per link)."""

import pytest

from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety.inevitable import exact_inevitable_set, inevitable_set


@pytest.fixture(scope="session")
def link_sets():
    """``{link: (problem, exact result, thesis result)}`` for both links of Example 6.1."""
    out = {}
    for link in (1, 2):
        prob = ex.link_problem(link, 0.2)
        out[link] = (prob, exact_inevitable_set(prob), inevitable_set(prob))
    return out
