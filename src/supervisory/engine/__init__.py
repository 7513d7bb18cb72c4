"""Engines: the hybrid loop (flows, guard detection, root location, switches), one per backend."""
