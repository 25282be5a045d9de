"""Field declarations and strict value checks shared by every parameter file.

The config (:mod:`ctem.config`) and the countability file (:mod:`ctem.countability`)
both read TOML tables into checked values. The checks live here, in one place that
both import, so that neither module imports the other:

* :func:`param` declares a dataclass field with its unit, description and range;
* :func:`check_value` checks one value against a type annotation and a range, strictly
  (a TOML string is never a number, a boolean never a number, an array never a string);
* :func:`check_keys` refuses an unknown key of a table, with a "did you mean"
  suggestion (:func:`suggest`).

Every failure is a one-line :class:`ctem.errors.UserError` naming the field
(``surface.pixel_size_m``) and the allowed range. Owns no physics.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import tomllib
import types
import typing
from dataclasses import field
from pathlib import Path

from ctem.errors import UserError

_MISSING = dataclasses.MISSING


def param(default=_MISSING, *, doc: str, unit: str = "", gt=None, ge=None, lt=None, le=None,
          choices=None, default_factory=_MISSING, path: bool = False):
    """Declare a config field with its unit, description and allowed range.

    Parameters
    ----------
    default : object
        Default value (omit for a required field).
    doc : str
        One-line description.
    unit : str
        SI unit of the value ("" for dimensionless).
    gt, ge, lt, le : float, optional
        Bounds: value > gt, >= ge, < lt, <= le (for a tuple field, of each element).
    choices : sequence, optional
        The allowed values.
    path : bool
        The value is a file path that must exist (relative paths are taken relative
        to the config file's folder).
    """
    meta = {"doc": doc, "unit": unit, "gt": gt, "ge": ge, "lt": lt, "le": le,
            "choices": tuple(choices) if choices is not None else None, "path": path}
    if default_factory is not _MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def suggest(word: str, candidates) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest candidate, or ``""``.

    Examples
    --------
    >>> suggest("pixel_sise_m", ["pixel_size_m", "grid_size"])
    " (did you mean 'pixel_size_m'?)"
    """
    close = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def check_keys(where: str, data, allowed, *, kind: str = "key") -> None:
    """Refuse a non-table `data` or a key of it that is not in `allowed`.

    `kind` is ``"key"`` or ``"section"`` (a section is shown as ``[name]``).

    Examples
    --------
    >>> check_keys("surface", {"grid_sise": 1}, ["grid_size"])
    Traceback (most recent call last):
    ...
    ctem.errors.UserError: surface: unknown key 'grid_sise' (did you mean 'grid_size'?); allowed: grid_size
    """
    if not isinstance(data, dict):
        raise UserError(f"{where}: must be a table (got {type(data).__name__})")
    allowed = list(allowed)
    for key in data:
        if key not in allowed:
            shown = f"[{key}]" if kind == "section" else f"'{key}'"
            raise UserError(f"{where}: unknown {kind} {shown}{suggest(key, allowed)}; "
                            f"allowed: {', '.join(map(str, allowed))}")


def range_text(meta) -> str:
    """The bounds of a field's metadata as text, e.g. ``"> 0.0 and <= 1000000.0"``."""
    parts = []
    for key, sign in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if meta.get(key) is not None:
            parts.append(f"{sign} {meta[key]}")
    return " and ".join(parts)


def base_type(tp):
    """Return (python_type, optional) for an annotation like ``float | None``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else tuple(args)), True
    return tp, False


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, numbers.Integral)


def _is_real(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, numbers.Real)


def _check_scalar(name: str, value, base, meta):
    if base is float:
        if not _is_real(value):
            raise UserError(f"{name}: must be a number (got {value!r})")
        value = float(value)
        if not math.isfinite(value):
            raise UserError(f"{name}: must be a finite number (got {value!r})")
    elif base is int:
        if not (_is_int(value) or (_is_real(value) and float(value).is_integer())):
            raise UserError(f"{name}: must be an integer (got {value!r})")
        value = int(value)
    elif base is bool:
        if not isinstance(value, bool):
            raise UserError(f"{name}: must be true or false (got {value!r})")
    elif base is str:
        if not isinstance(value, str):
            raise UserError(f"{name}: must be a string (got {value!r})")
    if base in (int, float):
        bad = ((meta.get("gt") is not None and not value > meta["gt"])
               or (meta.get("ge") is not None and not value >= meta["ge"])
               or (meta.get("lt") is not None and not value < meta["lt"])
               or (meta.get("le") is not None and not value <= meta["le"]))
        if bad:
            raise UserError(f"{name}: must be {range_text(meta)} (got {value})")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise UserError(f"{name}: must be one of {', '.join(map(str, choices))} (got {value!r})"
                        f"{suggest(value, choices)}")
    return value


def check_value(name: str, value, tp, meta=None):
    """Check one value against the annotation `tp` and the bounds in `meta`; return it.

    Strict: a number must be an int or float (not a bool, not a string), an integer
    may be given as an integral float (``1e6``), a bool must be ``true``/``false``, a
    string a string. A ``tuple[float, ...]`` (or ``tuple[float, float]``) annotation
    needs an array whose every element passes the element check (its length too, for
    a fixed-length tuple); the bounds apply to each element.

    Raises
    ------
    UserError
        One line naming `name` (and the element index for a tuple).

    Examples
    --------
    >>> check_value("score.threshold", 1, float, {"gt": 0.0, "le": 1.0})
    1.0
    >>> check_value("depth_ratio.coefficients", "123", tuple[float, float, float])
    Traceback (most recent call last):
    ...
    ctem.errors.UserError: depth_ratio.coefficients: must be an array of 3 numbers (got '123')
    """
    meta = meta or {}
    base, optional = base_type(tp)
    if value is None:
        if optional:
            return None
        raise UserError(f"{name}: is required")
    if typing.get_origin(base) is tuple:
        args = typing.get_args(base)
        variadic = len(args) == 2 and args[1] is Ellipsis
        item = args[0] if args else float
        what = "numbers" if item in (int, float) else "values"
        if not isinstance(value, (list, tuple)):
            want = f"an array of {what}" if variadic else f"an array of {len(args)} {what}"
            raise UserError(f"{name}: must be {want} (got {value!r})")
        if not variadic and len(value) != len(args):
            raise UserError(f"{name}: must have {len(args)} {what} (got {len(value)})")
        elem = {k: meta.get(k) for k in ("gt", "ge", "lt", "le", "choices")}
        return tuple(_check_scalar(f"{name}[{i}]", v, item if variadic else args[i], elem)
                     for i, v in enumerate(value))
    return _check_scalar(name, value, base, meta)


def read_text(path, *, what: str) -> str:
    """The UTF-8 text of the file `path`; `what` ("config", "counts") names it in errors.

    Raises
    ------
    UserError
        One line naming the file: missing, a folder, unreadable or not UTF-8 (every
        text file of interfaces.md is UTF-8).
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what}: {path} {'is a folder, not a file' if path.is_dir() else 'does not exist'}")
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise UserError(f"{what}: {path} cannot be read ({exc.strerror or exc.__class__.__name__})") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{what}: {path} is not UTF-8 text (byte {exc.start})") from None


def read_toml(path, *, what: str) -> dict:
    """Parse the TOML file `path`; `what` ("config", "countability file") names it in errors.

    Raises
    ------
    UserError
        One line naming the file: as :func:`read_text`, or not TOML.
    """
    text = read_text(path, what=what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{what} {path}: not valid TOML ({exc})") from None


__all__ = ["param", "suggest", "check_keys", "check_value", "range_text", "base_type", "read_text", "read_toml"]
