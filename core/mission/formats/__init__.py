"""Mission file formats: QGC WPL 110 (`qgc_wpl`), QGroundControl .plan (`qgc_plan`), CSV.

Each module has `parse(text, *, path) -> Mission` and `write(mission, *, path) -> str`.
Use them through `core.mission.files`, which detects the format and checks the limits.
"""
