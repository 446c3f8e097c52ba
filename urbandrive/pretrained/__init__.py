"""Trained agents shipped with the package, like rl-zoo's: ``--pretrained NAME``.

Each agent is a folder ``urbandrive/pretrained/<name>/``:

```
agent.zip    the SB3 model (loaded without unpickling, as any run: agents/evaluation.py)
vae.pt       its VAE (torch weights_only); only for an agent that sees a VAE's latent
config.yml   the run's config, its VAE path written as "vae.pt"
card.md      what it was trained on, how, and where its measured results are
```

:func:`pretrained_run` gives a normal run directory for one (in the user cache, with the
VAE path made absolute), so ``evaluate.py --pretrained NAME`` and ``train.py agent
--init-from NAME`` treat it as any other run.
"""

from __future__ import annotations

import shutil
import tempfile
from importlib import resources
from pathlib import Path

import yaml

from urbandrive.errors import ConfigError
from urbandrive.io import file_sha256

PRETRAINED_DIR = Path(str(resources.files(__name__)))
FILES = ("agent.zip", "config.yml")  # every agent's; vae.pt where its config names one


def _complete(folder: Path) -> bool:
    if not all((folder / name).is_file() for name in FILES):
        return False
    return not _uses_vae(yaml.safe_load((folder / "config.yml").read_text())) \
        or (folder / "vae.pt").is_file()


def _uses_vae(config: dict) -> bool:
    return bool(config.get("env", {}).get("observation", {}).get("vae"))


def pretrained_names() -> list[str]:
    """The shipped agents' names."""
    return sorted(p.name for p in PRETRAINED_DIR.iterdir() if p.is_dir() and _complete(p))


def pretrained_folder(name: str) -> Path:
    """The package folder of agent ``name``; ValueError listing the names that exist."""
    if name not in pretrained_names():
        raise ConfigError(f"unknown pretrained agent '{name}'; the pretrained agents are:"
                          f" {', '.join(pretrained_names()) or 'none'}")
    return PRETRAINED_DIR / name


def pretrained_run(name: str) -> Path:
    """A run directory for agent ``name`` (``config.yml`` and ``final.zip``), made once per
    agent version (its weights and its config) in the user cache, atomically."""
    import hashlib

    from urbandrive.render.cache import cache_dir

    folder = pretrained_folder(name)
    key = hashlib.sha256((file_sha256(folder / "agent.zip")
                          + file_sha256(folder / "config.yml")).encode()).hexdigest()[:12]
    run = cache_dir() / "pretrained" / f"{name}_{key}"
    if (run / "final.zip").is_file():
        return run
    config = yaml.safe_load((folder / "config.yml").read_text())
    if _uses_vae(config):
        config["env"]["observation"]["vae"] = str((folder / "vae.pt").resolve())
    run.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{name}-", dir=run.parent) as scratch:
        work = Path(scratch) / "run"
        work.mkdir()
        (work / "config.yml").write_text(yaml.safe_dump(config, sort_keys=False))
        shutil.copyfile(folder / "agent.zip", work / "final.zip")
        try:
            work.rename(run)
        except OSError:  # another process made it meanwhile
            if not (run / "final.zip").is_file():
                raise
    return run


def resolve_source(source: str) -> Path:
    """``--init-from``'s argument: a pretrained agent's name, or a run directory."""
    if source in pretrained_names():
        return pretrained_run(source)
    path = Path(source)
    if path.is_dir() and (path / "config.yml").is_file():
        return path
    raise ConfigError(f"--init-from {source}: neither a pretrained agent"
                      f" ({', '.join(pretrained_names()) or 'none shipped'}) nor a run"
                      " directory with a config.yml")
