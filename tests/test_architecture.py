"""Architecture rules checked on the source: one public layer per idea.

* No tmdopt module imports an underscore name from another tmdopt module, nor reaches into one
  as ``module._name`` (a name a module needs from another is a public function of that layer).
"""

import ast
import pathlib

import tmdopt

ROOT = pathlib.Path(tmdopt.__file__).parent
NAMEDTUPLE_API = {"_fields", "_replace", "_asdict", "_make", "_field_defaults"}  # public despite the underscore
SOURCES = sorted(p for p in ROOT.rglob("*.py"))


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _private_imports(path: pathlib.Path, here: str | None = None) -> list:
    tree = ast.parse(path.read_text(), str(path))
    here = _module_name(path) if here is None else here
    bad = []
    tmdopt_aliases = {}  # local name -> tmdopt module it stands for
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "tmdopt":
            for a in node.names:
                if a.name.startswith("_"):
                    bad.append(f"{here}:{node.lineno} imports {a.name} from {node.module}")
                tmdopt_aliases[a.asname or a.name] = f"{node.module}.{a.name}"
            if any(p.startswith("_") for p in node.module.split(".")[1:]):
                bad.append(f"{here}:{node.lineno} imports from private module {node.module}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "tmdopt":
                    if any(p.startswith("_") for p in a.name.split(".")[1:]):
                        bad.append(f"{here}:{node.lineno} imports private module {a.name}")
                    tmdopt_aliases[a.asname or a.name.split(".")[0]] = a.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and node.attr not in NAMEDTUPLE_API):
            base = node.value
            if isinstance(base, ast.Name) and base.id in tmdopt_aliases and tmdopt_aliases[base.id] != here:
                bad.append(f"{here}:{node.lineno} reaches into {tmdopt_aliases[base.id]}.{node.attr}")
    return bad


def test_no_module_imports_another_modules_private_names():
    bad = [b for p in SOURCES for b in _private_imports(p)]
    assert not bad, "\n".join(bad)


def test_checker_can_fail(tmp_path):
    p = tmp_path / "x.py"
    p.write_text("from tmdopt.tuning.optimize import _Structure\nimport tmdopt.simulate as s\ns._grid\nfrom tmdopt import _io\n")
    bad = _private_imports(p, "tmdopt.x")
    assert len(bad) == 3, bad
    assert any("_Structure" in b for b in bad) and any("_grid" in b for b in bad) and any("_io" in b for b in bad)


def test_no_function_over_100_lines_outside_builder_model():
    long = []
    for p in SOURCES:
        tree = ast.parse(p.read_text())
        for cls in [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == "Model"]:
            for f in ast.walk(cls):
                f.in_model = True
        for n in ast.walk(tree):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and not getattr(n, "in_model", False):
                if n.end_lineno - n.lineno + 1 > 100:
                    long.append(f"{_module_name(p)}.{n.name}: {n.end_lineno - n.lineno + 1} lines")
    assert not long, "\n".join(long)


LAYERS = ("cli", "reproduce", "bench", "reports", "devices", "studies", "identification", "files", "tuning", "models", "systems",
          "roads", "core")
"""The subpackages, top layer first (pyproject.toml's [tool.importlinter] contract orders them)."""

COMMAND_ENTRIES = {"tmdopt.optimize", "tmdopt.road", "tmdopt.validate", "tmdopt.__main__", "tmdopt.reproduce.__main__",
                   "tmdopt.bench.__main__"}
"""``python -m`` entry points: three lines each, into :mod:`tmdopt.cli`."""

MAX_LINES = 600


def test_imports_point_down_the_layers():
    """pyproject.toml's import-linter contract: every import (direct or through a chain) points down."""
    from importlinter.cli import lint_imports

    assert lint_imports(config_filename=str(ROOT.parent / "pyproject.toml"), no_cache=True) == 0


def test_no_import_cycles():
    import grimp

    graph = grimp.build_graph("tmdopt")
    cycles = []
    for a in sorted(graph.modules - {"tmdopt"}):
        for b in graph.find_modules_directly_imported_by(a) - {"tmdopt"}:
            chain = graph.find_shortest_chain(importer=b, imported=a)
            if chain and "tmdopt" not in chain:
                cycles.append(f"{a} -> " + " -> ".join(chain))
    assert not cycles, "\n".join(cycles)


def test_every_module_is_in_a_layer():
    """The folder tree is the architecture: beside the subpackages only config and the command entries."""
    top = {p.stem for p in ROOT.glob("*.py")} - {"__init__"}
    assert top == {"config", "optimize", "road", "validate", "__main__"}, top
    assert {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()} == set(LAYERS)


