"""ARCHITECTURE.md section 3: the layer rule, checked statically over ``src/risknav`` with ``ast``."""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import risknav

PACKAGE_DIR = Path(risknav.__file__).resolve().parent

# high to low; a layer imports only from layers below it (or from inside its own part)
LAYERS: dict[str, int] = {
    "types": 0,
    "geometry": 1,
    "config": 2,
    "sim": 3,
    "perception": 3,
    "risk": 3,
    "env": 4,
    "agents": 5,
    "evaluation": 6,
    "ros": 7,  # above evaluation: the bridge records episodes and writes the evaluate JSON
    "studies": 7,
    "cli": 8,
}
HEAVY = ("torch", "stable_baselines3")


@dataclass(frozen=True)
class Import:
    module: str  # absolute dotted name of what is imported
    lineno: int
    top_level: bool  # at module level (not inside a function body)


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[Import]:
    return _imports_from_source(
        path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py"
    )


def _imports_from_source(text: str, mod: str, is_package: bool) -> list[Import]:
    """Every import in ``text`` (module ``mod``), relative ones resolved, lazy ones marked."""
    tree = ast.parse(text)
    package = mod if is_package else mod.rpartition(".")[0]
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    found.append(Import(alias.name, child.lineno, not in_function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                found.append(Import(target, child.lineno, not in_function))
                # `from risknav import sim` imports a part too
                if target == "risknav":
                    for alias in child.names:
                        found.append(Import(f"risknav.{alias.name}", child.lineno, not in_function))
            visit(child, nested)

    visit(tree, False)
    return found


def _part(module: str) -> str | None:
    """The layer part of a ``risknav.*`` module (``sim``, ``env``, ``types`` ...), None for the root."""
    parts = module.split(".")
    if parts[0] != "risknav" or len(parts) < 2:
        return None
    return parts[1]


SOURCES = sorted(PACKAGE_DIR.rglob("*.py"))


def _edges() -> list[tuple[str, str, Import]]:
    """(importing part, imported part, import) for every risknav-internal import."""
    out = []
    for path in SOURCES:
        src = _part(_module_name(path))
        if src is None:
            continue  # the root __init__ registers the envs: it sits above everything
        for imp in _imports(path):
            dst = _part(imp.module)
            if dst is not None and dst != src:
                out.append((f"{_module_name(path)}", dst, imp))
    return out


def _violations(sources: set[str], forbidden: set[str]) -> list[str]:
    return [
        f"{mod}:{imp.lineno} imports {imp.module}"
        for mod, dst, imp in _edges()
        if _part(mod) in sources and dst in forbidden
    ]


def test_sources_found_and_parts_known() -> None:
    assert len(SOURCES) > 20
    for path in SOURCES:
        part = _part(_module_name(path))
        assert part is None or part in LAYERS, f"{path}: part '{part}' has no layer in ARCHITECTURE.md"


def test_perception_and_risk_never_import_sim_or_env() -> None:
    assert _violations({"perception", "risk"}, {"sim", "env"}) == []


def test_low_layers_never_import_high_layers() -> None:
    assert _violations({"sim", "perception", "risk"}, {"env", "agents", "evaluation", "cli", "ros"}) == []


def test_env_never_imports_agents_evaluation_cli() -> None:
    assert _violations({"env"}, {"agents", "evaluation", "cli", "ros"}) == []


def test_general_layer_rule() -> None:
    bad = []
    for mod, dst, imp in _edges():
        src = _part(mod)
        assert src is not None
        if dst not in LAYERS:
            bad.append(f"{mod}:{imp.lineno} imports unknown part {imp.module}")
        elif LAYERS[dst] >= LAYERS[src]:  # upwards, or a sibling on the same line
            bad.append(f"{mod}:{imp.lineno} imports {imp.module} (layer {LAYERS[dst]} >= {LAYERS[src]})")
    assert bad == []


def test_torch_and_sb3_only_under_agents() -> None:
    bad = []
    for path in SOURCES:
        mod = _module_name(path)
        part = _part(mod)
        if part == "agents":
            continue
        for imp in _imports(path):
            if imp.module.split(".")[0] not in HEAVY:
                continue
            if part == "cli" and not imp.top_level:
                continue  # the CLI may import them lazily, inside a function
            bad.append(
                f"{mod}:{imp.lineno} imports {imp.module}"
                + (" at module level" if imp.top_level else " (lazily, outside cli.py)")
            )
    assert bad == []


def test_resolver_sees_lazy_and_relative_imports() -> None:
    # the checker itself must catch what it is meant to catch
    src = (
        "import torch\n"
        "from . import sibling\n"
        "from .. import sim\n"
        "from risknav import agents\n"
        "def f():\n"
        "    import stable_baselines3.td3\n"
        "    from ..risk.cone import ttc_kernel\n"
        "class C:\n"
        "    def m(self):\n"
        "        from risknav.cli import main\n"
    )
    got = {(i.module, i.top_level) for i in _imports_from_source(src, "risknav.env.probe", False)}
    assert ("torch", True) in got
    assert ("risknav.env", True) in got
    assert ("risknav.sim", True) in got
    assert ("risknav.agents", True) in got
    assert ("stable_baselines3.td3", False) in got
    assert ("risknav.risk.cone", False) in got
    assert ("risknav.cli", False) in got
    pkg = {i.module for i in _imports_from_source("from . import x\nfrom .y import z\n", "risknav.sim", True)}
    assert pkg == {"risknav.sim", "risknav.sim.y"}
    assert _part("risknav.env.x") == "env" and _part("risknav") is None and _part("numpy") is None


def test_importing_env_does_not_import_torch() -> None:
    code = (
        "import sys\n"
        "import risknav.env\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules, 'via risknav.env'\n"
        "import risknav, risknav.sim.world, risknav.risk, risknav.perception, risknav.env.crowd_nav_env\n"
        "heavy = [m for m in ('torch', 'stable_baselines3') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
