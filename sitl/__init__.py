"""The SITL harness: starts the simulator, the companion and the recorder, flies, stops them.

It sits above every application and is the only package that runs them all. From Python
(docs/SITL.md, "From Python"): `sitl.api` starts a ``quad-sitl run``, flies it and reads
its summary; `sitl.closed_loop` steps the simulator and the companion together in one
process, with the scenarios of `sitl.control_scenarios` and the data sets of
`sitl.flights` built on it.
"""
