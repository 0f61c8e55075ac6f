"""The jinja2 environment every generated script or deck is rendered with.

Templates live in `adapters/templates/`. Numbers enter a template only through the
filters `f` (a finite float, written with full precision) and `i` (an int); any
other value is refused, so no case text can become code.
"""

import math

import jinja2

from scarab.errors import NotSupportedError


def float_literal(value):
    """A number as a float literal with full precision (nothing else passes)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise NotSupportedError(f"not a finite number: {value!r}")
    return repr(float(value))


def int_literal(value):
    if isinstance(value, bool) or not isinstance(value, int):
        raise NotSupportedError(f"not an integer: {value!r}")
    return repr(value)


def environment():
    """A strict environment over the package's templates, with the `f` and `i` filters."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("scarab.adapters", "templates"),
        undefined=jinja2.StrictUndefined, keep_trailing_newline=True, autoescape=False,
    )
    env.filters["f"] = float_literal
    env.filters["i"] = int_literal
    return env
