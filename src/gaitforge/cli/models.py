"""``gaitforge models``: the built-in models, and any model as an editable TOML file.

``gaitforge models`` lists the built-in models of both families with their main parameters and
the shipped example files; ``gaitforge models --show NAME`` prints one (a built-in name or a
``.toml`` file, checked on the way) as a model file that ``load_model`` reads back to an equal
model. See ``docs/model_files.md``.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

from ._common import add_output_flags, add_set_flag, emit, parse_overrides


def _summary(obj) -> dict:
    """Main parameters of params or a multibody description, JSON-able."""
    from ..modelfile import MultibodyDescription

    if isinstance(obj, MultibodyDescription):
        m = obj.model
        return {"nq": m.nq, "bodies": list(m.body_names), "total_mass_kg": m.total_mass,
                "coordinates": list(m.joint_names), "actuated": list(m.actuated_names),
                "contacts": list(m.contact_names), "gravity": m.gravity}
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def _short(family: str, s: dict) -> str:
    if family == "multibody":
        return (f"{s['nq']} coordinates ({', '.join(s['coordinates'])}), {len(s['bodies'])} bodies, "
                f"{s['total_mass_kg']:g} kg, contacts {', '.join(s['contacts'])}")
    keys = [k for k in ("m", "m1", "m2", "l", "b", "k_o", "alpha") if k in s]
    return ", ".join(f"{k}={s[k]:.4g}" for k in keys)


def _examples() -> list[str]:
    folder = resources.files("gaitforge") / "examples"
    return sorted(f"examples/{p.name}" for p in folder.iterdir() if p.name.endswith(".toml"))


def _list(args) -> int:
    from ..modelfile import builtin_models

    rows = []
    for name, b in builtin_models().items():
        rows.append({"name": name, "family": b.family, "summary": b.summary, "parameters": _summary(b.build({}))})
    payload = {"models": rows, "examples": _examples()}

    def render(d):
        lines = ["built-in models (gaitforge models --show NAME prints one as an editable TOML file):"]
        for r in d["models"]:
            lines.append(f"  {r['name']:<13}{r['family']:<12}{r['summary']}")
            lines.append(f"  {'':<25}{_short(r['family'], r['parameters'])}")
        lines.append("example model files (usable wherever a model name is):")
        lines += [f"  {e}" for e in d["examples"]]
        return "\n".join(lines)

    emit(payload, args.json, render)
    return 0


def _show(args) -> int:
    from ..modelfile import MultibodyDescription, dump_model, load_model

    obj = load_model(args.show, parse_overrides(args.overrides))
    text = dump_model(obj)
    family = "multibody" if isinstance(obj, MultibodyDescription) else "oscillation"
    payload = {"model": args.show, "family": family, "parameters": _summary(obj), "toml": text}
    emit(payload, args.json, lambda d: d["toml"])
    return 0


def _run(args) -> int:
    from ..errors import InputError

    if args.show is None and args.overrides:
        raise InputError("--set applies to --show NAME only")
    return _show(args) if args.show is not None else _list(args)


def register(subparsers) -> None:
    sp = subparsers.add_parser("models", help="list the built-in models; --show NAME prints one as a TOML model file")
    sp.add_argument("--show", metavar="NAME", default=None,
                    help="a built-in model name or a .toml file: print it as a model file (checked, normalised)")
    add_set_flag(sp)
    add_output_flags(sp)
    sp.set_defaults(func=_run)
