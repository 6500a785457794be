"""The renderer's version, part of every sequence's cache key: a module of its own, so that a run
on a cached sequence reads it without importing the scene code (its textures import scipy.spatial:
0.26 s of ``make demo``'s start, ``python -X importtime``)."""

RENDERER_VERSION = "mitsuba-1"
