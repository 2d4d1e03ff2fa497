"""Field checks at the MAVLink message boundary (design.md §6.2, "Hostile input").

Every inbound field a handler turns into an integer, an index or a duration passes through
one of these small pure functions first, so that no value a peer can put on the wire (NaN,
±inf, 1e30, a negative count, a fraction where an id is meant) reaches ``int()``, an index,
arithmetic or an outbound packer. They return ``None`` for a value that is not acceptable;
the handler answers with the protocol's refusal (COMMAND_ACK DENIED, ...) and changes nothing.
"""

from __future__ import annotations

import math

__all__ = ["INT32_MAX", "MSG_ID_MAX", "integral", "finite"]

INT32_MAX = 2**31 - 1
#: The largest MAVLink 2 message id (24 bits).
MSG_ID_MAX = 2**24 - 1


def finite(x) -> float | None:
    """``x`` as a float if it is a finite real number, else None."""
    try:
        v = float(x)
    except (TypeError, ValueError, OverflowError):
        return None
    return v if math.isfinite(v) else None


def integral(x, lo: int, hi: int) -> int | None:
    """``x`` as an int if it is a finite whole number in [lo, hi], else None.

    A float parameter that carries an integer (a message id, a mode number, an index) must
    hold it exactly: 3.5 is refused, not truncated.
    """
    v = finite(x)
    if v is None or v != math.floor(v) or not lo <= v <= hi:
        return None
    return int(v)
