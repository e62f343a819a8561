"""
What the body does, exactly: rotation models, navigation-grade motion, the ticks they emit.

:mod:`.models` holds the rotation models (three-frequency, coning, precession) with their
parameter rows; :mod:`.navigation` puts the Earth rate, a translation, a lever arm, a mounting
and a magnetic field around any of them; :mod:`.translation` holds the translation presets;
:mod:`.vibration` turns any model by an angular vibration, exactly; :mod:`.ticks` computes
what each tick holds, block by block; :mod:`.description` is the latched description from
which any subscriber regenerates the truth.
"""
