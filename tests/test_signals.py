"""Ctrl-C held back inside a block: raised at its end, never under SIG_IGN, the handler restored."""

import os
import signal

import pytest

from avid_warp._signals import deferred_interrupt


def test_a_held_ctrl_c_is_raised_at_the_end_of_the_block():
    before = signal.getsignal(signal.SIGINT)
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            done.append(True)  # the block runs to its end
    assert done == [True] and signal.getsignal(signal.SIGINT) is before


def test_an_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
