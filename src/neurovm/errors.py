"""The one exception type for errors a user can cause.

The CLI prints ``str(error)`` on one line and exits with status 2. Messages name the file,
line and what to change where that is known (``FILE:LINE:COL: message``).
"""

from __future__ import annotations


class NeurovmError(Exception):
    """A user-caused error: bad program, bad problem file, codec too small, bad flag value."""


class ProblemWarning(UserWarning):
    """A problem a command takes but the restacking program cannot solve (e.g. drawn by
    ``render``); the CLI prints it on one line, ``neurovm: warning: ...``."""


# --------------------------------------------------------------------------- one-line text
# Messages quote what the user gave them; these keep every quote on one short line.

_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def one_line(text: str, limit: int | None = None) -> str:
    """``text`` with line breaks and other control characters escaped, cut to ``limit``."""
    from neurovm.limits import MESSAGE_LIMIT

    limit = MESSAGE_LIMIT if limit is None else limit
    out = "".join(
        _ESCAPES.get(ch, ch) if ch.isprintable() or ch == " " else _ESCAPES.get(ch, repr(ch)[1:-1])
        for ch in (text if len(text) <= 4 * limit else text[: 4 * limit])
    )
    if len(out) > limit or len(text) > 4 * limit:
        out = out[: limit - 40] + f"... ({len(text):,} characters, cut)"
    return out


def show(value: object, limit: int | None = None) -> str:
    """A short one-line rendering of an offending value: ``repr``, escaped and cut."""
    from neurovm.limits import SHOW_LIMIT

    limit = SHOW_LIMIT if limit is None else limit
    if isinstance(value, (str, bytes)) and len(value) > 4 * limit:
        value = value[: 4 * limit]
        cut = True
    else:
        cut = False
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr itself fails
        text = f"<{type(value).__name__}>"
    text = one_line(text, 10 * limit)
    if cut or len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def escaped_bytes(text: str) -> str:
    """``text`` with the undecodable bytes of a file name (``os.fsdecode``'s surrogate
    escapes) written as ``\xff``; unchanged where it holds a lone surrogate of no byte."""
    try:
        return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:
        return text


def show_path(path: object) -> str:
    """A path for a message: as it is when plain, quoted (escaped) when it holds spaces,
    line breaks or control characters, cut in the middle when very long."""
    import os

    try:
        text = os.fspath(path)  # type: ignore[arg-type]
    except TypeError:
        text = str(path)
    if isinstance(text, bytes):  # (as a str name of those bytes: quoted, with \xff)
        text = os.fsdecode(text)
    # a name's undecodable bytes as \xff, as tune-table's rows show them (fuzz23 C7: the
    # same folder was 'tq\udcff' here), quoted: an odd name (fuzz18 C2)
    odd = escaped_bytes(text)
    plain = text != "" and text.isprintable() and not any(ch.isspace() for ch in text)
    shown = text if plain else repr(text)
    if odd != text and odd.isprintable():  # (fuzz25 C5: one with a quote too)
        shown = f"'{odd}'" if "'" not in odd else f'"{odd}"' if '"' not in odd else repr(odd)
    if len(shown) > 160:
        shown = shown[:80] + "..." + shown[-60:]
    return shown


def counted(n: int, noun: str) -> str:
    """``1 trial``, ``2 trials``: a count and its noun, in the singular for one."""
    return f"{n} {noun}{'' if n == 1 else 's'}"
