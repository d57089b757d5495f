"""URDF text for gmpp's writers: the two number formats and the element strings, so every generated URDF spells
a value and a tag the same way.

Writers that build a document from nothing (object URDFs, procedural grippers) join these strings line by line;
writers that edit a parsed URDF (the simulation's hand URDF, the normalised hand URDF) keep lxml and take only
the number format from here.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def float_text(value) -> str:
    """Shortest round-trip text of a float: it reads back to the same float64 (simulation and object URDFs)."""
    return repr(float(value))


def fixed_float_text(value) -> str:
    """Fixed-precision float text (8 significant digits, no negative zero): same value, same bytes (the
    procedural grippers, whose URDF bytes are part of the demo's inputs)."""
    text = f"{float(value):.8g}"
    return "0" if text == "-0" else text


def vector_text(values, number=float_text) -> str:
    """Space-separated numbers, as in ``xyz="0 0 0.1"``."""
    return " ".join(number(v) for v in values)


def start_tag(tag: str, /, **attributes: str) -> str:
    """``<tag a="v" ...>`` with the attributes in the given order, each value quoted (and escaped) as XML."""
    return f"<{tag}{_attributes(attributes)}>"


def element(tag: str, /, **attributes: str) -> str:
    """``<tag a="v" .../>``: an empty element, attributes as in `start_tag`."""
    return f"<{tag}{_attributes(attributes)}/>"


def origin(xyz, rpy=(0.0, 0.0, 0.0), number=float_text) -> str:
    """``<origin xyz=".." rpy=".."/>``."""
    return element("origin", xyz=vector_text(xyz, number), rpy=vector_text(rpy, number))


def inertial_lines(mass, com, rpy, inertia, number=float_text, indent: str = "    ") -> list[str]:
    """The lines of an ``<inertial>`` block: origin at the centre of mass `com` (3,) with axes `rpy` (3,), `mass`,
    and `inertia` = (ixx, ixy, ixz, iyy, iyz, izz); an entry given as text (e.g. "0") is written as it is."""
    values = {key: value if isinstance(value, str) else number(value) for key, value in zip(INERTIA_KEYS, inertia)}
    return [
        f"{indent}<inertial>",
        f"{indent}  {origin(com, rpy, number)}",
        f"{indent}  {element('mass', value=number(mass))}",
        f"{indent}  {element('inertia', **values)}",
        f"{indent}</inertial>",
    ]


def _attributes(attributes: dict) -> str:
    return "".join(f" {key}={quoteattr(str(value))}" for key, value in attributes.items())
