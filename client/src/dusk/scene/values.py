"""The machinery under the scene classes: JSON names, field kinds, checks.

Every class of :mod:`dusk.scene` is a :func:`json_object`: a keyword-only
dataclass whose fields are the JSON object's fields in snake_case, each
``None`` (unset, so not written and left to the renderer's default) unless
given. Its constructor also takes the JSON's own camelCase names
(``timeOfDay`` for ``time_of_day``) and refuses any other name with a
:class:`TypeError` that names it, as the renderer refuses unknown fields.

A field's *kind* (:func:`vec3`, :func:`number`, :func:`rotations`, ...)
turns its Python value into JSON (tuples into lists) and refuses values of
the wrong shape or type with a :class:`SceneError` naming the JSON path,
e.g. ``camera.pos: expected [x, y, z], got (0, 1)``. Ranges are not
checked here: the renderer checks them and names the field just as well
(:func:`albedo`, a reflectance in [0, 1], is the one exception).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar, dataclass_transform

T = TypeVar("T")

#: Turns a field's Python value into JSON; the second argument is the value's
#: JSON path, for error messages.
Kind = Callable[[Any, str], Any]

#: A point, vector or colour: any sequence of three numbers.
Vec3 = Sequence[float]


class SceneError(ValueError):
    """A scene value that cannot be right, with the JSON path of the value."""


@functools.cache
def camel(name: str) -> str:
    """``time_of_day`` as ``timeOfDay``, the JSON's spelling (serde's camelCase)."""
    head, *rest = name.split("_")
    return head + "".join(part[:1].upper() + part[1:] for part in rest)


def json_field(
    *,
    default: Any = dataclasses.MISSING,
    default_factory: Any = dataclasses.MISSING,
    kind: Kind | None = None,
) -> Any:
    """A field of a :func:`json_object`; without a default it is required."""
    return dataclasses.field(
        default=default,
        default_factory=default_factory,
        metadata={"kind": kind or plain},
    )


@dataclass_transform(kw_only_default=True, field_specifiers=(json_field,))
def json_object(cls: type[T]) -> type[T]:
    """Make ``cls`` a keyword-only dataclass that also takes camelCase names.

    The constructor checks every value's kind at once, so a wrong value is
    reported where the script wrote it. A class may define
    ``_check(self, where)`` for checks across its fields.
    """
    cls = dataclasses.dataclass(kw_only=True)(cls)
    by_name: dict[str, str] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        by_name[f.name] = f.name
        by_name[camel(f.name)] = f.name
    original = cls.__init__

    @functools.wraps(original)
    def __init__(self: Any, **kwargs: Any) -> None:
        renamed: dict[str, Any] = {}
        for key, value in kwargs.items():
            target = by_name.get(key)
            if target is None:
                raise TypeError(unknown_field(cls.__name__, key, json_names(cls)))
            if target in renamed:
                raise TypeError(
                    f"{cls.__name__}(): {target!r} given twice "
                    f"(as {target!r} and {camel(target)!r})"
                )
            renamed[target] = value
        original(self, **renamed)
        to_json(self, cls.__name__)

    cls.__init__ = __init__  # type: ignore[method-assign]
    return cls


def json_names(cls: type) -> list[str]:
    """The JSON names of a json_object's fields, in order."""
    return [camel(f.name) for f in dataclasses.fields(cls)]


def unknown_field(owner: str, key: str, names: Sequence[str]) -> str:
    """``Sky(): unknown field 'timeofday'; did you mean 'timeOfDay'? ...``."""
    lowered = {name.lower(): name for name in names}
    close = difflib.get_close_matches(key, names, n=1) or [
        lowered[m]
        for m in difflib.get_close_matches(key.lower().replace("_", ""), lowered, n=1)
    ]
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"{owner}(): unknown field {key!r}{hint} (fields: {', '.join(names)})"


