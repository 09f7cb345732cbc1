"""The centroid ridge baseline: it recovers a smooth function of where the object is."""

import numpy as np

from skillgraph.demos.centroid_baseline import centroid, fit_ridge, monomials


def test_a_quadratic_of_the_centroid_is_recovered_and_a_line_is_not_enough():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0.2, 0.8, size=(40, 2))
    q = np.stack([0.3 + 2 * xy[:, 0] - xy[:, 1] ** 2, np.sin(xy[:, 0] * xy[:, 1])], axis=1)
    test = rng.uniform(0.25, 0.75, size=(10, 2))
    truth = np.stack([0.3 + 2 * test[:, 0] - test[:, 1] ** 2, np.sin(test[:, 0] * test[:, 1])], 1)
    quad = monomials(test, 2) @ fit_ridge(xy, q, 2)
    line = monomials(test, 1) @ fit_ridge(xy, q, 1)
    assert np.abs(quad - truth)[:, 0].max() < 1e-3
    assert np.abs(quad - truth).max() < np.abs(line - truth).max() / 5


def test_the_centroid_is_in_image_fractions():
    region = np.zeros((40, 80))
    region[10:20, 60:70] = 1.0
    assert np.allclose(centroid(region), [64.5 / 80, 14.5 / 40])
