"""Saved optima for the closed-loop tests, written by ``gaitforge walk --speed 50 --save`` and
``--speed 12 --save`` (default problem: liftoff allowed, no ankle, mesh (15, 6) after refinement;
costs 1522.83 and 507.89 N² m s); ``gait12_fine.json`` by ``walk --speed 12 --nodes 30 --save``
(mesh (45, 18), 508.95); ``gait_compass12.json`` by ``walk --model
src/gaitforge/examples/compass_gait.toml --save`` and ``gait_seven30.json`` by ``walk --model
src/gaitforge/examples/seven_link.toml --speed 30 --save`` (the general walking problem's
format), ``gait_seven12.json`` by ``walk --model src/gaitforge/examples/seven_link.toml --speed
12 --json --save`` (knots with their contacts under ``"phases"``); ``closed_loop_snapshot.json``
by ``docs/make_closed_loop.py``; ``gait_seven30_walk.json`` by ``walk --model
src/gaitforge/examples/seven_link.toml --speed 30 --save`` in the heel-toe format;
``gait{12,50}_robust.json`` and ``robust_snapshot.json`` by ``docs/make_robust_optima.py`` (the
optima under the optional touchdown and clearance bounds). The tests read them instead of
solving (a five-link solve takes seconds)."""

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def model():
    from gaitforge.models import five_link

    return five_link()


@pytest.fixture(scope="session")
def ref50():
    from gaitforge.control import reference

    return reference.load(DATA / "gait50.json")


@pytest.fixture(scope="session")
def ref12():
    from gaitforge.control import reference

    return reference.load(DATA / "gait12.json")


@pytest.fixture(scope="session")
def loop50(ref50, model):
    from gaitforge.control.design import design_controller
    from gaitforge.control.loop import ClosedLoop

    return ClosedLoop(design_controller(ref50, model), model)


@pytest.fixture(scope="session")
def walk50(loop50, ref50):
    from gaitforge.control.execution import execute, reference_start

    return execute(loop50, *reference_start(ref50), steps=8)
