"""Names in one-line messages: the first few of a list and how many more, so a warning about a
thousand records stays one readable line."""

from __future__ import annotations

#: How many names a message shows before ``and k more``.
SHOWN = 3


def first_names(names: list[str]) -> str:
    """``a, b, c and k more`` (all of them when there are :data:`SHOWN` or fewer)."""
    more = f" and {len(names) - SHOWN} more" if len(names) > SHOWN else ""
    return ", ".join(names[:SHOWN]) + more


def counted(names: list[str], what: str) -> str:
    """``n <what>(s) (a, b, c and k more)``."""
    return f"{len(names)} {what}(s) ({first_names(names)})"
