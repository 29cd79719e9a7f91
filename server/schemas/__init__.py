"""Request and response bodies of the HTTP API (CONTRACT §4), one module per resource, with units in every
description.

Statuses are the enums of :mod:`core.states`; the genome is :class:`search_space.genome.Genome`;
what every body shares is in :mod:`server.schemas.common`.
"""
