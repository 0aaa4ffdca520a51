"""Multibody engine: µs per call of the constrained forward dynamics (Contact Algorithm, Hardt et al., eqs. (9)–(10))
and of its Jacobian, for the five-link biped in single and double support — pure NumPy,
CasADi Function (virtual machine) and CasADi-generated C — and the symbolic construction time.

Run: ``python benchmarks/run.py multibody`` (or ``make bench``). The NumPy Jacobian is a
complex-step derivative of the NumPy route (18 complex evaluations); its agreement with
CasADi's AD Jacobian is printed as a check. ``python benchmarks/bench_multibody.py --write-doc``
writes one run's numbers into the generated block of docs/multibody.md.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np
from _harness import median_seconds, print_table

from gaitforge import multibody as mb
from gaitforge.io import write_text
from gaitforge.models import five_link
from gaitforge.multibody import _backend, codegen


def _state(model):
    q = np.array([0.05, 0.1, 0.9, -0.35, -0.1, 0.45, -0.6])
    v = np.array([0.2, 0.8, -0.1, -1.0, 0.3, 1.5, -0.4])
    u = np.array([5.0, -3.0, 2.0, 1.0])
    return q, v, u


def _numpy_jacobian(model, q, v, u, contacts, h=1e-30):
    """Complex-step Jacobian of (qdd, f_c) with respect to (q, v, u)."""
    x0 = np.concatenate([q, v, u])
    n = model.nq
    cols = []
    for k in range(x0.size):
        x = x0.astype(complex)
        x[k] += 1j * h
        qdd, f = mb.constrained_dynamics(model, x[:n], x[n:2 * n], x[2 * n:], contacts)
        cols.append(np.concatenate([qdd, f]).imag / h)
    return np.column_stack(cols)


def _construction_times(model):
    _backend.casadi_function.cache_clear()
    rows = []
    specs = [("mass_matrix", ()), ("bias_forces", ()), ("contact_points", ()),
             ("contact_jacobian", (("foot1", "foot2"),)), ("contact_bias", (("foot1", "foot2"),)),
             ("forward_dynamics", ()), ("constrained_dynamics", (("foot1",),)),
             ("constrained_dynamics", (("foot1", "foot2"),)), ("impact_map", (("foot2",),))]
    total = 0.0
    for name, static in specs:
        t0 = time.perf_counter()
        f = mb.casadi_function(model, name, *static)
        dt = time.perf_counter() - t0
        total += dt
        rows.append({"function": f"{name}{list(static[0]) if static else ''}", "build ms": f"{1e3 * dt:.1f}",
                     "SX instructions": f.n_instructions()})
    rows.append({"function": "TOTAL (all of the above)", "build ms": f"{1e3 * total:.1f}"})
    return rows, total


def _per_call_rows(model, contacts, q, v, u, tau):
    """Rows of µs per call (dynamics, Jacobian) for one support case, and the check line."""
    label = "single support" if len(contacts) == 1 else "double support"
    f = mb.casadi_function(model, "constrained_dynamics", contacts)
    t0 = time.perf_counter()
    fj = codegen.jacobian_function(f)
    jac_build = time.perf_counter() - t0
    cf = codegen.compiled(model, "constrained_dynamics", contacts)
    t0 = time.perf_counter()
    cfj = codegen.compiled(model, "constrained_dynamics", contacts, jacobian=True)
    compile_j = time.perf_counter() - t0
    # the Jacobian functions take (q, v, tau); chain tau = S u for the u columns
    S = model.actuation

    def vm_jac():
        J = np.array(fj(q, v, tau))
        return np.hstack([J[:, :14], J[:, 14:] @ S])

    def c_jac():
        J = np.array(cfj(q, v, tau))
        return np.hstack([J[:, :14], J[:, 14:] @ S])

    J_np = _numpy_jacobian(model, q, v, u, contacts)
    err = np.abs(J_np - vm_jac()).max()
    qdd_np = mb.constrained_dynamics(model, q, v, u, contacts)[0]
    errc = np.abs(np.array(cf(q, v, tau)[0]).ravel() - qdd_np).max()
    compiled_name = "compiled" if cf.compiled else "NOT compiled: " + cf.message
    timings = [
        ("NumPy (recursive, Python floats)", lambda: mb.constrained_dynamics(model, q, v, u, contacts),
         lambda: _numpy_jacobian(model, q, v, u, contacts)),
        ("CasADi Function (SX, VM)", lambda: f(q, v, tau), vm_jac),
        (f"CasADi generated C ({compiled_name})", lambda: cf(q, v, tau), c_jac),
    ]
    rows = []
    for name, fd, jac in timings:
        numpy_route = "NumPy" in name
        rows.append({
            "case": label, "variant": name,
            "dynamics µs": f"{1e6 * median_seconds(fd, repeat=7, number=50 if numpy_route else 200):.1f}",
            "Jacobian µs": f"{1e6 * median_seconds(jac, repeat=5, number=5 if numpy_route else 50):.1f}",
        })
    rows += _batched_rows(label, (("CasADi Function (SX, VM)", f, fj),
                                  ("CasADi generated C", cf.function, cfj.function)), q, v, tau)
    facts = {"jacobian_build_s": jac_build, "jacobian_instructions": fj.n_instructions(), "compile_s": compile_j,
             "complex_step_vs_ad": err, "c_vs_numpy": errc, "jacobian_shape": J_np.shape}
    return rows, facts


def _check_line(label: str, facts: dict) -> str:
    return (f"{label}: Jacobian SX build {1e3 * facts['jacobian_build_s']:.0f} ms "
            f"({facts['jacobian_instructions']} instructions), C compile of the Jacobian {facts['compile_s']:.1f} s "
            f"(cached afterwards); complex-step vs AD Jacobian max diff {facts['complex_step_vs_ad']:.2e}; "
            f"C vs NumPy qdd max diff {facts['c_vs_numpy']:.2e}")


def _batched_rows(label, variants, q, v, tau, n_states=1000):
    """µs per state when a batch of states is evaluated in one call (Function.map).

    The Python-level calls are dominated by argument conversion; a batch shows the evaluation
    cost itself.
    """
    Q, V, T = (np.tile(x[:, None], (1, n_states)) for x in (q, v, tau))
    rows = []
    for name, fn, fjac in variants:
        fm, fjm = fn.map(n_states, "serial"), fjac.map(n_states, "serial")
        rows.append({
            "case": label, "variant": f"{name}, batched x{n_states} (per state)",
            "dynamics µs": f"{1e6 * median_seconds(lambda fm=fm: fm(Q, V, T), repeat=5) / n_states:.2f}",
            "Jacobian µs": f"{1e6 * median_seconds(lambda fjm=fjm: fjm(Q, V, T), repeat=5) / n_states:.2f}",
        })
    return rows


def measure() -> dict:
    """Construction times, per-call rows and the checks of both support cases."""
    model = five_link()
    construction, total = _construction_times(model)
    q, v, u = _state(model)
    tau = model.actuation @ u
    rows, facts = [], {}
    for contacts in (("foot1",), ("foot1", "foot2")):
        case_rows, facts[contacts] = _per_call_rows(model, contacts, q, v, u, tau)
        rows += case_rows
    return {"construction": construction, "total_s": total, "rows": rows, "facts": facts}


def main() -> None:
    m = measure()
    print("Symbolic construction of the five-link CasADi functions (fresh cache):")
    print_table(m["construction"], ["function", "build ms", "SX instructions"])
    for contacts, facts in m["facts"].items():
        print("\n" + _check_line("single support" if len(contacts) == 1 else "double support", facts))
    print("\nConstrained forward dynamics (q, v, u) -> (qdd, f_c), five-link, medians:")
    print_table(m["rows"], ["case", "variant", "dynamics µs", "Jacobian µs"])
    print(f"\nsymbolic construction total: {1e3 * m['total_s']:.0f} ms")


def doc_block(m: dict) -> str:
    """The measured part of docs/multibody.md's performance section, from one :func:`measure`."""
    cores = os.cpu_count() or 1
    load = os.getloadavg()[0]
    variants = list(dict.fromkeys(r["variant"] for r in m["rows"]))
    cell = {(r["case"], r["variant"]): r for r in m["rows"]}
    lines = [f"Medians of one run on {date.today():%Y-%m-%d}, {cores} cores at load average {load:.1f} "
             "(timings move with the load, by up to a factor 2 between runs on a shared machine):", "",
             "| variant | single support: dynamics µs | Jacobian µs | double support: dynamics µs | Jacobian µs |",
             "|---|---|---|---|---|"]
    for var in variants:
        one, two = cell[("single support", var)], cell[("double support", var)]
        lines.append(f"| {var} | {one['dynamics µs']} | {one['Jacobian µs']} | {two['dynamics µs']} | "
                     f"{two['Jacobian µs']} |")
    single, double = m["facts"][("foot1",)], m["facts"][("foot1", "foot2")]
    both = (single, double)
    lines += ["", (
        f"The Jacobians are {single['jacobian_shape'][0]}×{single['jacobian_shape'][1]} (single support) and "
        f"{double['jacobian_shape'][0]}×{double['jacobian_shape'][1]} (double support). The complex-step "
        "Jacobian of the NumPy route agrees with CasADi's AD Jacobian to "
        f"{max(f['complex_step_vs_ad'] for f in both):.1e}, generated C with NumPy to "
        f"{max(f['c_vs_numpy'] for f in both):.1e}. Symbolic construction of all five-link functions "
        f"(M, h, contact points, J_c, J̇_c v, forward dynamics, single- and double-support Contact Algorithm, "
        f"impact map) took {m['total_s']:.2f} s; a Jacobian function "
        f"{1e3 * min(f['jacobian_build_s'] for f in both):.0f}–{1e3 * max(f['jacobian_build_s'] for f in both):.0f}"
        " ms; compiling the Jacobians' C "
        f"{min(f['compile_s'] for f in both):.1f}–{max(f['compile_s'] for f in both):.1f} s (once: the library "
        "is cached by content hash)."
    )]
    return "\n".join(lines)


def write_doc(path: Path) -> None:
    """Replace the generated block of ``path`` with a fresh measurement (compiling into a fresh
    code-generation folder, so that the compile time is measured too)."""
    block = re.compile(r"(<!-- generated: performance [^>]*-->\n)(.*?)(\n<!-- end generated -->)", re.S)
    text = path.read_text(encoding="utf-8")
    if not block.search(text):
        raise SystemExit(f"no generated performance block in {path}")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["GAITFORGE_CODEGEN_DIR"] = tmp
        body = doc_block(measure())
    text = path.read_text(encoding="utf-8")  # again: the page may have been edited during the run
    write_text(path, block.sub(lambda mt: mt.group(1) + body + mt.group(3), text))


if __name__ == "__main__":
    if "--write-doc" in sys.argv:
        write_doc(Path(__file__).resolve().parents[1] / "docs" / "multibody.md")
    else:
        main()
