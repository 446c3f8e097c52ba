"""The paper's study with three latents side by side: the RGB VAE under SB3's defaults
(`sb3`) and the original Stable Baselines' (`sb2`), from studies/paper_profiles.yml, and
the town encoder under SB3's defaults, from studies/paper_town.yml.

    python studies/paper_town_columns.py     # writes results/paper_town/columns.md

It reads the two studies' summary.json (written by `train.py study --report`) and
nothing else. Mean return with its 95 % CI over seeds; success on the run's own town
per seed, and how many seeds reach 80 %.
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ROOT / "results/paper_profiles/summary.json"
TOWN = ROOT / "results/paper_town/summary.json"
OUT = ROOT / "results/paper_town/columns.md"
COMPETENT = 0.8  # a seed "at 80 %": its own-town success rate is at least this


def cell(agent: dict | None) -> list[str]:
    """Mean return and success per seed of one study agent, or dashes."""
    if agent is None:
        return ["-", "-"]
    success = agent["own_town_success_per_seed"]
    at = sum(rate >= COMPETENT for rate in success)
    seeds = ", ".join(f"{rate * 100:.0f}" for rate in success)
    return [f"{agent['mean_return']:.0f} ± {agent['mean_return_ci95']:.0f}",
            f"{seeds} % ({at} of {len(success)} at 80 %)"]


def by_key(path: Path, profile: str) -> dict[tuple[str, str, str], dict]:
    agents = json.loads(path.read_text())["agents"]
    return {(a["algo"], a["obs"], a["town"]): a for a in agents if a["profile"] == profile}


def main() -> None:
    sb3, sb2, town = by_key(PROFILES, "sb3"), by_key(PROFILES, "sb2"), by_key(TOWN, "sb3")
    head = ["algorithm", "observation", "town", "sb3: mean return", "sb3: success per seed",
            "sb2: mean return", "sb2: success per seed", "town encoder: mean return",
            "town encoder: success per seed"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in sorted(set(sb3) | set(town)):
        algo, obs, place = key
        # the pixel agent never sees a VAE: its town-encoder row is the reused sb3 runs
        row = [algo, "camera (no VAE)" if obs == "camera" else "latent", place,
               *cell(sb3.get(key)), *cell(sb2.get(key)), *cell(town.get(key))]
        lines.append("| " + " | ".join(row) + " |")
    OUT.write_text("\n".join(lines) + "\n")
    print(OUT.read_text(), end="")


if __name__ == "__main__":
    main()
