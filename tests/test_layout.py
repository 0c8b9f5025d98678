"""The import graph, at two levels. Modules: no two modules of dgail or its CLI import each other
(at any level, function bodies included), so every import runs one way. Packages: the same holds
between dgail's packages (dgail.data, dgail.teleop, dgail.recording, dgail.algos, ...), its
top-level modules (dgail.render, dgail.loop, ...) and the CLI, each one node, so that a cycle
hidden by the modules it runs through (data.x -> render -> data.y) shows too; the data layer
imports nothing above it; and no module imports a private name (a leading underscore) of another
package."""

import ast
import tomllib

from helpers import ROOT


def sources(root=ROOT) -> dict[str, ast.Module]:
    """Module name -> its parsed source, for dgail and its CLI under `root`. The CLI's modules
    are named as they are imported: cli/ installs as dgail_cli (pyproject.toml's package-dir)."""
    out = {}
    for path in [*root.joinpath("dgail").rglob("*.py"), *root.joinpath("cli").rglob("*.py")]:
        parts = path.relative_to(root).with_suffix("").parts
        parts = ("dgail_cli", *parts[1:]) if parts[0] == "cli" else parts
        out[".".join(parts).removesuffix(".__init__")] = ast.parse(path.read_text())
    return out


def imports(root=ROOT) -> dict[str, set[str]]:
    """Module name -> the modules of dgail and its CLI it imports (anywhere in it)."""
    graph = {}
    for name, tree in sources(root).items():
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                deps.add(node.module)
                deps.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                deps.update(alias.name for alias in node.names)
        graph[name] = deps
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def package_of(module: str, modules) -> str:
    """The package-level node of a module: its package below dgail (dgail.data for
    dgail.data.hdf5, dgail.teleop for dgail.teleop.app), the CLI as one node (dgail_cli); a
    top-level module of dgail (dgail.render, dgail.loop, dgail itself) is its own node."""
    parts = module.split(".")
    if parts[0] == "dgail_cli":
        return "dgail_cli"
    top = ".".join(parts[:2])
    return top if any(m.startswith(top + ".") for m in modules) else module


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Package-level node -> the other nodes its modules import, from a module graph."""
    out = {package_of(m, graph): set() for m in graph}
    for m, deps in graph.items():
        out[package_of(m, graph)].update(package_of(d, graph) for d in deps)
    return {p: deps - {p} for p, deps in out.items()}


def private_imports(root=ROOT) -> list[str]:
    """'importer: module.name' for every private name (leading underscore, not a dunder) that
    a module takes from a module of another package: `from M import _x`, `import M._x`, or
    `alias._x` on a module it imported."""
    trees = sources(root)
    private = lambda name: name.startswith("_") and not name.startswith("__")  # noqa: E731
    found = []
    for name, tree in trees.items():
        here = package_of(name, trees)
        aliases = {}  # local name -> module of another package
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in trees:
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    if full in trees:  # a module itself
                        if package_of(full, trees) != here:
                            aliases[alias.asname or alias.name] = full
                        if private(alias.name) and package_of(full, trees) != here:
                            found.append(f"{name}: {full}")
                    elif private(alias.name) and package_of(node.module, trees) != here:
                        found.append(f"{name}: {full}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in trees and package_of(alias.name, trees) != here:
                        if any(private(part) for part in alias.name.split(".")):
                            found.append(f"{name}: {alias.name}")
                        if alias.asname:
                            aliases[alias.asname] = alias.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and private(node.attr)):
                found.append(f"{name}: {aliases[node.value.id]}.{node.attr}")
    return sorted(set(found))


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


def test_the_package_graph_has_its_nodes_and_edges():
    graph = package_graph(imports())
    for node in ("dgail", "dgail.data", "dgail.teleop", "dgail.recording", "dgail.algos",
                 "dgail.render", "dgail.loop", "dgail.evaluation", "dgail_cli"):
        assert node in graph
    assert "dgail.data.hdf5" not in graph and "dgail_cli.main" not in graph
    assert {"dgail.data", "dgail.render", "dgail.teleop"} <= graph["dgail.recording"]
    assert "dgail.data" in graph["dgail.teleop"] and "dgail.data" in graph["dgail.render"]
    assert "dgail.recording" in graph["dgail_cli"] and "dgail.api" in graph["dgail"]


def test_no_package_level_import_cycle():
    assert cycles(package_graph(imports())) == []


def test_the_data_layer_imports_nothing_above_it():
    """dgail.data formats, reads, writes and validates files: it imports only the modules that
    import no other part of dgail but each other (errors, versions, envs, video), never what
    records (dgail.recording, dgail.teleop, dgail.render) nor what trains."""
    assert package_graph(imports())["dgail.data"] <= {"dgail.errors", "dgail.versions",
                                                      "dgail.envs", "dgail.video"}


def write_tree(root, files: dict[str, str]) -> None:
    for path, text in files.items():
        root.joinpath(path).parent.mkdir(parents=True, exist_ok=True)
        root.joinpath(path).write_text(text)


def test_a_package_cycle_hidden_in_a_function_is_found(tmp_path):
    """A planted data -> render -> data circle through three modules (the import of render in a
    function body): no two modules import each other and no module cycle, yet a package cycle."""
    write_tree(tmp_path, {
        "dgail/__init__.py": "", "dgail/errors.py": "",
        "dgail/data/__init__.py": "from dgail.data.hdf5 import read\n",
        "dgail/data/hdf5.py": "from dgail.errors import DgailError\n",
        "dgail/data/record.py": "def frames():\n    from dgail.render import draw\n",
        "dgail/render.py": "from dgail.data.hdf5 import read\n",
        "cli/main.py": "from dgail.data import record\n"})
    graph = imports(tmp_path)
    assert cycles(graph) == []
    assert package_graph(graph)["dgail_cli"] == {"dgail.data"}
    assert cycles(package_graph(graph)) == [["dgail.data", "dgail.render"]]
    graph["dgail.render"].clear()
    assert cycles(package_graph(graph)) == []


def test_no_private_name_is_imported_from_another_package():
    assert private_imports() == []


def test_private_imports_finds_each_form(tmp_path):
    write_tree(tmp_path, {
        "dgail/__init__.py": "", "dgail/versions.py": "__version__ = '0'\n",
        "dgail/data/__init__.py": "", "dgail/data/record.py": "def _save(): pass\n",
        "dgail/data/_private.py": "",
        "dgail/data/convert.py": "from dgail.data.record import _save\n",  # same package
        "dgail/teleop/__init__.py": "",
        "dgail/teleop/recording.py": "from dgail.data.record import _save, parts_dir\n"
                                     "from dgail.versions import __version__\n",
        "dgail/teleop/app.py": "def f():\n    from dgail.data import record\n"
                               "    import dgail.data._private\n    return record._save()\n",
        "cli/main.py": "import dgail.data.record as rec\nrec._save()\n"})
    assert private_imports(tmp_path) == [
        "dgail.teleop.app: dgail.data._private", "dgail.teleop.app: dgail.data.record._save",
        "dgail.teleop.recording: dgail.data.record._save",
        "dgail_cli.main: dgail.data.record._save"]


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
