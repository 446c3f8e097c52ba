"""Build, verify and measure the bundled SUMO towns in ``urbandrive/sumo_nets/``.

    python scripts/towns                  # rebuild all nets + verify
    python scripts/towns --verify         # only verify the committed nets
    python scripts/towns plain            # rewrite the curvy / arterial plain XML
    python scripts/towns stats            # measure sumo_nets/*.net.xml -> stats.json
    python scripts/towns stats NET ...    # just print the stats of other nets

(``build [--verify]`` is the same as no subcommand.)  Building needs a source
checkout: it also rebuilds the test fixtures in ``tests/fixtures``.

Sources
  grid      the netgenerate command in recipes.GRID_RAW (plain output)
  curvy     sumo_nets/curvy.nod.xml + curvy.edg.xml
  arterial  sumo_nets/arterial.nod.xml + .edg.xml + .typ.xml
  organic   the netgenerate command in recipes.ORGANIC_RAW (plain output); its
            dead-end branches (everything outside the 2-core of the street
            graph, computed with sumolib) are dropped
  tests/fixtures/tiny, tests/fixtures/sidewalk_only: .nod.xml + .edg.xml

Every drivable town (not sidewalk_only) is then built by
urbandrive.netbuild.town.build_town(): its plain XML goes through
shape_junctions() (bends rounded into arcs, a radius per junction, see
urbandrive.netbuild.junctions) into .build/, netconvert runs (recipes.GRID /
CURVY / ARTERIAL / ORGANIC / TINY), junctions whose tightest internal lane is
below TARGET_RADIUS are grown and the net rebuilt, and a last run with a
connection file (contPos 0) builds every turn as one internal lane.

The curvy / arterial plain XML is itself written by the plain module (``plain``,
only needed when a design changes).  Everything is deterministic (fixed seed,
no randomness elsewhere); the timestamp netconvert / netgenerate put in the
header comment is removed so that a rebuild produces byte-identical files.

Verification (also run with --verify): no traffic lights, every drivable lane
allows passenger, the passenger network is strongly connected without using
U-turns, every path through a junction that a car may take turns with a
radius of at least MIN_RADIUS (urbandrive.netbuild.analysis.junction_radii:
arc length / heading change over 2 m windows), `sumo -n NET --end 1` runs
cleanly, and libsumo can insert a passenger car on random edges and route it
to other random edges.

Modules: paths (where the nets and fixtures live), recipes (the netgenerate /
netconvert command lines), build (the bundled towns in order), verify, plain
(the hand-designed towns) and stats (stats.json).  The net-building machinery
they use is the library package urbandrive.netbuild: binaries (the SUMO
binaries, looked up when first used, and run()), junctions (junction
geometry), analysis (measurements) and town (build_town, dead_end_edges).
"""
