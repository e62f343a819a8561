"""
The measured IMU: its error model, the one stream of measured ticks, and Allan variance.

:mod:`.datasheet_units` converts datasheet figures to SI units; :mod:`.error_terms` validates
the error terms, :mod:`.sensor_specs` lists each sensor's and :mod:`.presets` holds the presets;
:mod:`.temperature` is the temperature profile and its coefficients (docs/temperature.md);
:mod:`.realised_constants` draws a seed's constants; :mod:`.stage_protocol` is what the stages
share, :mod:`.deterministic_stages`, :mod:`.random_stages` and :mod:`.readout_stages` apply the
terms and :mod:`.stage_registry` names the stages and chains them; :mod:`.draws` gives the
counter-based random draws keyed by seed, stream and tick; :mod:`.error_model` joins them into
the per-tick pipeline and its description, the public entry point; :mod:`.allan_variance` is
the error model's closed-form Allan variance; :mod:`.clock` is the sensor's own clock, the
true instants of its samples, :mod:`.stamps` the driver's stamps of them, and :mod:`.delivery`
what the driver hands over of them (drops, duplicates, FIFO bursts; docs/timing.md), and
:mod:`.faults` the sensor's faults (stuck, bias steps, saturation, dead axes, spikes);
:mod:`.front_end` the frequency responses of a band-limited front end and the steady-state
filtering of a series, :mod:`.front_end_output` each sensor's front end and its exact output,
the stream's first stage (docs/front_end.md). scipy is loaded only when errors are on.
"""
