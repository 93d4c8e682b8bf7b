"""The SITL harness: starts the simulator, the companion and the recorder, flies, stops them.

It sits above every application and is the only package that runs them all.
"""
