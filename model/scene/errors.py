"""The error a user can fix, and how values appear in its messages: kept apart so
that every layer can raise it without importing the layers above."""
import reprlib


class SceneError(ValueError):
    """A scene (or a parameter set on it) is invalid; the message says how to fix it."""


# Values in messages: short and on one line, whatever a file or a master sends.
_repr = reprlib.Repr()
_repr.maxstring = _repr.maxother = 60
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 4
_repr.maxlevel = 2
_repr.maxlong = 40


def show(value):
    """A value as a message shows it (TOML's spelling of booleans)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return _repr.repr(value)


def printable(name):
    """A name as a message shows it: as is if it is printable and short, else quoted."""
    if isinstance(name, str) and name.isprintable() and len(name) <= 80:
        return name
    return show(name)


def quoted(name):
    """A name in quotes, as a message shows it."""
    shown = printable(name)
    return f"'{shown}'" if shown is name else shown
