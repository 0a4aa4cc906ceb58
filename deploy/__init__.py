"""Run-time data shipped in the wheel: zenoh JSON5 configs, scenes, camera files and pose configs.

Read it through :mod:`doanet.common.resources`, never through paths relative to the source tree.
"""
