"""Ctrl-C inside CasADi's C++ work (CVODES' re-simulation, the NLP build) is an interrupt, not
a failure: CasADi turns the ``KeyboardInterrupt`` it meets into a ``RuntimeError``, which the
re-simulation would otherwise report as "CVODES gave up" (an infinite error) and carry on."""

import signal

import numpy as np
import pytest

from gaitforge.walking import collocate, verify


class _InterruptedInsideCasadi:
    """Stands for CasADi's behaviour: SIGINT arrives, CasADi catches the KeyboardInterrupt and
    raises a RuntimeError instead."""

    def map(self, n):
        return self

    def __call__(self, **kwargs):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            raise RuntimeError("KeyboardInterruptException") from None
        raise AssertionError("SIGINT did not arrive")


class _FailingCvodes(_InterruptedInsideCasadi):
    def __call__(self, **kwargs):
        raise RuntimeError("CVODES: too many steps")


def test_an_interrupt_inside_the_reintegration_propagates():
    t, x, u = np.linspace(0, 1, 4), np.zeros((4, 2)), np.zeros((4, 1))
    with pytest.raises(KeyboardInterrupt):
        verify.integrate_intervals(_InterruptedInsideCasadi(), t, x, u)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    # a genuine CVODES failure stays a failed interval
    assert np.isinf(verify.integrate_intervals(_FailingCvodes(), t, x, u)).all()


def test_an_interrupt_inside_the_nlp_build_propagates(monkeypatch):
    from gaitforge.walking.gait import WalkingNLP
    from gaitforge.walking.problem import GaitProblem

    def interrupted_nlpsol(*args, **kwargs):
        return _InterruptedInsideCasadi()(x=None)

    monkeypatch.setattr(collocate.ca, "nlpsol", interrupted_nlpsol)
    with pytest.raises(KeyboardInterrupt):
        WalkingNLP(GaitProblem(nodes=(4, 2)), (4, 2))