def to_json(obj: Any, where: str, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """A json_object as a JSON object: its set fields, camelCase, converted.

    ``where`` is the object's JSON path; fields named in ``skip`` are left
    for the caller to convert.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if value is None:
            continue
        name = camel(f.name)
        kind: Kind = f.metadata.get("kind", plain)
        out[name] = kind(value, f"{where}.{name}" if where else name)
    check = getattr(obj, "_check", None)
    if check is not None:
        check(where)
    return out


# ------------------------------------------------------------------ kinds


def plain(value: Any, where: str) -> Any:
    """Any JSON value: numbers, strings, booleans, lists and objects of them."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Real):
        return number(value, where)
    if isinstance(value, Mapping):
        return {str(k): plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, Sequence):
        return [plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_json(value, where)
    raise SceneError(f"{where}: {type(value).__name__} is not a JSON value")


def number(value: Any, where: str) -> int | float:
    """A finite number; integers stay integers (``5``, not ``5.0``)."""
    kind = type(value)
    if kind is int:
        return int(value)
    if kind is float and math.isfinite(value):
        return float(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(f"{where}: expected a number, got {value!r}")
    if isinstance(value, numbers.Integral):
        return int(value)
    x = float(value)
    if not math.isfinite(x):
        raise SceneError(f"{where}: {x} is not a finite number")
    return x


def integer(value: Any, where: str) -> int:
    """A whole number (``3``, not ``3.0``: the renderer wants integers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise SceneError(f"{where}: expected an integer, got {value!r}")
    return int(value)


def boolean(value: Any, where: str) -> bool:
    """``True`` or ``False``."""
    if not isinstance(value, bool):
        raise SceneError(f"{where}: expected true or false, got {value!r}")
    return value


def string(value: Any, where: str) -> str:
    """A string."""
    if not isinstance(value, str):
        raise SceneError(f"{where}: expected a string, got {value!r}")
    return value


def choice(*names: str) -> Kind:
    """One of ``names`` (the renderer's enums: an ease, a sky method)."""

    def convert(value: Any, where: str) -> str:
        if value not in names:
            close = difflib.get_close_matches(str(value), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise SceneError(
                f"{where}: unknown value {value!r}{hint} "
                f"(one of {', '.join(map(repr, names))})"
            )
        return str(value)

    return convert


def vec3(value: Any, where: str) -> list[int | float]:
    """Three numbers: a point, a vector or a linear RGB colour."""
    items = _items(value)
    if items is None or len(items) != 3:
        raise SceneError(f"{where}: expected [x, y, z], got {short(value)}")
    return [number(x, f"{where}[{i}]") for i, x in enumerate(items)]


def albedo(value: Any, where: str) -> int | float | list[int | float]:
    """A reflectance: a number (grey) or [r, g, b], each in [0, 1].

    Unlike the other kinds this checks the range, so that a script's
    mistake is named before anything is rendered or submitted.
    """
    if _is_number(value):
        return _unit(number(value, where), where)
    items = _items(value)
    if items is None or len(items) != 3:
        raise SceneError(f"{where}: expected a number or [r, g, b], got {short(value)}")
    return [
        _unit(number(x, f"{where}[{i}]"), f"{where}[{i}]") for i, x in enumerate(items)
    ]


def _unit(x: int | float, where: str) -> int | float:
    if not 0 <= x <= 1:
        raise SceneError(f"{where}: must be in [0, 1], got {x!r}")
    return x


def _items(value: Any) -> list[Any] | None:
    """A list's or tuple's (or numpy array's) items; None for anything else."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        return None
    return list(value)


def scale(value: Any, where: str) -> int | float | list[int | float]:
    """``sca``: a number (uniform) or [x, y, z]."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return number(value, where)
    try:
        return vec3(value, where)
    except SceneError:
        raise SceneError(
            f"{where}: expected a number or [x, y, z], got {short(value)}"
        ) from None


_ROT = 'expected (axis, degrees) or a list of them, axis "x", "y", "z" or [x, y, z]'


def rotations(value: Any, where: str) -> list[Any]:
    """``rot``: ``("y", 20)`` or ``[("y", 90), ("x", 10)]``, shape kept.

    As in the renderer, a pair whose second item is a number is one
    rotation; anything else is a list of them, applied in order.
    """
    items = _items(value)
    if items is None:
        raise SceneError(f"{where}: {_ROT}, got {short(value)}")
    if len(items) == 2 and _is_number(items[1]):
        return _rotation(items, where)
    return [_rotation(item, f"{where}[{i}]") for i, item in enumerate(items)]


def _rotation(pair: Any, where: str) -> list[Any]:
    items = _items(pair)
    if items is None or len(items) != 2:
        raise SceneError(f"{where}: {_ROT}, got {short(pair)}")
    axis, degrees = items
    if isinstance(axis, str):
        if axis not in ("x", "y", "z", "X", "Y", "Z"):
            raise SceneError(f"{where}: unknown axis {axis!r}; {_ROT}")
        axis_json: Any = axis
    else:
        axis_json = vec3(axis, f"{where}[0]")
    return [axis_json, number(degrees, f"{where}[1]")]


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def nested(cls: type[Any]) -> Kind:
    """A value of the json_object ``cls``, or a mapping of its fields."""

    def convert(value: Any, where: str) -> dict[str, Any]:
        if isinstance(value, Mapping):
            value = cls(**value)
        if not isinstance(value, cls):
            raise SceneError(
                f"{where}: expected a {cls.__name__}, got {type(value).__name__}"
            )
        return to_json(value, where)

    return convert


def short(value: Any) -> str:
    """``repr(value)``, cut to 60 characters, for error messages."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
