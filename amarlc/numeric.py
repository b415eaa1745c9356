"""Exact numbers: domain values are kept as fractions so generated models print them exactly."""

from __future__ import annotations

from fractions import Fraction


def parse_number(text: str) -> Fraction:
    """'0.1' -> 1/10, '5%' -> 1/20, '3' -> 3. Raises ValueError on anything else."""
    text = text.strip()
    if text.endswith("%"):
        return Fraction(text[:-1].strip()) / 100
    return Fraction(text)


def is_terminating(q: Fraction) -> bool:
    d = q.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    return d == 1


def decimal_text(q: Fraction) -> str:
    """Shortest exact decimal for a terminating fraction, else 'n/d'."""
    if q.denominator == 1:
        return str(q.numerator)
    if not is_terminating(q):
        return f"{q.numerator}/{q.denominator}"
    sign = "-" if q < 0 else ""
    q = abs(q)
    whole, rest = divmod(q.numerator, q.denominator)
    digits = []
    while rest:
        rest *= 10
        digit, rest = divmod(rest, q.denominator)
        digits.append(str(digit))
    return f"{sign}{whole}." + "".join(digits)


def as_float(q: Fraction | float | int) -> float:
    return float(q)
