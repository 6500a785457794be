"""Mitsuba 3 stereo renderer. Importing this package does not import mitsuba; see ``load_mitsuba``."""
