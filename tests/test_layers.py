"""The house's structure, as an import-graph tool would check it: the model's wings
import only from the wings before them (scene, physics, assembly, run, analysis), its
modules import each other without cycles, nothing in the model imports the tools above
it, and the FMU slave uses the model only through the package's door."""
import ast
import sys
from pathlib import Path

import model

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "model"
WINGS = ["scene", "physics", "assembly", "run", "analysis"]
#: the modules a model file may import besides its own package's
OUTSIDE = {"numpy", "scipy", "numba"}
#: ... and the optional extras', inside the function that needs them only (the model and
#: its FMU import without them): python-control for LinearModel.to_control
OPTIONAL = {"control"}


def module_name(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def targets(node, path):
    """The absolute modules an import statement of ``path`` names (for ``from . import x``
    also x, where x is a module)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    if node.level:
        parts = package.split(".")
        target = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module
                                                                  else []))
    else:
        target = node.module
    modules = [f"{target}.{a.name}" for a in node.names
               if (ROOT / Path(*f"{target}.{a.name}".split("."))).with_suffix(".py").is_file()]
    return [target] + modules


def imports(path, module_level=False):
    """(line, absolute module) of the imports in a file: all of them (function-level ones
    included), or those that run when it is imported."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level else ast.walk(tree)
    return [(node.lineno, t) for node in nodes if isinstance(node, (ast.Import, ast.ImportFrom))
            for t in targets(node, path)]


def model_files():
    return [p for p in MODEL.rglob("*.py") if "__pycache__" not in p.parts]


def wing_of(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in WINGS else None


def test_the_wings_import_only_from_the_wings_before_them():
    upward = []
    for path in model_files():
        here = wing_of(module_name(path))
        if here is None:
            continue
        for line, target in imports(path):
            there = wing_of(target)
            if there is not None and WINGS.index(there) > WINGS.index(here):
                upward.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
    assert not upward, "\n".join(upward)


def test_the_model_imports_nothing_above_it():
    """Only the standard library, numpy, scipy, numba and the package itself (every import
    inside it relative, so that the FMU can import it under a name of its own), and an
    optional extra in a function; the entry point ``python -m model`` is the one file
    that starts the tools' command line."""
    stdlib = sys.stdlib_module_names
    wrong = []
    for path in model_files():
        if path.name == "__main__.py":
            continue
        tree = ast.parse(path.read_text())
        in_functions = {id(n) for f in ast.walk(tree)
                        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                        for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 0 or isinstance(node, ast.Import):
                names = [node.module] if isinstance(node, ast.ImportFrom) else \
                    [a.name for a in node.names]
                for name in names:
                    top = name.split(".")[0]
                    optional = top in OPTIONAL and id(node) in in_functions
                    if top not in stdlib and top not in OUTSIDE and not optional:
                        wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {name}")
    assert not wrong, "\n".join(wrong)


def test_the_model_modules_import_each_other_without_cycles():
    """Module-level imports only: a function-level import runs after its module loaded."""
    graph = {module_name(p): {t for _, t in imports(p, module_level=True)
                              if t.startswith("model.") and t != module_name(p)}
             for p in model_files()}
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = 1
        for nxt in graph.get(node, ()):
            if nxt not in graph:
                continue
            if state.get(nxt) == 1 and not node.startswith(nxt + "."):
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt])
                              if nxt in stack else f"{node} -> {nxt}")
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(cycles)


def test_the_fmu_slave_uses_the_model_through_its_door_only():
    """No importlib of model internals, no private constant: every attribute the slave
    package reads off the model package is one ``model.__all__`` exports, and only its
    bootstrap (loader.py, which imports the slave package and the model under names of
    their own) imports a module by name."""
    slave_package = ROOT / "fmu_src" / "flexbeam_fmu"
    wrong = []
    for path in slave_package.glob("*.py"):
        bootstrap = path.name == "loader.py"
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, (ast.Name, ast.Attribute)):
                owner = node.value.attr if isinstance(node.value, ast.Attribute) else node.value.id
                if owner == "package" and node.attr not in model.__all__ and \
                        not node.attr.startswith("__"):
                    wrong.append(f"{path.name}:{node.lineno} reads {owner}.{node.attr}")
            if not bootstrap and isinstance(node, ast.Call) and \
                    isinstance(node.func, ast.Attribute) and node.func.attr == "import_module":
                wrong.append(f"{path.name}:{node.lineno} imports a module by name")
    assert not wrong, "\n".join(wrong)
