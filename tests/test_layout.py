"""The tree's layers: the laboratory (benchmarks/, scripts/) and the results (results/)
live outside the package and its wheel, docs/ holds pages and pictures only, and a path
into the results' old home under docs/ still loads."""

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import urbandrive
from urbandrive.agents.run import RunDir
from urbandrive.hyperparams import check_profile, profile_table
from urbandrive.results import results_path
from urbandrive.sim.network import resolve_net_path
from urbandrive.study.spec import load_study

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(urbandrive.__file__).parent
PICTURES = (".png", ".gif", ".jpg", ".jpeg", ".svg")
LABORATORY = ("benchmarks/", "scripts/", "results/", "tools/", "urbandrive/tools/", "tests/")


def _tracked(folder: str) -> list[str]:
    done = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    return done.stdout.split()


def test_docs_holds_only_pages_and_pictures():
    data = [f for f in _tracked("docs") if not f.endswith((".md", *PICTURES))]
    assert not data, data


def test_no_path_in_the_package_points_into_docs():
    """No string in the package's code (docstrings aside) starts with ``docs/``: no
    default writes there."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                      if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
                      and node.body and isinstance(node.body[0], ast.Expr)}
        found += [f"{path.relative_to(ROOT)}:{node.lineno}" for node in ast.walk(tree)
                  if isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and id(node) not in docstrings and node.value.lstrip().startswith("docs/")]
    assert not found, found


def test_a_missing_path_under_the_old_docs_folders_maps_to_results(tmp_path):
    assert results_path("docs/results/paper/raw") == Path("results/paper/raw")
    assert results_path("docs/bench/agents.json") == Path("results/bench/agents.json")
    assert results_path(tmp_path / "docs" / "results" / "x") == tmp_path / "results" / "x"
    assert results_path("docs/study.md") == Path("docs/study.md")  # not a moved folder
    kept = tmp_path / "docs" / "results" / "here"
    kept.mkdir(parents=True)
    assert results_path(kept) == kept  # a path that exists is used as it is


def test_a_study_naming_docs_results_reads_and_writes_results(tmp_path):
    text = (ROOT / "studies" / "paper.yml").read_text()
    assert "results: results/paper\n" in text
    old = tmp_path / "paper.yml"
    old.write_text(text.replace("results: results/paper\n", "results: docs/results/paper\n"))
    assert load_study(old)["results"] == "results/paper"


def test_archives_and_profiles_named_by_their_old_paths_load(monkeypatch):
    monkeypatch.chdir(ROOT)
    run = RunDir("docs/results/paper/raw/sac_vae_grid_s0")
    assert run.path == Path("results/paper/raw/sac_vae_grid_s0")
    assert run.load_config() == RunDir(run.path).load_config()
    old = "docs/results/sweep_ddpg_vae_grid/best.yml"  # as archived run configs name it
    assert check_profile(old) == old
    assert profile_table(old) == profile_table("results/sweep_ddpg_vae_grid/best.yml")
    town = "docs/results/benchmark_scripted/town_s0.net.xml"  # as the benchmark's cells name it
    assert resolve_net_path(town) == (ROOT / "results/benchmark_scripted/town_s0.net.xml")


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory) -> list[str]:
    folder = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(folder)], check=True,
                   capture_output=True)
    with zipfile.ZipFile(next(folder.glob("urbandrive-*.whl"))) as wheel:
        return wheel.namelist()


def test_the_wheel_holds_the_package_and_nothing_of_the_laboratory(wheel_names):
    top = {name.split("/")[0] for name in wheel_names}
    assert top == {"urbandrive", f"urbandrive-{urbandrive.__version__}.dist-info"}, top
    assert not [n for n in wheel_names if n.startswith(LABORATORY)]
    assert "urbandrive/study/paper_reference.yml" in wheel_names  # the report's data
    assert f"urbandrive-{urbandrive.__version__}.dist-info/licenses/LICENSE" in wheel_names
