"""Ctrl-C / SIGTERM held back over a hop's bookkeeping (frankctl.runs.signals.interrupts_deferred).

Without it, an interrupt landing between "the hop is counted" and "the hop is in steps.csv"
left status.json saying one hop more than steps.csv holds (seen once in
tests/runs/test_trace_writer.py's SIGTERM test)."""
import os
import signal

import pytest

from frankctl.runs.signals import interrupts_deferred, stop_signals


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_inside_the_block_takes_effect_at_its_end(sig):
    done = []
    with stop_signals():
        with pytest.raises(KeyboardInterrupt):
            with interrupts_deferred():
                os.kill(os.getpid(), sig)
                done.append("after the signal")  # still runs: the interrupt waits
        # and the handlers are back: the next interrupt is immediate again
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
            signal.pthread_sigmask(signal.SIG_BLOCK, [])  # a bytecode boundary for the handler
            done.append("never")
    assert done == ["after the signal"]


def test_no_interrupt_no_exception():
    with interrupts_deferred():
        x = 1
    assert x == 1
