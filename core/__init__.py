"""The shared base: what several applications use, importing nothing else of ours.

Geodesy, the MAVLink adapter (`core.mavlink`), the mission model, files and checks
(`core.mission`), the Zenoh bus and its schemas, signing, and the one error tree.
See docs/ARCHITECTURE.md for the floors and what may import what.
"""
