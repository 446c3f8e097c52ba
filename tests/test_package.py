"""The package as a package: every module imports alone, the import graph (function-local
imports too) has no cycle and no upward import of the CLIs, no module reads another's
underscore names, the docs date nothing by a numbered period of work, and a
wheel built by ``pip wheel .`` runs from another folder with its towns and
hyperparameters inside."""

import ast
import json
import os
import re
import subprocess
import sys
import venv
from collections.abc import Iterator
from pathlib import Path

import pytest

import urbandrive

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(urbandrive.__file__).parent


def _modules() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def test_every_module_imports_alone():
    """Each module first in a clean urbandrive import state: an import cycle shows up."""
    script = (
        "import importlib, sys\n"
        "bad = []\n"
        f"for name in {_modules()!r}:\n"
        "    for loaded in [m for m in sys.modules if m.split('.')[0] == 'urbandrive']:\n"
        "        del sys.modules[loaded]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except Exception as exc:\n"
        "        bad.append(f'{name}: {type(exc).__name__}: {exc}')\n"
        "print('\\n'.join(bad))\n"
        "sys.exit(1 if bad else 0)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr


# Third-party modules a library function may import lazily (inside the function), because
# importing them costs seconds or pulls in a GPU runtime; every other import is at the top.
HEAVY = {"torch", "stable_baselines3", "sbx", "jax", "ray", "optuna", "cv2", "matplotlib",
         "PIL", "sumo", "libsumo", "pufferlib"}


def _module_paths() -> dict[str, Path]:
    """Module name -> its file, for the library's modules."""
    paths = {}
    for name in _modules():
        stem = PACKAGE.parent / name.replace(".", "/")
        paths[name] = stem.with_suffix(".py") if stem.with_suffix(".py").exists() \
            else stem / "__init__.py"
    return paths


def _is_guard(node: ast.AST, name: str) -> bool:
    """``if TYPE_CHECKING:`` (name "TYPE_CHECKING") or ``if __name__ == "__main__":``."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    if name == "TYPE_CHECKING":
        return (isinstance(test, ast.Name) and test.id == name) or \
            (isinstance(test, ast.Attribute) and test.attr == name)
    return isinstance(test, ast.Compare) and isinstance(test.left, ast.Name) and \
        test.left.id == "__name__"


def _imports(tree: ast.AST, local: bool = False) -> Iterator[tuple[ast.stmt, bool]]:
    """Every import statement and whether it is function-local; the bodies of ``if
    TYPE_CHECKING:`` (never run) and ``if __name__ == "__main__":`` (the module run as a
    command, an entry point like cli/) are left out."""
    for node in ast.iter_child_nodes(tree):
        if _is_guard(node, "TYPE_CHECKING") or _is_guard(node, "__main__"):
            for child in node.orelse:
                yield from _imports(ast.Module(body=[child]), local)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, local
        yield from _imports(node, local or isinstance(node, (ast.FunctionDef,
                                                             ast.AsyncFunctionDef)))


def _targets(node: ast.stmt, name: str, path: Path, known: set[str]) -> list[str]:
    """The modules an import statement in module ``name`` loads (``from . import x``
    resolved; ``from a import b`` is module ``a.b`` when that is one, else ``a``)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    base = node.module or ""
    if node.level:
        parts = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join([*parts, base] if base else parts)
    return [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
            for alias in node.names]


def import_graph() -> tuple[dict[str, set[str]], list[str]]:
    """urbandrive module -> the urbandrive modules it imports, at import time or in a
    function; and the lazy third-party imports that are not in HEAVY."""
    paths = _module_paths()
    known = set(_modules())
    graph, light = {}, []
    for name, path in paths.items():
        graph[name] = set()
        for node, local in _imports(ast.parse(path.read_text())):
            for target in _targets(node, name, path, known):
                top = target.split(".")[0]
                if top == "urbandrive":
                    graph[name].add(target)
                elif local and top not in HEAVY and top not in sys.stdlib_module_names:
                    light.append(f"{name}:{node.lineno} imports {target} in a function")
    return graph, light


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected group of modules (Tarjan's algorithm,
    then a path back to the group's first module)."""
    index, low, stack, groups = {}, {}, [], []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = {stack.pop()}
            while node not in group:
                group.add(stack.pop())
            if len(group) > 1:
                groups.append(group)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [_cycle_in(graph, group) for group in groups]


def _cycle_in(graph: dict[str, set[str]], group: set[str]) -> list[str]:
    start = min(group)
    paths, seen = [[start]], {start}
    while paths:
        path = paths.pop(0)
        for target in sorted(graph[path[-1]] & group):
            if target == start:
                return [*path, start]
            if target not in seen:
                seen.add(target)
                paths.append([*path, target])
    return sorted(group)


def test_the_import_graph_has_no_cycle():
    """Function-local imports count: a cycle hidden in a function is still a cycle."""
    graph, _ = import_graph()
    cycles = [" -> ".join(cycle) for cycle in _cycles(graph)]
    assert not cycles, "import cycles: " + "; ".join(cycles)


def test_the_library_never_imports_the_clis():
    graph, _ = import_graph()
    upward = [f"{name} imports {target}" for name, targets in sorted(graph.items())
              if not name.startswith("urbandrive.cli") for target in sorted(targets)
              if target == "urbandrive.cli" or target.startswith("urbandrive.cli.")]
    assert not upward, upward


def test_lazy_imports_are_only_of_heavy_modules():
    _, light = import_graph()
    assert not light, f"import these at the top, or add them to HEAVY: {light}"


def test_the_import_graph_sees_a_cycle_in_a_function(tmp_path):
    """The check itself: two modules that import each other, one of them in a function."""
    graph = {"urbandrive.a": {"urbandrive.b"}, "urbandrive.b": {"urbandrive.a"},
             "urbandrive.c": {"urbandrive.a"}}
    assert _cycles(graph) == [["urbandrive.a", "urbandrive.b", "urbandrive.a"]]
    source = "def f():\n    from . import b\n"
    (node, local), = _imports(ast.parse(source))
    assert local and _targets(node, "urbandrive.a", tmp_path / "a.py",
                              {"urbandrive.b"}) == ["urbandrive.b"]
    guarded = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import urbandrive.b\n"
    assert [n.lineno for n, _ in _imports(ast.parse(guarded))] == [1]


def _underscore_uses(path: Path) -> list[str]:
    """``from urbandrive.x import _y`` and ``module._y`` on an imported urbandrive module."""
    tree = ast.parse(path.read_text())
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("urbandrive"):
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"{path.name}:{node.lineno} imports {alias.name}")
                modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            modules.update(a.asname or a.name for a in node.names
                           if a.name.startswith("urbandrive"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                and not node.attr.startswith("__") and isinstance(node.value, ast.Name) \
                and node.value.id in modules:
            found.append(f"{path.name}:{node.lineno} reads {node.value.id}.{node.attr}")
    return found


def test_no_module_imports_another_modules_underscore_names():
    found = [use for path in PACKAGE.rglob("*.py") for use in _underscore_uses(path)]
    assert not found, found


def test_docs_and_code_date_nothing_by_a_numbered_period_of_work():
    pattern = re.compile(r"\bsessions? \d|\bsession-\d|\bin round \d", re.I)
    pages = [ROOT / "README.md", *ROOT.glob("docs/**/*.md"), *PACKAGE.rglob("*.py"),
             *ROOT.glob("studies/*.yml")]
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in pages
            for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, hits


def test_readme_is_short():
    assert (ROOT / "README.md").stat().st_size <= 12 * 1024


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """A fresh venv with only the wheel of this checkout installed; the dependencies come
    from the test interpreter's site-packages (a path entry, so its editable-install hook
    is not loaded)."""
    folder = tmp_path_factory.mktemp("wheel")
    # With build isolation, as a user builds it: the test venv's own setuptools may be
    # older than the build-system's (python -m venv on 3.11 seeds setuptools 65).
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                            "-q", "-w", str(folder / "dist")], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    wheel = next((folder / "dist").glob("urbandrive-*.whl"))
    target = folder / "venv"
    venv.EnvBuilder(with_pip=True).create(target)
    python = target / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (Path(site.stdout.strip()) / "urbandrive_deps.pth").write_text("\n".join(deps) + "\n")
    installed = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps",
                                str(wheel)], capture_output=True, text=True)
    assert installed.returncode == 0, installed.stderr[-3000:]
    return target, folder


