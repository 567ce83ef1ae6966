"""Debug mode: check after each step that every stored value fits the word its name declares
(``_q15``, ``_q31``, ``_q4_11``, ``_s16``, ``_u8``, ...), like a debug build's store asserts.

Suffix rules: ``_q7`` / ``_q15`` / ``_q31`` / ``_q63`` are the CMSIS words (int8 .. int64);
any other ``_qN`` is N fraction bits in the native int32 word (int64 when N >= 32);
``_uqN`` is unsigned with one integer bit (``_uq15`` = u16 holding 0 .. 2 - 2**-15, like a
health; ``_uq31`` = u32), any other N the native u32 (u64 when N >= 32);
``_qM_N`` is signed of 1+M+N bits (TI notation, as ``body_q4_11`` = int16); ``_sN`` signed
N bits, ``_uN`` unsigned N bits. Ints, lists / tuples of ints, and nested ``ecu.core``
objects (also inside tuples) are walked; frozen dataclasses (parameters and calibration,
validated when built, never stored to) are skipped.
"""

from __future__ import annotations

from typing import Any

from ecu.core.fixmath import check_width

_MAX_DEPTH = 8


def width_of(name: str) -> tuple[int, bool] | None:
    """(bits, signed) declared by a name's suffix, or None when it declares none."""
    parts = name.split("_")
    if len(parts) < 2:
        return None
    last = parts[-1]
    if len(parts) >= 3 and _is_digits(last) and _is_q(parts[-2]):
        return 1 + int(parts[-2][1:]) + int(last), True  # _qM_N
    if len(last) >= 3 and last[:2] == "uq" and _is_digits(last[2:]):
        n = int(last[2:])
        if n < 1 or n > 63:
            return None
        if n in (7, 15, 31, 63):
            return n + 1, False
        return (32 if n < 32 else 64), False
    if len(last) >= 2 and _is_digits(last[1:]):
        n = int(last[1:])
        if n < 1 or n > 64:
            return None
        if last[0] == "q":
            if n in (7, 15, 31, 63):
                return n + 1, True
            return (32 if n < 32 else 64), True
        if last[0] == "s":
            return n, True
        if last[0] == "u":
            return n, False
    return None


def _is_digits(s: str) -> bool:
    return len(s) > 0 and all("0" <= ch <= "9" for ch in s)


def _is_q(s: str) -> bool:
    return len(s) >= 2 and s[0] == "q" and _is_digits(s[1:])


def _attributes(obj: Any) -> list[tuple[str, Any]]:
    names: list[str] = []
    for klass in type(obj).__mro__:
        for slot in getattr(klass, "__slots__", ()):
            if slot not in names:
                names.append(slot)
    d = getattr(obj, "__dict__", None)
    if d is not None:
        for key in d:
            if key not in names:
                names.append(key)
    out = []
    for n in names:
        if hasattr(obj, n):
            out.append((n, getattr(obj, n)))
    return out


def _is_core_object(v: Any) -> bool:
    mod = type(v).__module__
    if not (mod == "ecu.core" or mod.startswith("ecu.core.")):
        return False
    params = getattr(type(v), "__dataclass_params__", None)
    return not (params is not None and params.frozen)


def check_instance(obj: Any, path: str = "core") -> int:
    """Walk ``obj``; raise ``OverflowError`` naming the first value that does not fit its
    declared word. Returns the number of values checked."""
    return _walk(obj, path, set(), 0)


def _walk(obj: Any, path: str, seen: set[int], depth: int) -> int:
    if id(obj) in seen or depth > _MAX_DEPTH:
        return 0
    seen.add(id(obj))
    checked = 0
    for name, value in _attributes(obj):
        where = path + "." + name
        width = width_of(name.lstrip("_"))
        if width is not None:
            checked += _check_value(value, width, where)
        elif _is_core_object(value):
            checked += _walk(value, where, seen, depth + 1)
        elif isinstance(value, (tuple, list)):
            for k, item in enumerate(value):
                if _is_core_object(item):
                    checked += _walk(item, where + "[" + str(k) + "]", seen, depth + 1)
    return checked


def _check_value(value: Any, width: tuple[int, bool], where: str) -> int:
    bits, signed = width
    if isinstance(value, bool):
        return 0
    if isinstance(value, int):
        check_width(value, bits, signed, where)
        return 1
    if isinstance(value, (tuple, list)):
        n = 0
        for k, item in enumerate(value):
            n += _check_value(item, width, where + "[" + str(k) + "]")
        return n
    return 0


class DebugCore:
    """Wrap a core object: after every method call (``step``, ``process_q31``, ...), walk it
    and check its widths. ``checked`` is the number of values the last walk checked.

    Other attributes pass through, so ``DebugCore(EcuCore(cal)).dtc_snapshot()`` works.
    """

    __slots__ = ("_inner", "checked")

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.checked = check_instance(inner, type(inner).__name__)

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        if not callable(attr):
            return attr

        def checked_call(*args: Any, **kwargs: Any) -> Any:
            out = attr(*args, **kwargs)
            self.checked = check_instance(self._inner, type(self._inner).__name__)
            return out

        return checked_call
