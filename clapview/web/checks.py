"""What `clapview web serve` checks of a request's body before anything is stored: exactly
the fields expected, each of its kind and range; a refusal carries its HTTP status."""

import asyncio
import hashlib
import json
import math

from clapview.experiment import sheet


class Refused(Exception):
    """A request refused: its HTTP status and the reason (logged, and sent back)."""

    def __init__(self, status, reason):
        super().__init__(reason)
        self.status, self.reason = status, reason


def token_hash(token):
    """A token as the database keeps it."""
    return hashlib.sha256(token.encode()).hexdigest()


def fields(body, required, optional=()):
    """`body` as a dict with exactly these fields (the optional ones may be absent)."""
    if not isinstance(body, dict):
        raise Refused(422, "the body must be a JSON object")
    missing = [name for name in required if name not in body]
    unknown = sorted(set(body) - set(required) - set(optional))
    if missing or unknown:
        raise Refused(422, f"missing fields {missing}" if missing else
                      f"unknown fields {unknown}")
    return body


def whole(value, low, high, what):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise Refused(422, f"{what} must be a whole number {low}..{high}, not {value!r}")
    return value


def number(value, low, high, what):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or not low <= value <= high:
        raise Refused(422, f"{what} must be a number {low:g}..{high:g}, not {value!r}")
    return float(value)


def participant(value):
    if not isinstance(value, str) or not value.strip() or len(value) > 200 or \
            any(ord(c) < 32 for c in value):
        raise Refused(422, "participant must be a printable id of 1-200 characters")
    return value


def answers(value):
    """A whole sheet: {"1": score, ..., "19": score}, every item once."""
    if not isinstance(value, dict) or set(value) != {str(i) for i in sheet.ITEM_NUMBERS}:
        raise Refused(422, "answers must give every item 1-19 once, keyed by its number")
    return {int(item): whole(score, -2, 2, f"item {item}'s score")
            for item, score in value.items()}


async def read_json(request, limit, timeout_s):
    """A request's body as JSON: application/json, within `limit` bytes (declared or
    counted), read whole within `timeout_s` seconds; NaN and infinities parsed (and then
    refused by the checks), never an error of their own."""
    if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
        raise Refused(415, "the body must be application/json")
    declared = request.headers.get("content-length")
    if declared is not None and (not declared.isdigit() or int(declared) > limit):
        raise Refused(413, f"the body is over the limit of {limit} bytes")
    chunks, size = [], 0

    async def read():
        nonlocal size
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise Refused(413, f"the body is over the limit of {limit} bytes")
            chunks.append(chunk)

    try:
        await asyncio.wait_for(read(), timeout_s)
    except asyncio.TimeoutError:
        raise Refused(408, f"the body did not arrive within {timeout_s:g} s") from None
    try:
        return json.loads(b"".join(chunks), parse_constant=lambda c: float("nan"))
    except (ValueError, UnicodeDecodeError):
        raise Refused(400, "the body is not valid JSON") from None
