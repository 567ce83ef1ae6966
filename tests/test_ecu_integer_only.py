"""Firmware rules for every module under ecu/core/, checked on the AST: no float literals,
no true division, no floor division unless both operands are proven non-negative
compile-time constants (else shifts with a defined rounding), no float(), round(), pow() or
divmod(), no ** with a non-literal or negative exponent, only
typing / __future__ / dataclasses / enum / collections.abc / ecu.core imports."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE_DIR = Path(__file__).resolve().parents[1] / "ecu" / "core"
ALLOWED_IMPORTS = {"__future__", "typing", "dataclasses", "enum", "collections.abc"}
FORBIDDEN_CALLS = {"float", "round", "pow", "divmod", "complex", "eval", "exec", "__import__"}


def violations(source: str, filename: str = "<string>") -> list[str]:
    """Every rule break in ``source``, as "file:line: reason" strings."""
    tree = ast.parse(source, filename=filename)
    out: list[str] = []
    consts = _nonneg_constants(tree)

    def bad(node: ast.AST, why: str) -> None:
        out.append(f"{filename}:{getattr(node, 'lineno', 0)}: {why}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, (float, complex)):
            bad(node, f"float literal {node.value!r}")
        elif isinstance(node, (ast.BinOp, ast.AugAssign)):
            op = node.op
            if isinstance(op, ast.Div):
                bad(node, "true division '/'")
            elif isinstance(op, ast.FloorDiv):
                left = node.left if isinstance(node, ast.BinOp) else node.target
                right = node.right if isinstance(node, ast.BinOp) else node.value
                if not (_is_nonneg_const(left, consts) and _is_nonneg_const(right, consts)):
                    bad(node, "floor division '//' (use a shift with rounding)")
            elif isinstance(op, ast.Pow):
                exp = node.right if isinstance(node, ast.BinOp) else node.value
                if not (isinstance(exp, ast.Constant) and isinstance(exp.value, int)
                        and not isinstance(exp.value, bool) and exp.value >= 0):
                    bad(node, "'**' needs a non-negative integer literal exponent")
            elif isinstance(op, ast.MatMult):
                bad(node, "'@' operator")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if not _import_ok(alias.name):
                    bad(node, f"import {alias.name}")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                bad(node, "relative import (use ecu.core.*)")
            elif not _import_ok(node.module or ""):
                bad(node, f"from {node.module} import")
        elif isinstance(node, ast.Call):
            f = node.func
            name = ""
            if isinstance(f, ast.Name):
                name = f.id
            elif isinstance(f, ast.Attribute):
                name = f.attr
            if name in FORBIDDEN_CALLS:
                bad(node, f"call to {name}()")
    return out


_NONNEG_OPS = (ast.Add, ast.Mult, ast.LShift, ast.RShift, ast.FloorDiv)


def _is_nonneg_const(node: ast.AST, consts: set[str]) -> bool:
    """A compile-time expression that cannot be negative: non-negative int literals, names of
    module-level constants built the same way, combined with + * << >> // only."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, int) and not isinstance(node.value, bool) and node.value >= 0
    if isinstance(node, ast.Name):
        return node.id in consts
    if isinstance(node, ast.BinOp) and isinstance(node.op, _NONNEG_OPS):
        return _is_nonneg_const(node.left, consts) and _is_nonneg_const(node.right, consts)
    return False


def _nonneg_constants(tree: ast.Module, _depth: int = 0) -> set[str]:
    """UPPER_CASE names assigned exactly once at module level to a non-negative constant
    expression, plus such names imported from other ecu.core modules (resolved there)."""
    consts: set[str] = set()
    counts: dict[str, int] = {}
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name):
                    counts[t.id] = counts.get(t.id, 0) + 1
    for node in tree.body:
        mod = (node.module or "") if isinstance(node, ast.ImportFrom) else ""
        if mod.startswith("ecu.core.") and _depth < 4:
            src = CORE_DIR.joinpath(*mod.split(".")[2:]).with_suffix(".py")
            if src.is_file():
                theirs = _nonneg_constants(ast.parse(src.read_text(encoding="utf-8")), _depth + 1)
                for alias in node.names:  # type: ignore[union-attr]
                    if alias.name in theirs and counts.get(alias.asname or alias.name, 0) == 0:
                        consts.add(alias.asname or alias.name)
    for node in tree.body:
        value = None
        name = None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
            if isinstance(target, ast.Name):
                name, value = target.id, node.value
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            name, value = node.target.id, node.value
        if (name and value is not None and name.isupper() and counts.get(name) == 1
                and _is_nonneg_const(value, consts)):
            consts.add(name)
    return consts


def _import_ok(module: str) -> bool:
    return module in ALLOWED_IMPORTS or module == "ecu.core" or module.startswith("ecu.core.")


def _core_files() -> list[Path]:
    return sorted(CORE_DIR.rglob("*.py"))


def test_core_has_modules() -> None:
    names = {p.name for p in _core_files()}
    assert {"fixmath.py", "biquad.py", "dtc.py", "plausibility.py"} <= names


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: p.name)
def test_core_module_is_integer_only(path: Path) -> None:
    problems = violations(path.read_text(encoding="utf-8"), path.name)
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(
    "snippet, reason",
    [
        ("x = 0.5\n", "float literal"),
        ("x = 1e3\n", "float literal"),
        ("y = a / b\n", "true division"),
        ("y = a // 2\n", "floor division"),
        ("N = 10\ny = (N - 11) // 2\n", "floor division"),  # subtraction may go negative
        ("N = 10\nN = -3\nY = N * 3 // 2\n", "floor division"),  # reassigned: not proven
        ("def f(n):\n    N = n\n    return N // 2\n", "floor division"),  # not module level
        ("from ecu.core.fixmath import Q15_MIN\ny = Q15_MIN // 2\n", "floor division"),
        ("y = 5\ny /= 2\n", "true division"),
        ("y = 5\ny //= 2\n", "floor division"),
        ("import math\n", "import math"),
        ("import numpy as np\n", "import numpy"),
        ("from time import monotonic\n", "from time import"),
        ("import random\n", "import random"),
        ("import struct\n", "import struct"),
        ("from . import fixmath\n", "relative import"),
        ("y = float(3)\n", "float()"),
        ("y = round(x)\n", "round()"),
        ("y = pow(2, -1)\n", "pow()"),
        ("y = 2 ** -1\n", "'**'"),
        ("y = 2 ** n\n", "'**'"),
        ("y = 2 ** 0.5\n", "'**'"),
        ("y = 1j\n", "float literal"),
    ],
)
def test_scanner_catches_bad_snippet(snippet: str, reason: str) -> None:
    problems = violations(snippet)
    assert problems and any(reason in p for p in problems), problems


def test_scanner_accepts_firmware_style() -> None:
    good = (
        "from __future__ import annotations\n"
        "from dataclasses import dataclass\n"
        "from ecu.core.fixmath import rshift_round, sat_q15\n"
        "def f(x_q31: int) -> int:\n"
        "    y = rshift_round(x_q31 * 3, 16) + (1 << 4) + 2 ** 15\n"
        "    return sat_q15(y >> 1)\n"
        "N_REG = 10\n"
        "N_TRI = N_REG * (N_REG + 1) // 2\n"  # proven non-negative constant: allowed
        "from ecu.core.fixmath import Q15_MAX\n"
        "HALF = Q15_MAX // 2\n"  # resolved in fixmath: 0x7FFF
    )
    assert violations(good) == []
