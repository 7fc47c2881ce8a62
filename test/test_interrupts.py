"""Ctrl-C and SIGTERM as a stop request (shoulder_ros.interrupts), in this process's main thread."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading

import pytest

from shoulder_ros.interrupts import STOP_SIGNALS, SignalStop


def _signal_inside_ctypes_callback(sig):
    def callback():
        os.kill(os.getpid(), sig)
        sum(range(10000))  # the handler runs here, inside the callback

    ctypes.CFUNCTYPE(None)(callback)()


@pytest.mark.parametrize("sig", STOP_SIGNALS)
def test_a_signal_whose_exception_a_callback_swallows_is_still_recorded(sig, monkeypatch):
    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: dropped.append(info.exc_type))
    with SignalStop() as stop:
        assert not stop()
        _signal_inside_ctypes_callback(sig)  # returns: the KeyboardInterrupt was reported and dropped
        assert stop() and stop.signum == sig
    assert dropped == [KeyboardInterrupt]


@pytest.mark.parametrize("sig", STOP_SIGNALS)
def test_the_signal_raises_at_once_or_only_records(sig):
    with pytest.raises(KeyboardInterrupt), SignalStop() as stop:
        os.kill(os.getpid(), sig)
        sum(range(10000))
    assert stop()
    with SignalStop(interrupt=False) as quiet:
        os.kill(os.getpid(), sig)
        sum(range(10000))
        assert quiet() and quiet.signum == sig


def test_the_previous_handlers_are_restored_and_a_second_signal_keeps_the_first():
    before = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    stop = SignalStop(interrupt=False).install()
    assert all(signal.getsignal(sig) == stop._handle for sig in STOP_SIGNALS)
    os.kill(os.getpid(), signal.SIGTERM)
    os.kill(os.getpid(), signal.SIGINT)
    sum(range(10000))
    assert stop.signum == signal.SIGTERM
    stop.restore()
    stop.restore()  # twice is harmless
    assert {sig: signal.getsignal(sig) for sig in STOP_SIGNALS} == before


def test_off_the_main_thread_nothing_is_installed():
    before = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    seen = {}

    def run():
        with SignalStop() as stop:
            seen["installed"] = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS} != before
            seen["stopped"] = stop()

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert seen == {"installed": False, "stopped": False}
