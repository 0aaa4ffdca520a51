"""The compass walker derived from a compass gait written with leg 1 as the floating base
(``examples/compass_gait.toml``, :func:`gaitforge.hybrid.walkers.compass_from_model`).

Independent route: the kinetic and potential energies of the file's own model (leg 1 as base,
the hip sphere welded to it) and of the derived hip-based walker agree at random states mapped
between their coordinates (``a1 = phi``, ``a2 = phi + h``, the hip at the same place), up to the
hip sphere's rotation, which the walker carries on its decoupled hip rotor.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.hybrid.walkers import compass_from_model
from gaitforge.modelfile.load import load_model

FILE = "src/gaitforge/examples/compass_gait.toml"


def _file_model():
    return load_model(FILE).model


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_the_walker_has_the_files_masses():
    w = compass_from_model(_file_model())
    hip, leg1, leg2 = w.bodies
    assert hip.mass == pytest.approx(10.0) and hip.inertia == pytest.approx(0.01)   # the hip sphere
    for leg in (leg1, leg2):
        # 5 kg, 1 m, radius 3 cm ellipsoid of the file: I = m (L^2 / 4 + r^2) / 5
        assert leg.mass == 5.0 and leg.com == pytest.approx((0.0, -0.5))
        assert leg.inertia == pytest.approx(5.0 * (0.25 + 0.03**2) / 5.0)
    assert [c.position for c in w.contacts] == [(0.0, -1.0), (0.0, -1.0)]


def test_the_walker_has_the_files_energies():
    model = _file_model()
    w = compass_from_model(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        phi, x, y, h, dphi, dx, dy, dh = rng.normal(size=8)
        q, v = np.array([phi, x, y, h]), np.array([dphi, dx, dy, dh])
        qw, vw = np.array([0.0, x, y, phi, phi + h]), np.array([0.0, dx, dy, dphi, dphi + dh])
        sphere = 0.5 * 0.01 * dphi**2   # the hip sphere turns with leg 1 in the file only
        energy = lambda f, *a: float(np.asarray(f(*a)).reshape(-1)[0])  # noqa: E731
        assert energy(mb.kinetic_energy, model, q, v) - sphere == pytest.approx(
            energy(mb.kinetic_energy, w, qw, vw), rel=1e-12, abs=1e-12)
        assert energy(mb.potential_energy, model, q) == pytest.approx(energy(mb.potential_energy, w, qw),
                                                                      rel=1e-12, abs=1e-12)


def test_what_is_not_a_compass_gait_is_refused_in_one_line():
    model = _file_model()
    leg2 = model.bodies[2]
    longer = dataclasses.replace(model, contacts=(model.contacts[0], dataclasses.replace(
        model.contacts[1], position=(0.0, -1.1))))
    with pytest.raises(InputError, match="legs differ in length"):
        compass_from_model(longer)
    heavier = dataclasses.replace(model, bodies=(*model.bodies[:2], dataclasses.replace(leg2, mass=6.0)))
    with pytest.raises(InputError, match="not a copy of the other leg"):
        compass_from_model(heavier)
    with pytest.raises(InputError, match="exactly one revolute joint"):
        compass_from_model(load_model("src/gaitforge/examples/five_link.toml").model)


def test_the_passive_command_takes_the_compass_file():
    code, out, err = run(["passive", FILE, "--slope", str(math.radians(3)), "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["model"] == "compass_gait" and d["residual"] < 1e-9 and d["stable"]
    assert 0.3 < d["step_length"] < 0.8


@pytest.mark.parametrize("name", ["five_link", "rabbit"])
def test_the_passive_command_refuses_other_bipeds_in_one_line(name):
    code, out, err = run(["passive", f"src/gaitforge/examples/{name}.toml", "--slope", "0.05"])
    assert code == 2 and not out
    assert len(err.strip().splitlines()) == 1 and "is not a compass gait" in err
