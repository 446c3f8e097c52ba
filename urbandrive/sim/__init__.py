"""Simulation backend: the road network, SUMO, and the ego's kinematics."""

PERSON_PREFIX = "ped."  # SUMO persons (pedestrians) have ids "ped.<serial>"


def is_person(object_id: str) -> bool:
    """A nearby object's id names a pedestrian (else a vehicle)."""
    return object_id.startswith(PERSON_PREFIX)
