"""An independent derivation of M(q) and h(q, v): Lagrange's equations in sympy.

Shares nothing with the engine but the model *description* (masses, centres, joint placements):
the forward kinematics here is written anew as absolute angles and positions composed along
the tree, T = sum(m |v_c|^2 / 2 + I w^2 / 2), V = sum(m g y_c), and

    M = d^2 T / dv^2,   h = d(M v)/dq v - dT/dq + dV/dq     (Lagrange: d/dt dL/dv - dL/dq = tau).
"""

from __future__ import annotations

import sympy as sp


def _fk(model, q):
    """Absolute angle and world origin of every body frame, composed along the tree."""
    ang, pos = [], []
    for i, body in enumerate(model.bodies):
        j = body.joint
        qi = [q[k] for k in model.q_index[i]]
        p = model.parent_index[i]
        th_p = 0 if p < 0 else ang[p]
        o_p = sp.Matrix([0, 0]) if p < 0 else pos[p]
        R_p = sp.Matrix([[sp.cos(th_p), -sp.sin(th_p)], [sp.sin(th_p), sp.cos(th_p)]])
        offset = sp.Matrix(list(j.position))
        rel = sp.Float(j.angle)
        if j.type == "revolute":
            rel = rel + qi[0]
        elif j.type == "floating":
            rel = rel + qi[0]
            offset = offset + sp.Matrix([qi[1], qi[2]])
        elif j.type == "prismatic":
            ax = sp.Matrix(list(j.axis))
            offset = offset + qi[0] * ax / sp.sqrt(ax.dot(ax))
        ang.append(th_p + rel)
        pos.append(o_p + R_p * offset)
    return ang, pos


def derive(model):
    """Lambdified functions ``M(q)`` and ``h(q, v)`` from sympy Lagrange equations."""
    n = model.nq
    q = sp.Matrix(sp.symbols(f"q0:{n}"))
    v = sp.Matrix(sp.symbols(f"v0:{n}"))
    ang, pos = _fk(model, q)
    T, V = 0, 0
    for i, body in enumerate(model.bodies):
        th = ang[i]
        R = sp.Matrix([[sp.cos(th), -sp.sin(th)], [sp.sin(th), sp.cos(th)]])
        c = pos[i] + R * sp.Matrix(list(body.com))
        vc = c.jacobian(q) * v
        w = (sp.Matrix([th]).jacobian(q) * v)[0]
        T += sp.Rational(1, 2) * body.mass * (vc.T * vc)[0] + sp.Rational(1, 2) * body.inertia * w**2
        V += body.mass * model.gravity * c[1]
    M = sp.hessian(T, v)
    Mv = M * v
    h = Mv.jacobian(q) * v - sp.Matrix([T]).jacobian(q).T + sp.Matrix([V]).jacobian(q).T
    fM = sp.lambdify([q], M, modules="numpy", cse=True)
    fh = sp.lambdify([q, v], h, modules="numpy", cse=True)
    return fM, fh
