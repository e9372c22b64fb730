"""A problem file's JSON, read strictly (design/interfaces.md).

Beyond :func:`json.loads`: duplicate keys, NaN and Infinity, integers of more than
:data:`neurovm.limits.MAX_JSON_INT_DIGITS` digits, values nested more than
:data:`neurovm.limits.MAX_JSON_DEPTH` levels deep and files over
:data:`neurovm.limits.MAX_PROBLEM_FILE_BYTES` are refused, and every failure is one
NeurovmError line ``FILE: what is wrong``. :mod:`neurovm.blocks.problem` checks the value.
Standard library only.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

from neurovm import limits
from neurovm.atomic import read_at_most
from neurovm.errors import NeurovmError, show, show_path

SHOW_LIMIT = 40  # characters of an offending value quoted in a message


class _StrictJsonError(ValueError):
    """Valid-looking JSON that a problem file must not contain (duplicate keys, NaN)."""


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj:
            raise _StrictJsonError(f"duplicate key {key!r}")
        obj[key] = value
    return obj


def _no_constants(name: str) -> Any:
    raise _StrictJsonError(f"{name} is not a JSON number")


def _no_long_integers(text: str) -> int:
    # json would call int() on any number of digits; past 4,300 Python refuses (ValueError)
    if len(text.lstrip("-")) > limits.MAX_JSON_INT_DIGITS:
        raise _StrictJsonError(f"an integer of {len(text):,} digits is out of range")
    return int(text)


def _nested_too_deeply(value: Any, limit: int) -> bool:
    """Whether lists and objects nest more than ``limit`` levels (the value itself is level
    1), walked level by level without recursion (a 100,000-problem set in under a second)."""
    level = [value] if type(value) in (list, dict) else []
    depth = 1
    while level:
        if depth > limit:
            return True
        below: list = []
        for item in level:
            below.extend([c for c in (item.values() if type(item) is dict else item)
                          if type(c) is list or type(c) is dict])
        level, depth = below, depth + 1
    return False


def _too_deep(name: str) -> NeurovmError:
    return NeurovmError(f"{name}: not a valid problem file: nested more than "
                        f"{limits.MAX_JSON_DEPTH} levels deep (a problem set nests 4)")


def read_json(path: str | os.PathLike[str]) -> Any:
    """The JSON value of a problem file, read strictly; a one-line NeurovmError naming the
    file for anything else."""
    name = show_path(path)
    try:
        data = read_at_most(path, limits.MAX_PROBLEM_FILE_BYTES)
    except OSError as error:
        raise NeurovmError(f"{name}: cannot read: {error.strerror or error}") from None
    except ValueError:  # an embedded NUL
        raise NeurovmError(f"{name}: cannot read: not a valid path") from None
    if len(data) > limits.MAX_PROBLEM_FILE_BYTES:
        raise NeurovmError(f"{name}: larger than {limits.MAX_PROBLEM_FILE_BYTES // 2**20} MiB; "
                           "not a problem file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise NeurovmError(f"{name}: not JSON: the file is not UTF-8 text") from None
    if "\0" in text:  # (UTF-16 or UTF-32 without a BOM decodes, with NULs: fuzz16 C5)
        line = text[:text.index("\0")].count("\n") + 1
        raise NeurovmError(f"{name}: not JSON: a NUL byte at line {line} (UTF-16 or UTF-32 "
                           "text, or a binary file? save it as UTF-8)")
    try:
        value = json.loads(text, object_pairs_hook=_no_duplicate_keys,
                           parse_constant=_no_constants, parse_int=_no_long_integers)
    except _StrictJsonError as error:
        raise NeurovmError(f"{name}: not a valid problem file: {error}") from None
    except json.JSONDecodeError as error:
        hint = ("; an assembly program runs with `neurovm run FILE` (--trace for its trace)"
                if str(name).lower().endswith(".nasm") else "")
        raise NeurovmError(
            f"{name}: not JSON: {error.msg} at line {error.lineno} column {error.colno}{hint}"
        ) from None
    except RecursionError:  # (deeper than json.loads goes: the same words as below)
        raise _too_deep(name) from None
    if _nested_too_deeply(value, limits.MAX_JSON_DEPTH):  # (prob34 X1: a message naming a
        raise _too_deep(name)  # value some levels under json's limit could not render it)
    return value


def show_value(value: Any) -> str:
    """A short rendering of an offending value for a one-line message (of at most
    :data:`SHOW_LIMIT` characters)."""
    if isinstance(value, str):
        text = repr(value)
    else:
        try:
            text = json.dumps(value)
        except (TypeError, ValueError):
            text = show(value, 10 * SHOW_LIMIT)
        except RecursionError:  # (prob34 X1: a value nested past the recursion limit)
            return _nested_prefix(value)
    text = " ".join(text.split())  # never let a value break the message over lines
    return text if len(text) <= SHOW_LIMIT else text[: SHOW_LIMIT - 3] + "..."


def _nested_prefix(value: Any) -> str:
    """The opening brackets of a deeply nested list or object, cut as :func:`show_value` cuts."""
    opening = []
    while isinstance(value, (list, tuple, Mapping)) and value and len(opening) < SHOW_LIMIT:
        opening.append("{" if isinstance(value, Mapping) else "[")
        value = next(iter(value.values())) if isinstance(value, Mapping) else value[0]
    return "".join(opening)[: SHOW_LIMIT - 3] + "..."
