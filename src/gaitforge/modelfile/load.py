"""Resolve a model spec (a built-in name or a ``.toml`` path) into parameters or a multibody model.

:func:`load_model` is the one entry point the command lines use: ``gaitforge natural
my_biped.toml`` and ``gaitforge walk --model my_biped.toml`` both end here. Every problem with a
file is one :class:`~gaitforge.errors.InputError` line naming the file, the field and the rule.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping

from .. import models as mb_models
from ..errors import InputError
from ..multibody.model import Model
from ..oscillation.params import MODELS as OSC_MODELS
from ..oscillation.params import FourLinkParams, Params, TwoLinkParams, make_params
from . import multibody_file, oscillation_file
from .checks import Source, show
from .multibody_file import MultibodyDescription

FAMILIES = ("oscillation", "multibody")
MAX_BYTES = 1 << 20  # a model file is a few kB; refuse to parse anything huge


@dataclass(frozen=True)
class BuiltinModel:
    """A model shipped with gaitforge: ``build(overrides)`` gives its params or description."""

    name: str
    family: str
    summary: str
    build: Callable[[Mapping[str, Any]], Params | MultibodyDescription]


def _multibody_builtin(factory) -> Callable[[Mapping[str, Any]], MultibodyDescription]:
    def build(overrides: Mapping[str, Any]) -> MultibodyDescription:
        known = tuple(inspect.signature(factory).parameters)
        if "overrides" in known:  # five_link/seven_link take FiveLinkParameters fields too
            known = tuple(k for k in known if k != "overrides") + tuple(
                f.name for f in dataclasses.fields(mb_models.FiveLinkParameters))
        src = Source(f"built-in {factory.__name__}")
        src.keys(dict(overrides), known, "override")
        return MultibodyDescription(factory(**overrides))
    return build


def builtin_models() -> dict[str, BuiltinModel]:
    """The built-in models by name: two Khan & Chen oscillation models, three Hardt et al. bipeds.

    >>> sorted(builtin_models())
    ['compass_gait', 'five_link', 'four-link', 'seven_link', 'two-link']
    """
    out = {
        "two-link": BuiltinModel("two-link", "oscillation", "Khan & Chen two-link (compass) biped, eq. 2",
                                 lambda o: make_params("two-link", o)),
        "four-link": BuiltinModel("four-link", "oscillation", "Khan & Chen four-link biped with knees, eq. 3",
                                  lambda o: make_params("four-link", o)),
        "five_link": BuiltinModel("five_link", "multibody", "Hardt et al. five-link biped, Table 1 (point feet)",
                                  _multibody_builtin(mb_models.five_link)),
        "compass_gait": BuiltinModel("compass_gait", "multibody", "compass-gait biped: two straight legs, hip mass",
                                     _multibody_builtin(mb_models.compass_gait)),
        "seven_link": BuiltinModel("seven_link", "multibody", "five-link biped plus feet (ankles, heel and toe)",
                                   _multibody_builtin(mb_models.seven_link)),
    }
    return out


def _builtin_key(name: str) -> str | None:
    table = builtin_models()
    for key in table:
        if key.replace("-", "_") == name.strip().lower().replace("-", "_"):
            return key
    return None


def is_model_file(spec: str) -> bool:
    """A spec names a file when it ends in ``.toml`` or contains a path separator."""
    return spec.lower().endswith(".toml") or os.sep in spec or "/" in spec


def example_path(name: str) -> Path:
    """Path of a shipped example file, e.g. ``example_path("two_link.toml")``."""
    return Path(str(resources.files("gaitforge") / "examples" / name))


def _locate(spec: str) -> Path:
    path = Path(spec)
    try:
        exists = path.exists()
    except OSError as exc:  # e.g. a name longer than the file system allows
        raise InputError(f"cannot read model file {spec}: {exc.strerror or exc}") from None
    if not exists:
        parts = Path(spec).parts
        if len(parts) == 2 and parts[0] == "examples" and example_path(parts[1]).is_file():
            return example_path(parts[1])  # the shipped copy, wherever gaitforge is installed
    return path


def read_document(spec: str) -> dict[str, Any]:
    """Parse a TOML file; unreadable or malformed input is one line with the file (and line/column)."""
    src = Source(spec)
    path = _locate(spec)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        src.fail("", "no such file")
    except IsADirectoryError:
        src.fail("", "is a directory, not a model file")
    except OSError as exc:
        src.fail("", f"cannot read: {exc.strerror or exc}")
    if len(raw) > MAX_BYTES:
        src.fail("", f"larger than {MAX_BYTES} bytes; not a model file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        src.fail("", f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        src.fail("", f"malformed TOML: {str(exc).splitlines()[0]}")
    except RecursionError:  # deeply nested arrays exhaust tomllib's recursion
        src.fail("", "malformed TOML: nested too deeply")


def describe(doc: Mapping[str, Any], src: Source, overrides: Mapping[str, Any] | None = None
             ) -> Params | MultibodyDescription:
    """Build the model a parsed document describes (its ``[model] family`` decides which)."""
    if "model" not in doc:
        src.fail("", "missing the [model] table (with family = \"oscillation\" or \"multibody\")")
    head = src.table(doc["model"], "[model]")
    family = src.string(src.require(head, "family", "[model]"), "[model]", "family", FAMILIES)
    if family == "oscillation":
        return oscillation_file.read(doc, src, overrides)
    if "urdf" in head:  # bodies and joints from a URDF next to the file (modelfile/urdf.py)
        from . import urdf

        doc = urdf.expand(doc, src, _locate(src.name).parent)
    if overrides:
        doc = multibody_file.apply_overrides(dict(doc), overrides, src)
    return multibody_file.read(doc, src)


def load_model(spec: str, overrides: Mapping[str, Any] | None = None) -> Params | MultibodyDescription:
    """Load a built-in model by name or a model file by path.

    Parameters
    ----------
    spec : str
        A name of :func:`builtin_models` (``two-link``, ``five_link``, ...; ``-`` and ``_`` are
        interchangeable) or a path to a ``.toml`` model file (``examples/NAME.toml`` also finds
        the shipped examples).
    overrides : mapping, optional
        Parameter changes: paper symbols for oscillation models (``k_o``), factory keywords
        for built-in multibody models (``thigh_mass``), ``gravity``, a ``[walking]`` key or
        ``BODY.FIELD`` for multibody files (``torso.mass``).

    Returns
    -------
    TwoLinkParams or FourLinkParams or MultibodyDescription

    Raises
    ------
    InputError
        One line naming the file (or built-in), the field and the rule broken.

    >>> load_model("two-link", {"k_o": 100}).k_o
    100.0
    >>> load_model("compass_gait").model.joint_names
    ('phi', 'x', 'y', 'h')
    """
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"model must be a built-in name or a .toml file, got {show(spec)}")
    overrides = dict(overrides or {})
    if is_model_file(spec):
        return describe(read_document(spec), Source(spec), overrides)
    key = _builtin_key(spec)
    if key is None:
        raise InputError(f"unknown model {spec!r} (built-in: {', '.join(builtin_models())}; or a .toml model file)")
    return builtin_models()[key].build(overrides)


def load_oscillation_params(spec: str, overrides: Mapping[str, Any] | None = None) -> Params:
    """:func:`load_model` for the Khan & Chen commands: refuses a multibody model in one line."""
    if isinstance(spec, str) and not is_model_file(spec) and _builtin_key(spec) is None:
        choices = " or ".join(OSC_MODELS)
        raise InputError(f"unknown model {spec!r} (choose {choices}, or an oscillation .toml model file)")
    out = load_model(spec, overrides)
    if not isinstance(out, (TwoLinkParams, FourLinkParams)):
        raise InputError(f"{spec}: is a multibody model; this command needs an oscillation model "
                         f"({', '.join(OSC_MODELS)} or a file with family = \"oscillation\")")
    return out


def resolve_multibody_model(spec: str, overrides: Mapping[str, Any] | None = None) -> MultibodyDescription:
    """:func:`load_model` for the walking commands: refuses an oscillation model in one line.

    >>> resolve_multibody_model("five_link").model.nq
    7
    """
    if isinstance(spec, str) and not is_model_file(spec) and _builtin_key(spec) is None:
        raise InputError(f"unknown model {spec!r} (choose five_link, compass_gait, seven_link, "
                         "or a multibody .toml model file)")
    out = load_model(spec, overrides)
    if not isinstance(out, MultibodyDescription):
        raise InputError(f"{spec}: is an oscillation model; this command needs a multibody model "
                         f"(five_link, compass_gait, seven_link or a file with family = \"multibody\")")
    return out


def dump_model(model_or_params: Params | Model | MultibodyDescription, name: str | None = None) -> str:
    """TOML text of a model that :func:`load_model` reads back to an equal one.

    >>> text = dump_model(load_model("four-link"))
    >>> import tomllib; tomllib.loads(text)["parameters"]["m2"]
    20.0
    """
    obj = model_or_params
    if isinstance(obj, (TwoLinkParams, FourLinkParams)):
        return oscillation_file.dump(obj, name)
    if isinstance(obj, Model):
        obj = MultibodyDescription(obj)
    if isinstance(obj, MultibodyDescription):
        return multibody_file.dump(obj)
    raise TypeError("dump_model expects oscillation parameters, a Model or a MultibodyDescription, "
                    f"got {type(obj).__name__}")


def loads_model(text: str, source: str = "<text>", overrides: Mapping[str, Any] | None = None
                ) -> Params | MultibodyDescription:
    """Load a model from TOML text (``source`` names it in messages)."""
    src = Source(source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        src.fail("", f"malformed TOML: {str(exc).splitlines()[0]}")
    return describe(doc, src, overrides)
