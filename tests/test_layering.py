"""The house's layering, read from the source tree's own imports (AST only: no module is imported).

- the env package (``env_plugin/``) imports nothing from ``lerobot_telecatch``, by import statement or by a
  module-path string (``importlib.import_module``, ``find_spec``, entry-point strings);
- a stage of ``lerobot_telecatch`` imports no higher one (statements and module-path strings): core (the
  shared floor) < expert < policies < daim < pipeline / commands (the env, stage 1, is below them all);
- no import cycle among the modules of the two packages (import statements, relative ones resolved; imports
  inside functions count, imports under ``if TYPE_CHECKING:`` do not);
- no .py file of the package, the env or the tests is over ``MAX_LINES`` lines.

Each failure names the file, the line and the rule.
"""
from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_ROOTS = {"lerobot_telecatch": REPO / "lerobot_telecatch",
                 "lerobot_env_telecatch": REPO / "env_plugin" / "lerobot_env_telecatch"}
TESTS = REPO / "tests"
MAX_LINES = 400
# stage folders of lerobot_telecatch, lowest first; a module may import its own rank or lower
STAGE_RANK = {"core": 0, "expert": 2, "policies": 3, "daim": 4, "pipeline": 5, "commands": 5}
# a string that is a module path of one of the two packages ("pkg.mod" or "pkg.mod:obj"): what
# importlib.import_module / find_spec / an entry point would import
MODULE_STRING = re.compile(r"(?P<module>[A-Za-z_]\w*(\.[A-Za-z_]\w*)*)(:[\w.]+)?")


@dataclass(frozen=True)
class Import:
    path: Path     # the importing file
    line: int
    source: str    # the importing module, e.g. lerobot_telecatch.policies.fast_unet
    target: str    # the imported module (or the module a name was imported from)
    how: str       # "import" or "string"


def _module_name(path: Path) -> str:
    for package, root in PACKAGE_ROOTS.items():
        if path.is_relative_to(root):
            parts = [package, *path.relative_to(root).with_suffix("").parts]
            return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
    raise ValueError(f"{path} is outside the packages")


def _source_files() -> list[Path]:
    return sorted(p for root in PACKAGE_ROOTS.values() for p in root.rglob("*.py"))


MODULES = {_module_name(p): p for p in _source_files()}


def _rel(path: Path) -> str:
    return str(path.relative_to(REPO))


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (never run)."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                skipped.update(id(n) for n in ast.walk(child))
    return skipped


