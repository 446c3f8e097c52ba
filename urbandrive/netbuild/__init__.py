"""Turn plain SUMO XML (nodes + edges) into drivable, car-sized nets.

netconvert alone gives a 90 degree bend a ~1.5 m kink and every junction the
same small radius, so cars cannot take the turns.  This package reshapes the
plain XML first and rebuilds until every turn is car-sized:

    binaries   the SUMO binaries (looked up when first used) and run(), which
               runs netgenerate / netconvert and makes their output reproducible
    junctions  junction geometry: bends rounded into arcs, a radius per
               junction (shape_junctions), junctions grown until their tightest
               internal lane reaches TARGET_RADIUS (grow_junctions), every turn
               one internal lane (no_internal_junctions)
    analysis   sumolib-based measurements: the passenger graph, strong
               connectivity, the turning radius of every path through a junction
    town       build_town(): shape, netconvert, grow, rebuild; dead_end_edges()

Used by ``urbandrive.netgen`` (procedural towns) and by the towns script outside
the package (``scripts/towns``, which rebuilds the bundled towns in
``urbandrive/sumo_nets/``); it imports nothing from outside the package.
Nothing prints unless asked (``show=True``); failures raise NetBuildError.
"""
