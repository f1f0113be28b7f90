"""SIGINT in tests when the runner may have started with it ignored (nohup, a background job
of a script, some CI set-ups): an ignored signal is inherited by every child, across exec."""

from __future__ import annotations

import signal

import pytest

#: Skips a test that sends SIGINT to its own process when the runner ignores SIGINT.
needs_sigint = pytest.mark.skipif(
    signal.getsignal(signal.SIGINT) is signal.SIG_IGN,
    reason="the runner started with SIGINT ignored (nohup, a background job): this test "
           "sends SIGINT to its own process")


def default_sigint() -> None:
    """``preexec_fn`` of a child that must receive SIGINT: the default disposition again, as
    a terminal would start it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
