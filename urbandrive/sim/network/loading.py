"""Find and load a SUMO network once: a bundled town, a shipped real city or a file,
read with :mod:`urbandrive.sim.netfile` (a streaming XML reader that keeps what
sumolib's ``readNet`` would give us) and checked for a drivable loop."""

from __future__ import annotations

import functools
import gzip
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path
from xml.parsers import expat

import networkx as nx

from urbandrive.errors import NetworkError
from urbandrive.io import file_sha256
from urbandrive.results import results_path
from urbandrive.sim.netfile import NetFile, read_net_file
from urbandrive.sim.network.model import Network
from urbandrive.sim.network.records import (
    connections,
    crossing_links,
    drivable_lanes,
    junction_shapes,
    lanes_by_edge,
    opposite_edges,
    pedestrian_lanes,
)

# the bundled towns: package data, a real folder in a source checkout and in an installed wheel
BUNDLED_NETS_DIR = Path(str(resources.files("urbandrive") / "sumo_nets"))
REAL_NETS_DIR = BUNDLED_NETS_DIR / "real"  # published real-city nets (EPL-2.0)


def resolve_net_path(net: str | Path) -> Path:
    """A bundled town name (``"grid"``), a shipped real city's name (``"wildau"``) or a
    file path -> an existing file path."""
    text = str(net)
    candidate = results_path(Path(text).expanduser())  # an archive's old docs/ path too
    if not candidate.suffix and "/" not in text and "\\" not in text:
        candidate = BUNDLED_NETS_DIR / f"{text}.net.xml"
        for real in (REAL_NETS_DIR / f"{text}.net.xml", REAL_NETS_DIR / f"{text}.net.xml.gz"):
            if not candidate.is_file() and real.is_file():
                candidate = real
    if not candidate.is_file():
        raise FileNotFoundError(
            f"SUMO network not found: '{text}'. Give a path to a .net.xml or .net.xml.gz file,"
            f" a bundled town name ({', '.join(bundled_towns()) or 'none found'}) or a real"
            f" city's ({', '.join(real_cities()) or 'none found'}).")
    return candidate.resolve()


def bundled_towns() -> list[str]:
    """Names of the towns shipped in ``urbandrive/sumo_nets/``."""
    return sorted(p.name[: -len(".net.xml")] for p in BUNDLED_NETS_DIR.glob("*.net.xml"))


def real_cities() -> list[str]:
    """Names of the published real-city nets shipped in ``urbandrive/sumo_nets/real/``."""
    return sorted(p.name.split(".net.xml")[0] for p in REAL_NETS_DIR.glob("*.net.xml*"))


def load_network(net: str | Path, vclass: str = "passenger") -> Network:
    """Load (once per process, cached by content hash) a net for vehicles of ``vclass``."""
    path = resolve_net_path(net)
    return _load_cached(path, file_sha256(path), vclass)


@functools.lru_cache(maxsize=8)
def _load_cached(path: Path, sha256: str, vclass: str) -> Network:
    root = _check_is_net_file(path)
    try:
        net = read_net_file(path)
    except (expat.ExpatError, OSError, EOFError, KeyError, ValueError, IndexError) as exc:
        raise NetworkError(f"could not read SUMO network {path}: {type(exc).__name__} {exc}."
                           " Is the file complete? Rebuild it with netconvert.") from None
    return _build_network(net, path, sha256, vclass,
                          lefthand=root.get("lefthand", "false").lower() == "true")


def _check_is_net_file(path: Path) -> dict[str, str]:
    """The root ``<net>`` element's attributes; NetworkError if the root is not ``<net>``."""
    if path.stat().st_size == 0:
        raise NetworkError(f"{path} is empty; pass a .net.xml built by netconvert.")
    opener = gzip.open if _is_gzip(path) else open
    try:
        with opener(path, "rb") as handle:
            for _event, element in ET.iterparse(handle, events=("start",)):
                if element.tag != "net":
                    raise NetworkError(
                        f"{path} is not a SUMO network: its root element is <{element.tag}>,"
                        " not <net>. Pass a .net.xml built by netconvert or netgenerate.")
                return dict(element.attrib)
    except (ET.ParseError, OSError, EOFError) as exc:
        raise NetworkError(f"{path} is not a readable SUMO network ({exc}). Pass a complete"
                           " .net.xml or .net.xml.gz built by netconvert.") from None
    raise NetworkError(f"{path} is empty; pass a .net.xml built by netconvert.")


