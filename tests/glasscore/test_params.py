"""The settings tree: presets, overrides and the round trip through windows.json."""

from __future__ import annotations

import json

import pytest

from glasscore.errors import ParameterError
from glasscore.params import Method, from_dict, get_preset, preset_names, to_dict, with_overrides


@pytest.mark.parametrize("name", preset_names())
def test_params_echoed_in_windows_json_rebuild_the_preset(name):
    p = get_preset(name)
    assert from_dict(json.loads(json.dumps(to_dict(p)))) == p


def test_thesis_values_of_section_5_3():
    p = get_preset("thesis")
    assert (p.projection.deg_per_px, p.clahe.clip_limit, p.clahe.tile_grid) == (0.1, 3.0, 8)
    assert (p.canny.low, p.canny.high, p.contours.angle_margin_deg) == (0.0, 20.0, 30.0)
    assert (p.dbscan.eps_m, p.dbscan.min_samples) == (0.5, 1000)
    assert (p.score.w_linearity, p.score.w_planarity, p.score.w_verticality,
            p.score.w_sphericity, p.score.w_curvature) == (0.3, 0.3, 0.2, 0.1, 0.1)
    assert p.pipeline.method is Method.CONTOURS
    wide = get_preset("thesis-wide-closing")
    assert (wide.closing.shape.value, wide.closing.size_px) == ("square", 13)


def test_overrides_convert_and_validate():
    p = with_overrides(get_preset("thesis"), {"closing.shape": "SQUARE", "dbscan.min_samples": "5"})
    assert p.closing.shape.value == "square" and p.dbscan.min_samples == 5
    with pytest.raises(ParameterError, match="odd number"):
        with_overrides(p, {"closing.size_px": "4"})
    with pytest.raises(ParameterError, match="one of plus, square"):
        with_overrides(p, {"closing.shape": "round"})


@pytest.mark.parametrize("preset", ["thesis", "thesis-wide-closing"])
def test_thesis_8bit_mapping_keeps_range_noise_dark_and_holes_bright(preset):
    """§4.2.2 / §4.2.5 / §5.4.2: a facade's variance stays dark, a hole's is the signal.
    Centimetre range noise (sigma 1.5 cm) must be level 0; a hole's mixed bin (a 2 m
    spread) must stand well clear of it."""
    import numpy as np

    from glasscore.images import to_uint8

    img = np.array([[0.015 ** 2, 0.03 ** 2, 4.0, 100.0]])
    out = to_uint8(img, params=get_preset(preset).image)
    assert out[0, 0] == 0 and out[0, 1] == 0
    assert out[0, 2] > 50 and out[0, 3] == 255
