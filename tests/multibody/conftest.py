"""Shared fixtures: the models every test runs on, random states, the sympy derivation."""

from __future__ import annotations

import pytest

from gaitforge.models import compass_gait, five_link, seven_link

# The built-in models, plus a five-link variant with other masses and lengths (unequal thigh
# and shank, offset torso centre) so that no test can pass by a coincidence of Table 1.
MODEL_FACTORIES = {
    "five_link": five_link,
    "five_link_variant": lambda: five_link(thigh_length=0.46, shank_length=0.41, thigh_mass=8.5,
                                           shank_mass=3.2, torso_com=0.3, torso_mass=25.0),
    "compass_gait": compass_gait,
    "seven_link": seven_link,
}

# Non-redundant sets of contact points per model (heel + toe of one flat foot would be
# redundant: 4 constraints of rank 3).
CONTACT_SETS = {
    "five_link": [("foot1",), ("foot1", "foot2")],
    "five_link_variant": [("foot2",), ("foot2", "foot1")],
    "compass_gait": [("foot1",), ("foot1", "foot2")],
    "seven_link": [("toe1",), ("heel1", "toe2"), ("ankle1", "heel2")],
}


@pytest.fixture(params=list(MODEL_FACTORIES), scope="session")
def model(request):
    return MODEL_FACTORIES[request.param]()


def model_contact_cases():
    return [(name, c) for name, sets in CONTACT_SETS.items() for c in sets]


def random_state(model, rng, spread=1.5, speed=2.0):
    q = rng.uniform(-spread, spread, model.nq)
    v = rng.uniform(-speed, speed, model.nq)
    return q, v


_LAGRANGE_CACHE: dict = {}


@pytest.fixture(scope="session")
def lagrange():
    """sympy derivation per model name, derived once per session (the slow part of these tests)."""
    from mb_lagrange import derive

    def get(name):
        if name not in _LAGRANGE_CACHE:
            _LAGRANGE_CACHE[name] = derive(MODEL_FACTORIES[name]())
        return _LAGRANGE_CACHE[name]

    return get
