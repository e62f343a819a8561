"""
How an estimate is scored against the exact truth: errors, alignment, statistics, NEES.

:mod:`.attitude_errors` holds the attitude error, its tilt and yaw split and the alignment;
:mod:`.error_statistics` the running statistics that merge; :mod:`.translation_errors` the
position and velocity errors; :mod:`.consistency` the NEES and its chi-square intervals;
:mod:`.truth` the scored frame and the truth functions; :mod:`.tracker` the error tracker that
validates, scores and summarizes a stream of estimates; :mod:`.feed` the estimate feed, both
evaluators' path into a tracker; :mod:`.timing_analysis` the timing of a delivered IMU stream
read back (stamp and clock fits, counts, rate checks); :mod:`.lag` the estimate's own time
offset against the truth.
"""