def test_no_module_over_600_lines():
    """Modules do one job (the builder's Model class aside: its lines are not counted)."""
    long = []
    for p in SOURCES:
        tree = ast.parse(p.read_text())
        n = len(p.read_text().splitlines())
        for cls in [c for c in tree.body if isinstance(c, ast.ClassDef) and c.name == "Model"]:
            n -= cls.end_lineno - cls.lineno + 1
        if n > MAX_LINES:
            long.append(f"{_module_name(p)}: {n} lines")
    assert not long, "\n".join(long)


def test_only_commands_have_a_main():
    """No library module keeps a main(): the commands live in tmdopt.cli."""
    bad = []
    for p in SOURCES:
        name = _module_name(p)
        if name.startswith("tmdopt.cli.") or name in COMMAND_ENTRIES:
            continue
        tree = ast.parse(p.read_text())
        if any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body):
            bad.append(name)
        if any(isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) for n in tree.body):
            bad.append(f"{name} (if __name__ == '__main__')")
    assert not bad, bad


def test_command_entries_are_thin():
    for name in COMMAND_ENTRIES:
        path = ROOT.parent / (name.replace(".", "/") + ".py")
        tree = ast.parse(path.read_text())
        imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
        assert all(getattr(n, "module", "") in ("tmdopt.cli." + name.split(".")[-1], "tmdopt.cli.main", None)
                   or n.module.startswith("tmdopt.cli.") for n in imports if isinstance(n, ast.ImportFrom)), name


def test_curated_top_level():
    """The top level holds what a notebook needs (at most ~80 names); no top-level name is also a
    module of the package (``tmdopt.optimize`` aside: its module is only ``python -m tmdopt.optimize``'s
    entry, never imported)."""
    assert len(tmdopt.__all__) <= 80, len(tmdopt.__all__)
    assert sorted(set(tmdopt.__all__)) == sorted(tmdopt.__all__)
    assert all(hasattr(tmdopt, n) for n in tmdopt.__all__)
    shadows = [n for n in tmdopt.__all__ if n != "optimize" and ((ROOT / f"{n}.py").exists() or (ROOT / n).is_dir())]
    assert not shadows, shadows
    public = {n for n in vars(tmdopt) if not n.startswith("_")}
    assert public - set(tmdopt.__all__) <= set(LAYERS) | {"config"}, public - set(tmdopt.__all__) - set(LAYERS)


def test_every_constant_has_one_value():
    """A constant name bound in two modules is the same constant (one name, one value); a command's
    PROG and DESCRIPTION are its own."""
    import importlib

    values = {}
    for p in SOURCES:
        name = _module_name(p)
        if name in COMMAND_ENTRIES:
            continue
        mod = importlib.import_module(name)
        for k, v in vars(mod).items():
            if (k.isupper() and not k.startswith("_") and isinstance(v, (int, float, str, tuple))
                    and k not in ("PROG", "DESCRIPTION")):
                values.setdefault(k, {}).setdefault(repr(v), []).append(name)
    clashes = {k: v for k, v in values.items() if len(v) > 1}
    assert not clashes, clashes


def test_optimize_help_names_only_paths_that_exist():
    import re

    from tmdopt.cli.optimize import parser

    text = parser().format_help()
    for path in re.findall(r"tmdopt(?:\.\w+)+", text):
        obj = tmdopt
        for part in path.split(".")[1:]:
            obj = getattr(obj, part)  # raises AttributeError if the help points nowhere


def test_tests_mirror_the_layout():
    """A layer's tests live in tests/<layer>/; tests/ itself holds only the cross-cutting ones (the
    architecture, the bad-input table, reliability, notebooks, eager calls, the float64 configuration)."""
    tests = pathlib.Path(__file__).parent
    folders = {p.name for p in tests.iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert folders <= set(LAYERS), folders - set(LAYERS)
    top = {p.stem for p in tests.glob("test_*.py")}
    assert top == {"test_architecture", "test_bad_input", "test_reliability", "test_notebooks", "test_eager_calls",
                   "test_config"}, top


def test_nothing_above_the_models_is_named_after_a_family():
    """No module, public function, class or constant above tmdopt.models carries a registered family's name:
    the front ends take a family; only its own model modules are named after it."""
    from tmdopt.models.families import FAMILIES

    above = LAYERS[:LAYERS.index("models")]
    bad = []
    for layer in above:
        for path in sorted((ROOT / layer).rglob("*.py")):
            words = [path.stem]
            tree = ast.parse(path.read_text())
            for node in tree.body:
                if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                    words.append(node.name)
                elif isinstance(node, ast.Assign):
                    words += [t.id for t in node.targets if isinstance(t, ast.Name)]
            for w in words:
                if not w.startswith("_") and any(f in w.lower() for f in FAMILIES):
                    bad.append(f"{path.relative_to(ROOT)}: {w}")
    assert not bad, bad
