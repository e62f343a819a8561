"""
The exact arithmetic the models stand on, and the package's conventions.

:mod:`.rotation` states the quaternion conventions once (order, Hamilton product,
body→reference, body-frame rates); :mod:`.trig_series` is the exact algebra of finite
trigonometric series from which rates, increments and forces are derived; :mod:`.phase` forms
phases in double-double arithmetic; :mod:`.timebase` keeps time as integer nanoseconds and tick
indices, with the package's one conversion from nanoseconds to seconds.
"""
