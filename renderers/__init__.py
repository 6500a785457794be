"""Renderers: procedural mockups, the Mitsuba 3 stereo renderer, the sensor model, sequence I/O."""
