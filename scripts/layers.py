"""The layers of sb3_mets and what each may import, checked from the source (docs/architecture.md).

    python scripts/layers.py

prints each module's layer, the imports that break the rules (every import counts, those inside functions
too), the import cycles between files, the standard-library imports inside functions (they belong at the top),
and the size of the CLI layer (the entry modules, their shared helpers
and every module that imports rl_zoo3) and of its rl_zoo3-facing part. Exit status 1 when a rule is broken.
"""

from __future__ import annotations

import ast
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent / "sb3_mets"

#: the layers, lowest first: a module imports only modules of its own layer or a lower one
LAYERS = (
    ("env", "the simulation, its PettingZoo and SB3 vector envs; imports nothing else of sb3_mets"),
    ("building blocks", "networks, buffers, learner bases, a model's provenance, atomic file writes"),
    ("learners", "the algorithms (mappo, qmix, iql, maddpg, ippo), the planners, the deployed ONNX actor"),
    ("registry", "the algorithms by name and the env values each reads"),
    ("runs library", "run folders and files, evaluation, training's checks and callbacks, export"),
    ("CLIs", "the entry modules, their shared helpers, rl_zoo3's experiment manager, the search spaces, experiments"),
)

_LEARNERS = ("mappo", "qmix", "iql", "maddpg", "ippo", "heuristics")
#: the entry modules (``python -m sb3_mets.<tool>``) and their shared helpers
ENTRY_MODULES = ("train", "enjoy", "evaluate", "export", "demo", "benchmark", "plots", "experiments.__main__")
CLI_HELPERS = ("cli",)


def layer_of(module: str) -> int:
    """The layer (an index of :data:`LAYERS`) of an sb3_mets module, by its dotted name."""
    parts = module.split(".")[1:]
    head = parts[0] if parts else ""
    if head in ("envs", "version"):
        return 0
    if head == "common":
        return 1
    if head in _LEARNERS or head == "deploy":
        return 2
    if head == "algos":
        return 3
    if head == "runs":
        return 4
    return 5  # the package root (names resolved on first use), the CLIs, hpo, exp_manager, experiments


def modules() -> dict[str, pathlib.Path]:
    found = {}
    for path in sorted(ROOT.rglob("*.py")):
        name = ".".join(path.relative_to(ROOT.parent).with_suffix("").parts)
        found[name.removesuffix(".__init__")] = path
    return found


def imports(mods: dict[str, pathlib.Path]) -> dict[str, set[str]]:
    """module -> the sb3_mets modules it imports anywhere in its source (module level or inside functions)."""
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
                    package = package[: len(package) - node.level + 1]
                    base = ".".join([*package, base] if base else package)
                names = [base, *(f"{base}.{a.name}" for a in node.names)]
            for name in names:
                while name and name not in mods:
                    name = name.rpartition(".")[0]
                if name.startswith("sb3_mets") and name != mod:
                    targets.add(name)
        graph[mod] = targets
    return graph


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Each import of a higher layer, and each import from the env layer of anything outside it."""
    out = []
    for mod, targets in sorted(graph.items()):
        for target in sorted(targets):
            if layer_of(target) > layer_of(mod) or (layer_of(mod) == 0 and layer_of(target) != 0):
                out.append(f"{mod} ({LAYERS[layer_of(mod)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def standard_library_in_functions(mods: dict[str, pathlib.Path]) -> list[str]:
    """Each import of the standard library inside a function: it costs nothing at import time, so it belongs at
    the module's top (docs/architecture.md: a function-level import loads something heavy on first use)."""
    found = []
    for mod, path in sorted(mods.items()):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import):
                    names = [a.name for a in sub.names]
                elif isinstance(sub, ast.ImportFrom) and not sub.level and sub.module:
                    names = [sub.module]
                else:
                    continue
                found += [f"{mod}:{sub.lineno} imports {n}" for n in names if n.split(".")[0] in sys.stdlib_module_names]
    return sorted(set(found))


def cli_layer(mods: dict[str, pathlib.Path]) -> tuple[dict[str, int], dict[str, int]]:
    """(lines of the CLI layer's modules, lines of those that import rl_zoo3), by module."""

    def lines(mod: str) -> int:
        return len(mods[mod].read_text().splitlines())

    def imports_zoo(path: pathlib.Path) -> bool:
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            names += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n == "rl_zoo3" or n.startswith("rl_zoo3.") for n in names):
                return True
        return False

    zoo = {mod: lines(mod) for mod, path in mods.items() if imports_zoo(path)}
    cli = {f"sb3_mets.{m}": lines(f"sb3_mets.{m}") for m in (*ENTRY_MODULES, *CLI_HELPERS)}
    return {**cli, **zoo}, zoo


def main() -> int:
    mods = modules()
    graph = imports(mods)
    for i, (name, what) in enumerate(LAYERS):
        members = [m for m in mods if layer_of(m) == i]
        print(f"{i} {name}: {what}\n    {', '.join(m.removeprefix('sb3_mets.') or 'sb3_mets' for m in members)}")
    bad, loops = violations(graph), cycles(graph)
    cli, zoo = cli_layer(mods)
    env_up = sorted({line.split(" ")[0] for line in bad if line.split(" ")[1] == "(env)"})
    library_cli = sorted({m for m, t in graph.items() if layer_of(m) < 5 and any(layer_of(x) == 5 for x in t)})
    print(f"\nimport cycles between files: {len(loops)}" + "".join(f"\n    {' <-> '.join(c)}" for c in loops))
    print(f"env modules that import anything above the env: {len(env_up)}")
    print(f"library modules that import the CLI layer: {len(library_cli)}")
    print("layer rules broken: " + str(len(bad)) + "".join(f"\n    {line}" for line in bad))
    late = standard_library_in_functions(mods)
    print("standard-library imports inside functions: " + str(len(late)) + "".join(f"\n    {line}" for line in late))
    for what, table in (("CLI layer", cli), ("its rl_zoo3-facing part", zoo)):
        listed = ", ".join(f"{m.removeprefix('sb3_mets.')} {n}" for m, n in table.items())
        print(f"{what}: {sum(table.values())} lines ({listed})")
    return 1 if bad or loops or late else 0


if __name__ == "__main__":
    sys.exit(main())
