"""The configuration reference (``docs/config.md``), generated from the models themselves.

``python -m bench.config.reference > docs/config.md`` regenerates it; a test keeps the file
equal to what this module prints, so the reference cannot drift from the code.
"""

from __future__ import annotations

import inspect
import math
import types
from typing import Any, Literal, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from bench.config.schema import Config

HEADER = """# Configuration reference

Every key of every table, generated from the models (`python -m bench.config.reference`).
Units are in the key names. A table that a file leaves out takes these defaults; `motor`,
`vehicle`, `bench` and `protocol` are only present when a file gives them. Unknown keys, wrong
types, missing required keys, out-of-range values, nan and inf are refused (exit 3). Any key can
be overridden on the command line: `--set table.key=value`.
"""


def _model_of(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The model class inside an annotation (``X``, ``X | None``, ``tuple[X, ...]``), and
    whether it is an array of tables."""
    if inspect.isclass(annotation) and issubclass(annotation, BaseModel):
        return annotation, False
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        for arg in get_args(annotation):
            model, many = _model_of(arg)
            if model is not None:
                return model, many
    if origin is dict:  # a table of tables by name: [path.NAME]
        model, _ = _model_of(get_args(annotation)[1])
        return model, False
    if origin is tuple:
        args = [a for a in get_args(annotation) if a is not Ellipsis]
        if len(args) == 1:
            model, _ = _model_of(args[0])
            return model, model is not None
    return None, False


def _type_name(annotation: Any) -> str:
    if get_origin(annotation) is Literal:
        return "one of " + ", ".join(f"`{a}`" for a in get_args(annotation))
    text = getattr(annotation, "__name__", None) if get_origin(annotation) is None else None
    text = text or str(annotation)
    for noise in ("typing.", "sim.parameters.", "bench.config.sections.", "sim.faults."):
        text = text.replace(noise, "")
    return text.replace("NoneType", "None").replace("|", "or")


def _bounds(metadata: list[Any]) -> str:
    signs = {Gt: ("> ", "gt"), Ge: (">= ", "ge"), Lt: ("< ", "lt"), Le: ("<= ", "le")}
    parts = []
    for item in metadata:
        for kind, (sign, attr) in signs.items():
            if isinstance(item, kind):
                parts.append(f"{sign}{getattr(item, attr):g}")
    return ", ".join(parts)


def _default(field: Any) -> str:
    if field.is_required():
        return "required"
    value = field.default
    if value is PydanticUndefined or isinstance(value, BaseModel):
        return "(table)"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    return "none" if value is None else str(value)


def _table(path: str, model: type[BaseModel], many: bool, lines: list[str]) -> None:
    heading = f"[[{path}]]" if many else f"[{path}]"
    doc = inspect.cleandoc(model.__doc__ or "").split("\n\n")[0].replace("\n", " ")
    lines += ["", f"## `{heading}`", "", doc, "", "| key | type | default | allowed |",
              "|---|---|---|---|"]
    nested = []
    for name, field in model.model_fields.items():
        sub, sub_many = _model_of(field.annotation)
        if sub is not None:
            named = get_origin(field.annotation) is dict
            sub_path = f"{path}.{name}.NAME" if named else f"{path}.{name}"
            nested.append((sub_path, sub, sub_many))
            lines.append(f"| `{name}` | table | | see `[{sub_path}]` |")
            continue
        lines.append(f"| `{name}` | {_type_name(field.annotation)} | {_default(field)} | "
                     f"{_bounds(field.metadata)} |")
    for sub_path, sub, sub_many in nested:
        _table(sub_path, sub, sub_many, lines)


def reference() -> str:
    """The whole reference as Markdown."""
    lines = [HEADER.rstrip()]
    for name, field in Config.model_fields.items():
        model, many = _model_of(field.annotation)
        if model is not None:
            _table(name, model, many, lines)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(reference(), end="")
