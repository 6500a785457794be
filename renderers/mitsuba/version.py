"""The renderer's version, part of every sequence's cache key: a module of its own, so that the
cache check reads it without importing the scene code (``renderers.mitsuba.scene`` and its
textures, which import scipy.spatial: 0.28 s, ``python -X importtime``). In ``proxbench run`` the
pipeline's motion stage imports scipy.spatial on its first frame anyway, so there the check is
only cheaper by the scene modules themselves."""

RENDERER_VERSION = "mitsuba-1"
