"""The LCM loop tests' skip marker (imported by test modules; pytest puts tests/ on sys.path):
the two-process loop needs UDP multicast that loops back on this machine."""

import pytest

from mpfc_drake.deploy.loop import loopback_url, multicast_works

_PROBE = loopback_url()
needs_multicast = pytest.mark.skipif(
    not multicast_works(_PROBE),
    reason=f"LCM UDP multicast does not loop back on this machine ({_PROBE})")
