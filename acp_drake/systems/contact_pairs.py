"""Finds the hydroelastic contact between two sets of geometries in the plant's results."""

from __future__ import annotations

from collections.abc import Collection

from pydrake.geometry import ContactSurface, GeometryId
from pydrake.multibody.plant import ContactResults


def contact_surface_between(results: ContactResults, geometries_a: Collection[GeometryId],
                            geometries_b: Collection[GeometryId]) -> ContactSurface | None:
    """The first hydroelastic contact surface between a geometry of `geometries_a` and one of
    `geometries_b`, or None where they do not touch: contact itself, not a sensor's force,
    which a tool's own inertia and ringing also produce in free air."""
    a, b = set(geometries_a), set(geometries_b)
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        pair = {surface.id_M(), surface.id_N()}
        if pair & a and pair & b:
            return surface
    return None
