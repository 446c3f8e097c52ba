"""The package as a package: every module imports alone (no cycles), no module reads
another's underscore names, the docs date nothing by a numbered period of work, and a
wheel built by ``pip wheel .`` runs from another folder with its towns and
hyperparameters inside."""

import ast
import json
import os
import re
import subprocess
import sys
import venv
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
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(folder / "dist")], check=True,
                   capture_output=True)
    wheel = next((folder / "dist").glob("urbandrive-*.whl"))
    target = folder / "venv"
    venv.EnvBuilder(with_pip=True).create(target)
    python = target / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (Path(site.stdout.strip()) / "urbandrive_deps.pth").write_text("\n".join(deps) + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                   check=True, capture_output=True)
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
