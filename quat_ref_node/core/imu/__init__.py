"""
The measured IMU: its error model, the one stream of measured ticks, and Allan variance.

:mod:`.datasheet_units` converts datasheet figures to SI units; :mod:`.error_terms` validates
the error terms, :mod:`.sensor_specs` lists each sensor's and :mod:`.presets` holds the presets;
:mod:`.error_stages` applies them, stage by stage; :mod:`.draws` gives the counter-based random
draws keyed by seed, stream and tick; :mod:`.error_model` joins them into the per-tick pipeline
and its description; :mod:`.allan_variance` is the error model's closed-form Allan variance.
scipy is loaded only when errors are on.
"""