def _is_gzip(path: Path) -> bool:
    with path.open("rb") as handle:
        return handle.read(2) == b"\x1f\x8b"


def _build_network(net: NetFile, path: Path, sha256: str, vclass: str,
                   lefthand: bool) -> Network:
    lanes = drivable_lanes(net, vclass)
    if not any(not lane.internal for lane in lanes.values()):
        raise NetworkError(
            f"{path} has no lane that vClass '{vclass}' may use, so the ego cannot drive there."
            " Use a net with road lanes (e.g. netconvert --keep-edges.by-vclass passenger).")
    edge_lanes = lanes_by_edge(lanes)
    xmin, ymin, xmax, ymax = net.boundary
    outgoing, junction_links = connections(net, lanes)
    network = Network(
        path=path, sha256=sha256, vclass=vclass, lanes=lanes,
        outgoing=outgoing, junction_links=junction_links, crossing_links=crossing_links(net),
        bounds=(float(xmin), float(ymin), float(xmax), float(ymax)),
        junction_shapes=junction_shapes(net),
        sidewalks=pedestrian_lanes(net, function="normal"),
        crossings=pedestrian_lanes(net, function="crossing"),
        edge_lanes=edge_lanes,
        opposite_edge=opposite_edges(net, edge_lanes),
        lefthand=lefthand,
    )
    components = strongly_connected_lanes(network)
    network.component_sizes = [len(part) for part in components]
    network.spawn_lanes = sorted(components[0] - network.dead_end_lanes
                                 - _turnaround_only_lanes(network))
    _check_has_loop(network, components[0])
    return network


def _turnaround_only_lanes(network: Network) -> set[str]:
    """Lanes whose only moves are turnarounds (a U-turn lane beside lanes that go on): an
    episode does not start there, where a car must change lanes before the junction."""
    return {lane_id for lane_id, moves in network.outgoing.items()
            if moves and all(move.turns_back for move in moves)}


def _check_has_loop(network: Network, part: set[str]) -> None:
    """Refuse a net where no drivable loop exists, turnarounds left out (a car does not
    fit one): every episode would end at a dead end."""
    graph = _lane_graph(network, network.onward).subgraph(part)
    loops = nx.strongly_connected_components(graph)
    has_cycle = any(len({network.lanes[i].edge_id for i in loop}) > 1
                    or any(graph.has_edge(i, i) for i in loop) for loop in loops)
    if network.spawn_lanes and has_cycle:
        return
    raise NetworkError(
        f"{network.path} has no loop of drivable lanes without a turnaround (its largest"
        f" strongly connected part has {len(part)} lanes), so every episode would end at a"
        " dead end. Use a net whose roads connect back (check it with: python -m"
        " urbandrive.nets check PATH).")


def strongly_connected_lanes(network: Network) -> list[set[str]]:
    """Normal drivable lanes grouped into strongly connected parts, largest first. A car
    can reach every lane of its part from every other: along connections through
    junctions, and by changing lanes within an edge."""
    graph = _lane_graph(network, lambda lane_id: network.outgoing[lane_id])
    parts = sorted(nx.strongly_connected_components(graph), key=lambda part: (-len(part),
                                                                              min(part)))
    return [set(part) for part in parts]


def _lane_graph(network: Network, moves_of) -> nx.DiGraph:
    """Normal drivable lanes, linked by the moves ``moves_of(lane_id)`` gives and by lane
    changes within an edge."""
    graph = nx.DiGraph()
    graph.add_nodes_from(network.outgoing)
    for lane_id in network.outgoing:
        graph.add_edges_from((lane_id, move.to_lane) for move in moves_of(lane_id))
    for lane_ids in network.edge_lanes.values():
        for right, left in zip(lane_ids, lane_ids[1:], strict=False):
            graph.add_edges_from([(right, left), (left, right)])
    return graph
