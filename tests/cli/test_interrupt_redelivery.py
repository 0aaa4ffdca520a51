"""An interrupt dropped by code that swallows KeyboardInterrupt (CasADi's SWIG argument
conversion calling back into Python) is delivered again (``cli._interrupts``)."""

import os
import signal
import time

import pytest

from gaitforge.cli._interrupts import redelivered_interrupts


def _swallowed_interrupt():
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler raises here
    except KeyboardInterrupt:
        pass  # what the conversion does with it


def test_a_swallowed_interrupt_comes_again_within_the_period():
    with pytest.raises(KeyboardInterrupt):
        with redelivered_interrupts(period=0.1):
            _swallowed_interrupt()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 5.0:
                time.sleep(0.01)
    # the watcher is gone and the wakeup descriptor restored once the context is left
    assert signal.set_wakeup_fd(-1) == -1
    time.sleep(0.3)  # no late SIGINT from a leftover watcher (pytest would report it here)


def test_without_the_context_the_swallowed_interrupt_is_lost():
    # the failure this module exists for: nothing delivers it again
    _swallowed_interrupt()
    time.sleep(0.3)


def test_a_run_without_signals_is_left_alone():
    with redelivered_interrupts(period=0.05):
        time.sleep(0.2)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _failing_after(interrupt: bool):
    def run(parser, argv):
        if interrupt:
            _swallowed_interrupt()
        # what NumPy raises when the signal lands while its C module imports datetime: the
        # KeyboardInterrupt is gone from the chain
        raise ImportError('PyCapsule_Import could not import module "datetime"')
    return run


def test_an_error_raised_in_place_of_a_swallowed_interrupt_ends_the_run_as_interrupted(
        monkeypatch, capsys):
    import gaitforge.cli as cli
    monkeypatch.setattr(cli, "_run", _failing_after(interrupt=True))
    assert cli.main(["models"]) == 130
    assert capsys.readouterr().err.strip() == "gaitforge models: interrupted"


def test_the_same_error_without_a_signal_is_not_taken_for_an_interrupt(monkeypatch):
    import gaitforge.cli as cli
    monkeypatch.setattr(cli, "_run", _failing_after(interrupt=False))
    with pytest.raises(ImportError, match="datetime"):
        cli.main(["models"])


class _InterruptedFinaliser:
    def __del__(self):
        _swallowed_interrupt_in_a_finaliser()


def _swallowed_interrupt_in_a_finaliser():
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # raised here, inside __del__: Python can only report it as unraisable


def test_an_interrupt_raised_in_a_finaliser_is_quiet_and_comes_again(monkeypatch, capsys):
    import sys

    import gaitforge.cli as cli
    monkeypatch.setattr(sys, "unraisablehook", cli._quiet_swallowed_interrupt)
    with pytest.raises(KeyboardInterrupt):
        with redelivered_interrupts(period=0.1):
            _InterruptedFinaliser()  # dropped at once: __del__ runs here
            t0 = time.monotonic()
            while time.monotonic() - t0 < 5.0:
                time.sleep(0.01)
    assert capsys.readouterr().err == ""  # no "Exception ignored in ..."
