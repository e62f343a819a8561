"""
Estimators to judge against the truth: strapdown attitude algorithms, velocity and position.

:mod:`.attitude` holds the coning and Taylor attitude updates and their bench; :mod:`.strapdown`
the velocity and position algorithms in an Earth-fixed ENU frame; :mod:`.filtered_coning` the
closed-form drift of an attitude algorithm under coning through a band-limited gyro;
:mod:`.sculling_drift` that of a velocity algorithm under sculling through band-limited
sensors.
"""
