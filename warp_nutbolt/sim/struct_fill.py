"""Fill a Warp struct of kernel constants from a parameters dataclass, every field accounted for.

A kernel's constants struct mirrors a config dataclass: most fields share a name with a
parameter, a few are derived (a unit change, an enum made an int). `fill_struct` copies the
same-named parameters, takes the derived ones from the caller, turns bools into the ints Warp
structs hold, and refuses a struct field that has neither source, or a derived value for a field
the struct does not have: adding a field to the struct without saying where it comes from fails
at the first env built, not silently as a zero in a kernel.
"""

from __future__ import annotations

import warp as wp


class StructSourceError(ValueError):
    """A struct field with no source, or a derived value for a field the struct lacks."""


def fill_struct(struct_type, params, **derived):
    """An instance of `struct_type` (a `wp.struct`): field f = derived[f] if given, else params.f."""
    fields = struct_type.vars
    extra = sorted(set(derived) - set(fields))
    if extra:
        raise StructSourceError(f"{struct_type.key} has no field(s) {', '.join(extra)}")
    missing = [name for name in fields if name not in derived and not hasattr(params, name)]
    if missing:
        raise StructSourceError(f"{struct_type.key}: no source for field(s) {', '.join(missing)}: add them to {type(params).__name__} or pass them derived")
    out = struct_type()
    for name, var in fields.items():
        value = derived[name] if name in derived else getattr(params, name)
        if var.type is wp.int32 and isinstance(value, bool):
            value = int(value)
        setattr(out, name, value)
    return out
