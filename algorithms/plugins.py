"""Components from other packages: the ``proxbench.components`` entry-point group.

A package of your own declares, in its ``pyproject.toml``::

    [project.entry-points."proxbench.components"]
    my_matcher = "my_package.stereo"

and ``my_package/stereo.py`` registers as the built-ins do (``@STEREO.register("my_matcher")`` on
a class with a frozen ``Config``, from ``algorithms.base``). Every entry point is imported once,
after the built-in components, when ``algorithms.components`` is first imported; a variant YAML
may then name the component. A plug-in that fails to import is reported (a warning, and in
``proxbench components list``) and skipped: it never breaks the built-in pipeline. A plug-in that
registers a name twice fails like a built-in would.
"""

from __future__ import annotations

import warnings
from importlib.metadata import entry_points

GROUP = "proxbench.components"
LOADED: dict[str, str] = {}  # entry-point name -> module
FAILED: dict[str, str] = {}  # entry-point name -> the error


def load_plugins() -> None:
    for ep in entry_points(group=GROUP):
        if ep.name in LOADED or ep.name in FAILED:
            continue
        try:
            ep.load()
        except Exception as e:  # a user's package: report and go on
            FAILED[ep.name] = f"{type(e).__name__}: {e}"
            warnings.warn(f"proxbench plug-in '{ep.name}' ({ep.value}) failed to load: {e}", stacklevel=2)
            continue
        LOADED[ep.name] = ep.value
