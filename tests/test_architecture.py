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
