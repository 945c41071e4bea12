"""`held` keeps a record whole: a signal that falls due inside it is raised when it ends, both when
the signal is still blocked in the kernel and when its Python handler was already due (the race CI
once caught: a companion record claimed, then left empty by a SIGTERM raised inside the block)."""

from __future__ import annotations

import os
import signal

import pytest

from tpfc.app.runtime.shutdown import Interrupted, held, interruptible


def test_a_signal_sent_inside_held_is_raised_after_the_block_not_inside_it() -> None:
    done = []
    with pytest.raises(Interrupted) as caught, interruptible(), held():
        os.kill(os.getpid(), signal.SIGTERM)  # blocked by the mask until the block ends
        done.append("written")
    assert done == ["written"] and caught.value.status == 143


def test_a_handler_that_falls_due_inside_held_waits_until_the_block_ends() -> None:
    done = []
    with pytest.raises(Interrupted) as caught, interruptible():
        handler = signal.getsignal(signal.SIGINT)
        assert callable(handler)
        with held():
            handler(signal.SIGINT, None)  # what the interpreter does between two bytecodes
            done.append("written")
    assert done == ["written"] and caught.value.status == 130


def test_nested_held_blocks_raise_once_when_the_outer_one_ends() -> None:
    order = []
    with pytest.raises(Interrupted), interruptible():
        handler = signal.getsignal(signal.SIGINT)
        assert callable(handler)
        with held():
            with held():
                handler(signal.SIGINT, None)
                order.append("inner")
            order.append("outer")
    assert order == ["inner", "outer"]
