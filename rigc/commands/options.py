"""Options several command groups share, parsed once here (below rigc.cli and every group
in rigc/commands, so both import it)."""

from __future__ import annotations

from rigc.errors import Mark, SpecError


def parse_sets(values: tuple[str, ...]) -> dict[str, float]:
    """--set values: numbers within the spec's own limit on numbers (the attribute's min/max
    are the program's to check: Program.resolve_overrides)."""
    from rigc.bounds import MAX_NUMBER

    out = {}
    for item in values:
        address, sep, value = item.partition("=")
        if not sep:
            raise SpecError(f"--set expects node.attribute=value, got '{item}'", Mark("--set"))
        try:
            number = float(value)
        except ValueError:
            raise SpecError(f"--set {address}: '{value}' is not a number", Mark("--set")) from None
        if number != number or number in (float("inf"), float("-inf")):
            raise SpecError(f"--set {address}: value must be finite", Mark("--set"))
        if abs(number) > MAX_NUMBER:
            raise SpecError(f"--set {address}={value}: numbers are limited to {MAX_NUMBER:g} in "
                            "magnitude (as in specs)", Mark("--set"))
        out[address.strip()] = number
    return out
