"""Model description: validation with one clear error per problem, built-in models, API errors."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from gaitforge import models
from gaitforge import multibody as mb
from gaitforge.errors import InputError
from gaitforge.multibody.model import ModelBuilder


def _base():
    return ModelBuilder("t").floating_base("torso", mass=1.0, inertia=0.1)


@pytest.mark.parametrize("edit,pattern", [
    (lambda b: b.body("leg", "pelvis", "revolute", "h", mass=1.0, inertia=0.1), "parent 'pelvis' is not defined"),
    (lambda b: b.body("leg", "torso", "revolute", "h", mass=0.0, inertia=0.1), "body 'leg': mass must be positive"),
    (lambda b: b.body("leg", "torso", "revolute", "h", mass=-2.0, inertia=0.1), "body 'leg': mass must be positive"),
    (lambda b: b.body("leg", "torso", "revolute", "h", mass=1.0, inertia=0.0), "body 'leg': inertia must be positive"),
    (lambda b: b.body("leg", "torso", "revolute", "h", mass=float("nan"), inertia=1.0), "mass must be positive"),
    (lambda b: b.contact("foot", "shin", (0, -1)), "contact point 'foot': body 'shin' is not a body"),
    (lambda b: b.body("leg", "torso", "hinge", "h", mass=1.0, inertia=0.1), "unknown joint type 'hinge'"),
    (lambda b: b.body("leg", "torso", "revolute", ("h", "k"), mass=1.0, inertia=0.1), "needs 1 coordinate"),
    (lambda b: b.body("torso", "torso", "revolute", "h", mass=1.0, inertia=0.1), "body name 'torso' is used twice"),
    (lambda b: b.body("leg", "torso", "revolute", "phi", mass=1.0, inertia=0.1), "coordinate name 'phi'"),
    (lambda b: b.body("leg", "torso", "floating", ("a", "b", "c"), mass=1.0, inertia=0.1), "must attach to the world"),
    (lambda b: b.body("leg", "torso", "prismatic", "s", axis=(0, 0), mass=1.0, inertia=0.1), "axis must be non-zero"),
])
def test_bad_model_description_is_one_clear_input_error(edit, pattern):
    b = _base()
    edit(b)
    with pytest.raises(InputError, match=pattern) as err:
        b.build()
    assert "\n" not in str(err.value)


def test_bad_api_input_is_input_error():
    m = models.five_link()
    q = np.zeros(7)
    with pytest.raises(InputError, match="unknown contact point 'foot3'"):
        mb.contact_jacobian(m, q, ["foot3"])
    with pytest.raises(InputError, match="q must have 7 entries, got 6"):
        mb.mass_matrix(m, np.zeros(6))
    with pytest.raises(InputError, match="tau must have nq=7"):
        mb.forward_dynamics(m, q, q, np.zeros(5))
    with pytest.raises(InputError, match="unknown body 'head'"):
        mb.body_angle(m, q, "head")
    with pytest.raises(InputError, match="unknown model parameter 'thigh_mas'"):
        models.five_link(thigh_mas=3)
    with pytest.raises(InputError, match="thigh_mass must be positive"):
        models.five_link(thigh_mass=-3)
    with pytest.raises(InputError, match="listed twice"):
        mb.impact_map(m, q, q, ["foot1", "foot1"])


def test_other_joint_types_prismatic_and_fixed():
    # A cart (prismatic) carrying a pendulum (revolute) with a welded bob (fixed): M against
    # the textbook cart-pole, m_c + m_p on the diagonal and m_p l cos(theta) coupling.
    b = ModelBuilder("cart-pole")
    b.body("cart", None, "prismatic", "s", mass=2.0, inertia=0.1)
    b.body("rod", "cart", "revolute", "theta", mass=0.5, com=(0.0, -0.4), inertia=0.02, actuated=True)
    b.body("bob", "rod", "fixed", position=(0.0, -0.8), mass=1.0, inertia=0.01)
    m = b.build()
    th = 0.3
    M = mb.mass_matrix(m, [0.1, th])
    ml = 0.5 * 0.4 + 1.0 * 0.8
    assert np.allclose(M, [[3.5, ml * np.cos(th)], [ml * np.cos(th), 0.02 + 0.01 + 0.5 * 0.16 + 1.0 * 0.64]])
    assert np.allclose(mb.gravity_forces(m, [0.1, th]), [0.0, 9.81 * ml * np.sin(th)])


def test_seven_link_is_built_from_the_same_code_in_under_30_lines():
    lines = [ln for ln in inspect.getsource(models.seven_link).splitlines() if ln.strip()]
    assert len(lines) < 30, len(lines)
    m = models.seven_link()
    assert m.nq == 9 and m.joint_names[-2:] == ("a1", "a2") and m.total_mass == 44.0
    assert m.nu == 6


def test_compass_gait():
    m = models.compass_gait()
    assert m.nq == 4 and m.joint_names == ("phi", "x", "y", "h") and m.total_mass == 20.0
    assert np.allclose(mb.contact_points(m, [0, 0, 1, 0]), [[0, 0], [0, 0]])
