"""Mitsuba BSDFs for the mockups' material labels (see renderers.assets.mockups.MATERIALS)."""

from __future__ import annotations

from renderers.mitsuba.textures import crinkle_normal_map, solar_cell_albedo

# UV tile size per material, metres of surface per texture repeat
TILE_M = {"mli_gold": 0.5, "mli_silver": 0.5, "solar_cell": 0.16}
DEFAULT_TILE_M = 1.0


def _bitmap(mi, array) -> dict:
    return {"type": "bitmap", "bitmap": mi.Bitmap(array), "raw": True, "filter_type": "bilinear"}


def _foil(mi, metal: str, seed: int) -> dict:
    """MLI foil: GGX rough conductor under a seeded crinkle normal map."""
    return {
        "type": "normalmap",
        "normalmap": _bitmap(mi, crinkle_normal_map(seed)),
        "bsdf": {"type": "roughconductor", "material": metal, "distribution": "ggx", "alpha": 0.05},
    }


def bsdf_for(mi, material: str, texture_seed: int) -> dict:
    """A two-sided BSDF dict for a material label."""
    if material == "mli_gold":
        inner = _foil(mi, "Au", texture_seed)
    elif material == "mli_silver":
        inner = _foil(mi, "Ag", texture_seed + 1)
    elif material == "beta_cloth":
        inner = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.78, 0.78, 0.75]}}
    elif material == "solar_cell":
        inner = {
            "type": "roughplastic",
            "distribution": "ggx",
            "alpha": 0.04,
            "int_ior": 1.5,
            "diffuse_reflectance": _bitmap(mi, solar_cell_albedo()),
        }
    elif material == "aluminium":
        inner = {"type": "roughconductor", "material": "Al", "distribution": "ggx", "alpha": 0.25}
    elif material == "target_plate":
        inner = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.03, 0.03, 0.03]}}
    elif material == "target_dot":
        inner = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.9, 0.9, 0.9]}}
    else:
        raise ValueError(f"no BSDF for material '{material}'")
    return {"type": "twosided", "bsdf": inner}
