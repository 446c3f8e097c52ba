"""The traffic student's arms side by side: ``results/traffic_ship/arms.md``.

    python studies/traffic_arms_table.py

Per arm (``studies/traffic_ship.py``'s ARMS, each benchmarked by its
``scripts/traffic_student*.sh`` in ``results/<arm>/``), per town of the arms' benchmark:
success empty / regular / dense, then collisions and red lights per km over the three
cells' episodes. ``bologna_acosta`` is the validation town the ship script chooses on;
``lights`` and ``organic`` were looked at too, so neither is a held-out town for the
shipped agent. :data:`AFTER_CHOICE` are arms run after the ship script's choice (shown,
not chosen from); :data:`LINE` and :data:`LATER` are the later generations' candidates.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "studies"))

from traffic_ship import ARMS, LEVELS, RESULTS, VALIDATION_TOWN  # noqa: E402

TOWNS = (VALIDATION_TOWN, "lights", "organic")
AFTER_CHOICE = ("traffic_student_closing", "traffic_student_hazard20",
                "traffic_student_signal20")
LINE = ("traffic_student_line", "traffic_student_line_taper")  # the driving line's arms
#   (studies/traffic_ship.py --generation line)
LATER = ("traffic_student_std", "traffic_student_stop", "traffic_student_std_shield",
         "traffic_student_stop_shield", "traffic_student_std_yield", "traffic_student_path",
         "traffic_student_path_shield", "traffic_student_path_hold")
#   the generations std, stop, shield, yield, path, hold
WHAT = {
    "traffic_student": "procedural towns without lights",
    "traffic_student_lights": "half the towns lit",
    "traffic_student_hazard": "+ hazard weight 5 (signal, yield, crossing)",
    "traffic_student_follow": "+ hazard weight 5 (also follow)",
    "traffic_student_near": "+ follow weight + affordances_near",
    "traffic_student_near_signals": "+ hazard weight 5 (signal, yield, crossing) +"
                                    " affordances_near",
    "traffic_student_near_long": "as the one above, 10 DAgger iterations",
    "traffic_student_closing": "hazard weight 5 (signal, yield, crossing, closing)",
    "traffic_student_hazard20": "hazard weight 20 (signal, yield, crossing)",
    "traffic_student_signal20": "hazard weight 20 (signal only)",
    "traffic_student_line": "the shipped arm's recipe on the driving line"
                            " (route.path_line driving)",
    "traffic_student_line_taper": "as the one above, the driver's inside shift tapered",
    "traffic_student_std": "the recipe with standardised inputs (shipped)",
    "traffic_student_stop": "as the one above, taught a stop 2 m farther back, approached"
                            " slowly",
    "traffic_student_std_shield": "the shipped one with the emergency-brake shield",
    "traffic_student_stop_shield": "the stop one with the emergency-brake shield",
    "traffic_student_std_yield": "the shipped one with the shield's brake_yield rules",
    "traffic_student_path": "the std recipe with the path_obstacle extra",
    "traffic_student_path_shield": "that one with the shield's brake_path rules",
    "traffic_student_path_hold": "that one with the shield's brake_hold rules (no creeping"
                                 " while standing)",
}


def cell_text(arm: str, town: str) -> str:
    cells = [ROOT / f"results/{arm}/cells/{town}_{level}.json" for level in LEVELS]
    if not all(c.is_file() for c in cells):
        return "-"
    loaded = [json.loads(c.read_text()) for c in cells]
    km = sum(c["km"] for c in loaded)
    collisions = sum(c["collisions_per_km"] * c["km"] for c in loaded) / km
    reds = sum(c["red_lights_per_km"] * c["km"] for c in loaded) / km
    success = " / ".join(f"{100 * c['success_rate']:.0f}" for c in loaded)
    return f"{success} %; {collisions:.2f} coll, {reds:.2f} red per km"


def main() -> None:
    lines = ["Success empty / regular / dense (20 episodes per cell, seeds 1000-1019), then"
             " collisions and red lights per km over the three cells.", "",
             "| arm | what changed | " + " | ".join(TOWNS) + " |",
             "|---|---|" + "---|" * len(TOWNS)]
    for arm in (*ARMS, *AFTER_CHOICE, *LINE, *LATER):
        if not (ROOT / f"results/{arm}/cells").is_dir():
            continue
        after = " (after the choice)" if arm in AFTER_CHOICE else \
            " (driving line)" if arm in LINE else " (later)" if arm in LATER else ""
        lines.append(f"| `{arm}`{after} | {WHAT[arm]} | "
                     + " | ".join(cell_text(arm, t) for t in TOWNS) + " |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "arms.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
