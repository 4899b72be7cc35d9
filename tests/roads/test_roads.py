"""Road PSD conventions."""

import numpy as np
import pytest

import tmdopt
import tmdopt.roads.psd


def test_iso8608_geometric_mean_classes():
    lo_mean_hi = tmdopt.roads.psd.ISO8608_GD0
    for cls, (lo, mean, hi) in lo_mean_hi.items():
        if lo is not None and hi is not None:
            assert mean == pytest.approx(np.sqrt(lo * hi), rel=1e-12)
    assert tmdopt.ISO8608("C", speed=20.0).gd0 == 256e-6
    assert tmdopt.ISO8608("c", speed=20.0, bound="upper").gd0 == 512e-6
    # each class is 4x the previous (a factor 2 in RMS)
    means = [lo_mean_hi[c][1] for c in "ABCDEFGH"]
    np.testing.assert_allclose(np.diff(np.log2(means)), 2.0)


def test_temporal_psd_is_eq12():
    road = tmdopt.ISO8608("D", speed=17.0, waviness=2.3)
    f = np.array([0.3, 1.0, 7.0])
    G = road.gd0 * 0.1**2.3
    np.testing.assert_allclose(road.temporal_psd(f), G * 17.0 ** (2.3 - 1) / f**2.3, rtol=1e-13)
    paper = tmdopt.RoadPSD.from_paper(G, 2.3, 17.0)
    np.testing.assert_allclose(paper.temporal_psd(f), road.temporal_psd(f), rtol=1e-13)


def test_white_velocity_intensity():
    road = tmdopt.ISO8608("C", speed=20.0)
    f = np.array([0.5, 3.0, 40.0])
    vel_psd = (2 * np.pi * f) ** 2 * road.temporal_psd(f)  # one-sided, per Hz
    np.testing.assert_allclose(vel_psd, 4 * np.pi**2 * 256e-6 * 0.01 * 20.0, rtol=1e-13)
    # one-sided flat PSD S per Hz  <=>  intensity q = S / 2
    assert float(road.velocity_intensity) == pytest.approx(float(vel_psd[0]) / 2, rel=1e-13)


@pytest.mark.parametrize("args, match", [(("Z", 20.0), "road_class"), (("C", 0.0), "speed"),
                                         (("C", -3.0), "speed"), (("A", 10.0, 2.0, "lower"), "no lower"),
                                         (("C", 10.0, 2.0, "max"), "bound"), (("C", 10.0, -1.0), "waviness")])
def test_bad_road(args, match):
    with pytest.raises(ValueError, match=match):
        tmdopt.ISO8608(*args)
