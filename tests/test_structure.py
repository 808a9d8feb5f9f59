"""The package's import rules, read from the source with ``ast``.

1. No module outside ``vfexact/cli/`` imports ``vfexact.cli`` (the command line sits on top of
   the library; the library never reaches back into it).  ``vfexact/__main__.py`` is the
   command line's ``python -m vfexact`` entry point, not a library module.
2. No module uses another module's private (underscore) names, neither by ``from M import _x``
   nor as ``M._x`` on an imported module.  The one exception: modules of the same subpackage
   below ``vfexact`` (``vfexact.sets``, ``vfexact.arith``, ``vfexact.cli``, ``vfexact.gis``) share
   their internals, so ``vfexact.sets._vector`` may import ``vfexact.sets._core._Ctx``.  Modules
   directly in ``vfexact`` are not one subpackage in this sense: each is its own subsystem.
   ``vfexact._generated`` is generated code and not checked.  Private attributes of classes
   (``IA._make``) are outside this rule.
"""

from __future__ import annotations

import ast
from pathlib import Path

import vfexact

PACKAGE = Path(vfexact.__file__).resolve().parent

def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        if name == "vfexact._generated" or name.startswith("vfexact._generated."):
            continue
        out[name] = path
    return out


def resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module named by a ``from ... import`` in ``module``."""
    if not node.level:
        return node.module or ""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    base = package.split(".")
    base = base[: len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, path: Path):
    """``(imported module, name or None, line)`` for every import, and the local names bound to modules."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found, bound = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                found.append((a.name, None, node.lineno))
                if a.asname:
                    bound[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            target = resolve(module, path, node)
            for a in node.names:
                found.append((target, a.name, node.lineno))
                bound[a.asname or a.name] = f"{target}.{a.name}"
    return tree, found, bound


def subpackage(module: str) -> str | None:
    """``vfexact.sets`` for ``vfexact.sets`` and ``vfexact.sets._core``; None for modules directly in ``vfexact``."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) >= 2 and (PACKAGE / parts[1]).is_dir() else None


def is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_the_rules_see_every_module():
    mods = modules()
    assert {"vfexact.cli", "vfexact.cli.main", "vfexact.verify", "vfexact.sets._core"} <= set(mods)
    # the check finds a private import where there is one
    _, found, _ = imports("vfexact.sets._vector", mods["vfexact.sets._vector"])
    assert any(name == "_Ctx" for _, name, _ in found)


def test_no_library_module_imports_the_cli():
    bad = []
    for module, path in modules().items():
        if module in ("vfexact.cli", "vfexact.__main__") or module.startswith("vfexact.cli."):
            continue
        _, found, _ = imports(module, path)
        for target, name, line in found:
            full = target if name is None else f"{target}.{name}"
            if target == "vfexact.cli" or target.startswith("vfexact.cli.") or full == "vfexact.cli":
                bad.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {full}")
    assert not bad, "library modules must not import the command line:\n" + "\n".join(bad)


def test_no_module_uses_another_modules_private_names():
    mods = modules()
    bad = []
    for module, path in mods.items():
        tree, found, bound = imports(module, path)
        uses = []
        for target, name, line in found:
            if name is not None and is_private(name) and target.startswith("vfexact"):
                uses.append((f"{target}.{name}", target, line))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and is_private(node.attr):
                target = bound.get(node.value.id)
                if target in mods:  # an imported vfexact module, not a class
                    uses.append((f"{target}.{node.attr}", target, node.lineno))
        for full, target, line in uses:
            if target == module:
                continue
            if subpackage(module) is not None and subpackage(module) == subpackage(target):
                continue
            if target == "vfexact._generated" or target.startswith("vfexact._generated."):
                continue
            bad.append(f"{path.relative_to(PACKAGE.parent)}:{line} uses {full}")
    assert not bad, "private names of other modules:\n" + "\n".join(sorted(set(bad)))


def test_no_module_of_the_verifier_is_over_800_lines():
    """The verifier is a package of modules with one job each (docs/verifier.md, "The code")."""
    long = {p.name: n for p in sorted((PACKAGE / "verify").glob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 800}
    assert not long, f"modules of vfexact/verify over 800 lines: {long}"