def _resolve_from(source: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module of ``from <node.module> import ...`` written in module ``source``."""
    if node.level == 0:
        return node.module or ""
    base = source.split(".") if is_package else source.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(path: Path) -> list[Import]:
    """Every module ``path`` imports, with its line: import statements anywhere in the file (names
    imported from a package resolve to its submodule when one has that name) and strings that are module
    paths of the two packages."""
    source = _module_name(path)
    tree = ast.parse(path.read_text(), filename=str(path))
    skipped = _type_checking_nodes(tree)
    found = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found += [Import(path, node.lineno, source, alias.name, "import") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _resolve_from(source, path.name == "__init__.py", node)
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.append(Import(path, node.lineno, source, sub if sub in MODULES else module, "import"))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = MODULE_STRING.fullmatch(node.value)
            if match and match["module"].split(".")[0] in PACKAGE_ROOTS:
                found.append(Import(path, node.lineno, source, match["module"], "string"))
    return list(dict.fromkeys(found))  # one entry per (line, target): "mod" and "mod:main" on one line


ALL_IMPORTS = [imp for path in MODULES.values() for imp in imports_of(path)]


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "lerobot_telecatch" and parts[1] in STAGE_RANK else None


def _describe(imp: Import, rule: str) -> str:
    kind = "imports" if imp.how == "import" else "names the module"
    return f"{_rel(imp.path)}:{imp.line}: {kind} {imp.target} ({rule})"


# ---------------------------------------------------------------------------------------------------
# The rules
# ---------------------------------------------------------------------------------------------------
def env_violations(imports: list[Import]) -> list[str]:
    return [_describe(imp, "the env package imports nothing from lerobot_telecatch") for imp in imports
            if _in(imp.source, "lerobot_env_telecatch") and _in(imp.target, "lerobot_telecatch")]


def stage_violations(imports: list[Import]) -> list[str]:
    out = []
    for imp in imports:
        own, other = _stage(imp.source), _stage(imp.target)
        if own is not None and other is not None and STAGE_RANK[other] > STAGE_RANK[own]:
            out.append(_describe(imp, f"a lower stage never imports a higher one: {own} "
                                      f"(rank {STAGE_RANK[own]}) imports {other} (rank {STAGE_RANK[other]})"))
    return out


def import_graph(imports: list[Import]) -> dict[str, dict[str, Import]]:
    """module -> {imported module of the two packages: the first import of it}."""
    graph: dict[str, dict[str, Import]] = {m: {} for m in MODULES}
    for imp in imports:
        if imp.how == "import" and imp.target in MODULES and imp.target != imp.source:
            graph[imp.source].setdefault(imp.target, imp)
    return graph


def cycles(graph: dict[str, dict[str, Import]]) -> list[tuple[set[str], list[Import]]]:
    """(modules, one cycle through them as its imports in order) per strongly connected component of
    more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def connect(v: str) -> None:  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return [(component, _cycle_in(graph, component)) for component in components]


def _cycle_in(graph: dict[str, dict[str, Import]], component: set[str]) -> list[Import]:
    """The shortest cycle through the component's first module (breadth-first inside the component)."""
    start = min(component)
    came_from: dict[str, Import] = {}
    frontier = [start]
    while frontier:
        following = []
        for v in frontier:
            for w, imp in sorted(graph[v].items()):
                if w == start:
                    path = [imp]
                    while path[0].source != start:
                        path.insert(0, came_from[path[0].source])
                    return path
                if w in component and w not in came_from:
                    came_from[w] = imp
                    following.append(w)
        frontier = following
    raise AssertionError(f"no cycle through {start}")  # a strongly connected component always has one


def cycle_violations(imports: list[Import]) -> list[str]:
    out = []
    for component, cycle in cycles(import_graph(imports)):
        chain = " -> ".join([imp.source for imp in cycle] + [cycle[0].source])
        steps = "; ".join(f"{_rel(imp.path)}:{imp.line} imports {imp.target}" for imp in cycle)
        others = sorted(component - {imp.source for imp in cycle})
        more = f"; the circle also takes in {', '.join(others)}" if others else ""
        out.append(f"import cycle {chain}: {steps}{more} (no import circle)")
    return out


def long_files(paths: list[Path], limit: int = MAX_LINES) -> list[str]:
    out = []
    for path in paths:
        n = len(path.read_text().splitlines())
        if n > limit:
            out.append(f"{_rel(path)}:{limit + 1}: {n} lines (files under {limit} lines)")
    return out


def _fail_on(problems: list[str]) -> None:
    if problems:
        pytest.fail(f"{len(problems)} violation(s):\n" + "\n".join(problems), pytrace=False)


# ---------------------------------------------------------------------------------------------------
# The tree
# ---------------------------------------------------------------------------------------------------
def test_the_env_imports_nothing_from_the_main_package():
    _fail_on(env_violations(ALL_IMPORTS))


def test_no_stage_imports_a_higher_stage():
    _fail_on(stage_violations(ALL_IMPORTS))


def test_no_import_cycle():
    _fail_on(cycle_violations(ALL_IMPORTS))


def test_package_and_env_files_are_under_the_line_limit():
    _fail_on(long_files(list(MODULES.values())))


def test_test_files_are_under_the_line_limit():
    _fail_on(long_files(sorted(TESTS.glob("*.py"))))


# ---------------------------------------------------------------------------------------------------
# The checker itself, on small trees written here
# ---------------------------------------------------------------------------------------------------
def _fake(tmp_path: Path, monkeypatch, files: dict[str, str]) -> list[Import]:
    """Files under a fake repository laid out like this one (keys relative to it); their imports."""
    roots = {"lerobot_telecatch": tmp_path / "lerobot_telecatch",
             "lerobot_env_telecatch": tmp_path / "env_plugin" / "lerobot_env_telecatch"}
    for rel, text in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    monkeypatch.setitem(globals(), "REPO", tmp_path)
    monkeypatch.setitem(globals(), "PACKAGE_ROOTS", roots)
    monkeypatch.setitem(globals(), "MODULES", {_module_name(p): p for p in _source_files()})
    return [imp for path in MODULES.values() for imp in imports_of(path)]


def test_checker_finds_env_imports_of_every_kind(tmp_path, monkeypatch):
    imports = _fake(tmp_path, monkeypatch, {
        "env_plugin/lerobot_env_telecatch/__init__.py": "import importlib\n",
        "env_plugin/lerobot_env_telecatch/a.py": "from lerobot_telecatch.daim import teleoperators\n",
        "env_plugin/lerobot_env_telecatch/b.py": "def f():\n    import lerobot_telecatch.plugins\n",
        "env_plugin/lerobot_env_telecatch/c.py": "import importlib\nimportlib.import_module('lerobot_telecatch.x')\n",
        "env_plugin/lerobot_env_telecatch/d.py": "ENTRY = 'lerobot_telecatch.daim.op:Wrapper'\n",
        "env_plugin/lerobot_env_telecatch/ok.py": '"""lerobot_telecatch: prose is fine."""\nfrom . import a\n',
        "lerobot_telecatch/__init__.py": "",
    })
    found = env_violations(imports)
    assert [line.split(":")[0] for line in found] == [
        f"env_plugin/lerobot_env_telecatch/{n}.py" for n in "abcd"]
    assert found[1].startswith("env_plugin/lerobot_env_telecatch/b.py:2: imports lerobot_telecatch.plugins")


def test_checker_resolves_relative_imports_and_ranks_stages(tmp_path, monkeypatch):
    imports = _fake(tmp_path, monkeypatch, {
        "lerobot_telecatch/__init__.py": "",
        "lerobot_telecatch/core/__init__.py": "",
        "lerobot_telecatch/core/keys.py": "from ..expert import collect\n",           # core -> expert
        "lerobot_telecatch/expert/__init__.py": "",
        "lerobot_telecatch/expert/collect.py": "from ..core.keys import ACTION\n",     # fine
        "lerobot_telecatch/policies/__init__.py": "from . import model\n",
        "lerobot_telecatch/policies/model.py": "from lerobot_telecatch.daim.mix import x\n",  # policies -> daim
        "lerobot_telecatch/daim/__init__.py": "",
        "lerobot_telecatch/daim/mix.py": "from ..policies.model import y\nfrom ..pipeline import run\n",
        "lerobot_telecatch/pipeline/__init__.py": "",
        "lerobot_telecatch/pipeline/run.py": "from ..daim import mix\n",              # fine
    })
    by_source = {(imp.source, imp.target) for imp in imports}
    assert ("lerobot_telecatch.policies", "lerobot_telecatch.policies.model") in by_source
    assert ("lerobot_telecatch.core.keys", "lerobot_telecatch.expert.collect") in by_source
    found = stage_violations(imports)
    assert [(line.split(":")[0], line.split(" imports ")[1].split(" ")[0]) for line in found] == [
        ("lerobot_telecatch/core/keys.py", "lerobot_telecatch.expert.collect"),
        ("lerobot_telecatch/daim/mix.py", "lerobot_telecatch.pipeline.run"),
        ("lerobot_telecatch/policies/model.py", "lerobot_telecatch.daim.mix"),
    ]
    # core.keys <-> expert.collect; daim.mix <-> pipeline.run and daim.mix <-> policies.model: one circle
    # of three modules
    assert cycle_violations(imports) == [
        "import cycle lerobot_telecatch.core.keys -> lerobot_telecatch.expert.collect -> lerobot_telecatch.core.keys: "
        "lerobot_telecatch/core/keys.py:1 imports lerobot_telecatch.expert.collect; lerobot_telecatch/expert/collect.py:1 "
        "imports lerobot_telecatch.core.keys (no import circle)",
        "import cycle lerobot_telecatch.daim.mix -> lerobot_telecatch.pipeline.run -> lerobot_telecatch.daim.mix: "
        "lerobot_telecatch/daim/mix.py:2 imports lerobot_telecatch.pipeline.run; lerobot_telecatch/pipeline/run.py:1 "
        "imports lerobot_telecatch.daim.mix; the circle also takes in lerobot_telecatch.policies.model "
        "(no import circle)"]


def test_checker_cycles_include_function_level_imports_not_type_checking(tmp_path, monkeypatch):
    imports = _fake(tmp_path, monkeypatch, {
        "lerobot_telecatch/__init__.py": "",
        "lerobot_telecatch/a.py": "from . import b\n",
        "lerobot_telecatch/b.py": "def f():\n    from .c import g\n",
        "lerobot_telecatch/c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import b\n"
                                  "def g():\n    from lerobot_telecatch import a\n",
        "lerobot_telecatch/d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import e\n",
        "lerobot_telecatch/e.py": "from . import d\n",
    })
    found = cycle_violations(imports)
    assert found == ["import cycle lerobot_telecatch.a -> lerobot_telecatch.b -> lerobot_telecatch.c -> "
                     "lerobot_telecatch.a: lerobot_telecatch/a.py:1 imports lerobot_telecatch.b; "
                     "lerobot_telecatch/b.py:2 imports lerobot_telecatch.c; lerobot_telecatch/c.py:5 imports "
                     "lerobot_telecatch.a (no import circle)"]


def test_checker_counts_lines(tmp_path, monkeypatch):
    _fake(tmp_path, monkeypatch, {"lerobot_telecatch/__init__.py": ""})
    short, long = tmp_path / "short.py", tmp_path / "long.py"
    short.write_text("x = 1\n" * MAX_LINES)
    long.write_text("x = 1\n" * (MAX_LINES + 1))
    assert long_files([short, long]) == [f"long.py:{MAX_LINES + 1}: {MAX_LINES + 1} lines (files under "
                                         f"{MAX_LINES} lines)"]
