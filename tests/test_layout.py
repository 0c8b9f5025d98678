"""The module graph: no two modules of dgail or its CLI import each other (at any level, function
bodies included), so every import runs one way."""

import ast
import tomllib

from helpers import ROOT


def imports() -> dict[str, set[str]]:
    """Module name -> the modules of dgail and its CLI it imports. The CLI's modules are named as
    they are imported: cli/ installs as dgail_cli (pyproject.toml's package-dir)."""
    graph = {}
    for path in [*ROOT.joinpath("dgail").rglob("*.py"), *ROOT.joinpath("cli").rglob("*.py")]:
        parts = path.relative_to(ROOT).with_suffix("").parts
        parts = ("dgail_cli", *parts[1:]) if parts[0] == "cli" else parts
        name = ".".join(parts).removesuffix(".__init__")
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                deps.add(node.module)
                deps.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                deps.update(alias.name for alias in node.names)
        graph[name] = deps
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def test_no_two_modules_import_each_other():
    graph = imports()
    assert "dgail.loop" in graph and "dgail.offpolicy" in graph["dgail.loop"]
    assert "dgail_cli.app" in graph["dgail_cli.main"]  # the CLI's imports are in the graph too
    assert "dgail_cli.main" in graph["dgail.__main__"]
    mutual = sorted({tuple(sorted((a, b))) for a in graph for b in graph[a] if a in graph[b]})
    assert mutual == []


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycles_finds_a_cycle_of_three():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_import_cycle_of_any_length():
    assert cycles(imports()) == []


def test_every_train_option_is_in_one_help_panel(cli):
    from dgail_cli.train_cmds import TRAIN_PANELS

    result = cli("train", "--help")
    assert result.exit_code == 0
    assert all(panel.split(" (")[0] in result.output for panel in TRAIN_PANELS)
    assert len(TRAIN_PANELS["Start here"]) <= 12


def test_every_package_folder_is_installed_and_cli_is_dgail_cli():
    """pyproject.toml lists the packages (cli/ installs as dgail_cli): a new folder of dgail/
    must be listed there too, or an installed dgail lacks it."""
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {".".join(p.relative_to(ROOT).parts) for p in [ROOT / "dgail",
                                                              *ROOT.joinpath("dgail").rglob("*")]
               if p.is_dir() and p.name != "__pycache__"}
    assert set(setuptools["packages"]) == folders | {"dgail_cli"}
    assert setuptools["package-dir"] == {"dgail_cli": "cli"}
