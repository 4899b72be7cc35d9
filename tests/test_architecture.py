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
    p.write_text("from tmdopt.optimize import _Structure\nimport tmdopt.simulate as s\ns._grid\nfrom tmdopt import _io\n")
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


def test_every_public_name_of_shadowed_modules_is_reachable_from_tmdopt():
    """tmdopt.optimize, tmdopt.simulate and tmdopt.sweep are functions at the top level; every public
    name of those modules (and of the tuning layer) is reachable as tmdopt.NAME and listed in __all__."""
    import importlib
    import inspect

    for mod_name in ("optimize", "simulate", "sweep", "problem", "solver", "baselines", "discretization"):
        mod = importlib.import_module(f"tmdopt.{mod_name}")
        for n, v in vars(mod).items():
            if n.startswith("_") or inspect.ismodule(v) or n in ("main", "annotations"):
                continue
            if getattr(v, "__module__", mod.__name__) not in (mod.__name__, None) and not n.isupper():
                continue  # imported from elsewhere (checked in its own module)
            assert hasattr(tmdopt, n), f"tmdopt.{mod_name}.{n} is not reachable as tmdopt.{n}"
            assert n in tmdopt.__all__, f"{n} missing from tmdopt.__all__"
    assert all(hasattr(tmdopt, n) for n in tmdopt.__all__)


def test_optimize_help_names_only_paths_that_exist():
    import re

    from tmdopt.cli.optimize import parser

    text = parser().format_help()
    for path in re.findall(r"tmdopt(?:\.\w+)+", text):
        obj = tmdopt
        for part in path.split(".")[1:]:
            obj = getattr(obj, part)  # raises AttributeError if the help points nowhere
