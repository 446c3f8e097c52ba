"""The netgenerate / netconvert command lines of every town.

Each command starts with the name of the SUMO binary it runs
(urbandrive.netbuild.binaries.run() looks it up) and runs with cwd = the
output directory, relative paths only, so the configuration echoed into the
net header is machine independent.  The final netconvert runs read
.build/<town>.nod.xml / .edg.xml, which shape_junctions() (in
urbandrive.netbuild.junctions) writes from the sources, and (last run only)
the .build/<town>.con.xml that no_internal_junctions() writes.
"""

from __future__ import annotations

# Options shared by every town: no guessed traffic lights, turnarounds only where a
# road really ends (none of our towns has a dead end, so: no U-turn links).
# Internal junction links are kept (netconvert default).
NO_TLS = ["--tls.guess", "false", "--no-turnarounds.except-deadend"]
# Junction geometry (see urbandrive.netbuild.junctions): smoother internal lanes
# (points per internal lane, default 5) and rounder junction corners (default 5).
GEOMETRY = ["--junctions.internal-link-detail", "16", "--junctions.corner-detail", "10"]

# fmt: off
GRID_RAW = [  # cwd urbandrive/sumo_nets
    "netgenerate", "--grid",
    "--grid.number", "5", "--grid.length", "120",      # 5x5 junctions, 120 m blocks
    "--default.lanenumber", "1", "--default.speed", "13.89",
    "--default.junctions.type", "priority",
    *NO_TLS, "--seed", "42",
    "--plain-output-prefix", ".build/grid_raw",         # .nod.xml/.edg.xml for netconvert
    "-o", ".build/grid_raw.net.xml",
]
GRID = [
    "netconvert", "-n", ".build/grid.nod.xml", "-e", ".build/grid.edg.xml",
    *NO_TLS, *GEOMETRY,
    "-o", "grid.net.xml",
]
# lights: the grid with fixed-time traffic lights (netconvert's static programs, 90 s
# cycles) at its nine four-way junctions; its T-junctions and corners stay priority
LIGHTS_JUNCTIONS = [f"{column}{row}" for column in "BCD" for row in "123"]
LIGHTS = [
    "netconvert", "-n", ".build/lights.nod.xml", "-e", ".build/lights.edg.xml",
    *NO_TLS, "--tls.set", ",".join(LIGHTS_JUNCTIONS), *GEOMETRY,
    "-o", "lights.net.xml",
]

CURVY = [
    "netconvert", "-n", ".build/curvy.nod.xml", "-e", ".build/curvy.edg.xml",
    "--roundabouts.guess",                              # (also declared in curvy.edg.xml)
    *NO_TLS, *GEOMETRY,
    "-o", "curvy.net.xml",
]

ARTERIAL = [
    "netconvert", "-n", ".build/arterial.nod.xml", "-e", ".build/arterial.edg.xml",
    "-t", "arterial.typ.xml",
    "--sidewalks.guess", "--crossings.guess",           # sidewalk lanes + crossings + walkingareas
    *NO_TLS, *GEOMETRY,
    "-o", "arterial.net.xml",
]

ORGANIC_RAW = [
    "netgenerate", "--rand", "--seed", "7",
    "--rand.iterations", "90", "--rand.min-distance", "50", "--rand.max-distance", "120",
    "--rand.min-angle", "60",
    "--rand.neighbor-dist1", "0", "--rand.neighbor-dist2", "0", "--rand.neighbor-dist3", "3",
    "--rand.neighbor-dist4", "6", "--rand.neighbor-dist5", "0", "--rand.neighbor-dist6", "0",
    "--default.lanenumber", "1", "--default.speed", "11.11",
    "--default.junctions.type", "priority",
    *NO_TLS,
    "--plain-output-prefix", ".build/organic_raw",       # .nod.xml/.edg.xml for the second pass
    "-o", ".build/organic_raw.net.xml",                 # only analysed (dead ends)
]
ORGANIC = [  # rebuilt from the plain output, dead-end branches dropped by shape_junctions
    "netconvert", "-n", ".build/organic.nod.xml", "-e", ".build/organic.edg.xml",
    "--remove-edges.isolated",
    *NO_TLS, *GEOMETRY,
    "-o", "organic.net.xml",
]

TINY = [  # cwd tests/fixtures
    "netconvert", "-n", ".build/tiny.nod.xml", "-e", ".build/tiny.edg.xml",
    *NO_TLS, *GEOMETRY,
    "-o", "tiny.net.xml",
]

SIDEWALK_ONLY = [  # cwd tests/fixtures
    "netconvert", "-n", "sidewalk_only.nod.xml", "-e", "sidewalk_only.edg.xml",
    "--tls.guess", "false",
    "-o", "sidewalk_only.net.xml",
]

# fmt: on
