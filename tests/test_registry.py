import pytest

from harness.core.registry import Registry, UnknownNameError


def test_unknown_name_lists_known():
    reg: Registry[int] = Registry("widget")
    reg.register("b")(2)
    reg.register("a")(1)
    assert reg.get("a") == 1 and reg.names() == ["a", "b"]
    with pytest.raises(UnknownNameError) as e:
        reg.get("zzz")
    assert str(e.value) == "unknown widget 'zzz' (known: a, b)"
    with pytest.raises(ValueError):
        reg.register("a")(3)
