"""Exact numbers: domain values are kept as fractions so generated models print them exactly; and the limits on
the numbers amarlc reads (docs/missions.md, "Limits").

Storm reads the integers of a model or property as 64-bit integers and computes bounded properties step by
step, so every number a user writes is checked against what the model and Storm can hold, where it is read.
"""

from __future__ import annotations

from fractions import Fraction

# A number written in a domain, map, matrix or mission, and every value amarlc derives from one (a cost times
# a multiplier, a cost per step times the steps of a crossing): at most 10^15 in magnitude, so that the sums
# a generated model makes stay far below Storm's 64-bit integers (2^63 - 1, about 9.2 * 10^18).
MAX_VALUE = 10**15
# digits in one number as written (before the magnitude is checked: reading a longer one is itself slow)
MAX_DIGITS = 40
# a step bound (within, after, between, at step, in less than): Storm iterates once per step
MAX_STEPS = 1_000_000
# a lower step bound (after k steps, between k and l steps) is written for Storm as k nested next-steps (Storm's
# parser overflows its stack at about 1,000 of them)
MAX_UNROLLED_STEPS = 100
# a count: visits ('at least n times', caps), agents and flags in a noun phrase
MAX_COUNT = 1_000_000
# 'P shall hold at most k times' is a chain of 2k + 1 nested until-operators for Storm's LTL engine, whose work
# grows faster than k (k = 100 takes 40 s on a four-location domain)
MAX_OCCURRENCES = 20


def too_many_digits(text: str) -> bool:
    return len(text) > MAX_DIGITS and sum(ch.isdigit() for ch in text) > MAX_DIGITS


def parse_number(text: str) -> Fraction:
    """'0.1' -> 1/10, '5%' -> 1/20, '3' -> 3. Raises ValueError on anything else (and on more than MAX_DIGITS
    digits: `read_value` says why)."""
    text = text.strip()
    if not text.isascii() or too_many_digits(text):
        raise ValueError(f"not a number amarlc reads: {shown(text)}")
    if text.endswith("%"):
        return Fraction(text[:-1].strip()) / 100
    return Fraction(text)


def read_value(text: str, limit: int = MAX_VALUE) -> Fraction | str:
    """The value of a number as written, or why it is none amarlc takes: not a number, too many digits, or
    larger than `limit` in magnitude."""
    if too_many_digits(text):
        return f"{shown(text)} has more than {MAX_DIGITS} digits"
    try:
        value = parse_number(text)
    except (ValueError, ZeroDivisionError):
        return f"'{shown(text)}' is not a number"
    if too_large(value, limit):
        return f"{shown(text)} is too large: {limit_words(limit)}"
    return value


def too_large(value: Fraction | int, limit: int = MAX_VALUE) -> bool:
    return abs(value) > limit


def limit_words(limit: int = MAX_VALUE) -> str:
    """The limit a number broke, as the messages say it."""
    return "numbers are at most 10^15 in magnitude" if limit == MAX_VALUE else f"the most is {limit:,}"


def shown(text: str, width: int = 24) -> str:
    """A number as written, cut for a message."""
    text = text.strip()
    return text if len(text) <= width else f"{text[:width - 8]}...{text[-5:]} ({len(text)} characters)"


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