def test_the_wheel_runs_from_another_folder(wheel_env):
    target, folder = wheel_env
    python, elsewhere = target / "bin" / "python", folder / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    script = (
        "import json, gymnasium as gym, urbandrive\n"
        "from urbandrive.sim.network import bundled_towns\n"
        "from urbandrive.agents.factory import load_hyperparams\n"
        "out = {'file': urbandrive.__file__, 'towns': bundled_towns()}\n"
        "for town in out['towns']:\n"
        "    env = gym.make('urbandrive/LaneFollow-v0', net=town)\n"
        "    obs, _ = env.reset(seed=0)\n"
        "    obs, *_ = env.step(env.action_space.sample())\n"
        "    env.close()\n"
        "out['sb2'] = load_hyperparams('ddpg', 'latent', profile='sb2')['policy']\n"
        "print(json.dumps(out))\n")
    done = subprocess.run([str(python), "-c", script], cwd=elsewhere, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert str(ROOT) not in report["file"]  # the installed copy, not this checkout
    assert report["towns"] == ["arterial", "curvy", "grid", "lights", "organic"]
    assert report["sb2"] == "sb2_ddpg"
    cli = target / "bin" / "urbandrive"
    done = subprocess.run([str(cli), "evaluate", "--driver", "scripted", "--net", "grid",
                           "--episodes", "1", "--out", "eval.json"], cwd=elsewhere, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads((elsewhere / "eval.json").read_text())["scripted"]["grid"]["summary"]
    done = subprocess.run([str(cli), "nets", "check", "curvy"], cwd=elsewhere, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_the_version_is_the_projects():
    text = (ROOT / "pyproject.toml").read_text()
    assert f'version = "{urbandrive.__version__}"' in text
    assert f"## {urbandrive.__version__} " in (ROOT / "CHANGELOG.md").read_text()
