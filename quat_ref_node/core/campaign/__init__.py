"""
Monte Carlo campaigns: the campaign file's model, run keys, one run's computation, summaries.

The engines that run them and the store of their results are in :mod:`quat_ref_node.runner`.
"""
