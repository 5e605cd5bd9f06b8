"""Bilinear interpolation of a gray image (models/image_line_fit.py): exact on an affine image, the pixel values at
pixel centres, clamped to the image at its borders."""
import numpy as np
import pytest

from legvision.models.image_line_fit import bilinear, cone_grid


def _affine_image(h=7, w=9):
    rows, cols = np.mgrid[0:h, 0:w]
    return 3.0 + 2.0 * cols + 5.0 * rows  # gray = 3 + 2 col + 5 row


def test_bilinear_interpolation_reproduces_an_affine_image_at_sub_pixel_points():
    gray = _affine_image()
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 7.9, 50)  # col, inside [0, w - 1)
    y = rng.uniform(0.0, 5.9, 50)  # row
    np.testing.assert_allclose(bilinear(gray, x, y), 3.0 + 2.0 * x + 5.0 * y, rtol=0, atol=1e-12)


def test_bilinear_interpolation_of_a_single_bright_pixel_is_the_product_of_hat_functions():
    gray = np.zeros((6, 6))
    gray[2, 3] = 1.0  # row 2, col 3
    x = np.array([3.0, 2.5, 3.25, 2.0, 3.0, 4.0])
    y = np.array([2.0, 2.0, 1.5, 2.0, 2.75, 2.0])
    expected = (1 - np.abs(x - 3.0)).clip(0) * (1 - np.abs(y - 2.0)).clip(0)  # bilinear kernel of a unit impulse
    np.testing.assert_allclose(bilinear(gray, x, y), expected, rtol=0, atol=1e-12)


def test_bilinear_interpolation_is_clamped_to_the_image():
    gray = _affine_image()
    h, w = gray.shape
    # Beyond the last column / row: the value at (nearly) the border, no index error.
    np.testing.assert_allclose(bilinear(gray, np.array([w - 1.0, w + 3.0, -2.0]), np.array([1.0, 2.0, h + 1.0])),
                               3.0 + 2.0 * np.array([w - 1.001, w - 1.001, 0.0]) + 5.0 * np.array([1.0, 2.0, h - 1.001]),
                               atol=1e-12)


@pytest.mark.parametrize("centre", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.95, 0.3, 0.1], [0.2, -0.3, 0.9]])
def test_cone_grid_is_a_set_of_unit_vectors_within_the_cone_including_its_centre(centre):
    # Any centre, the x axis itself included (where x cannot be the helper vector of the tangent basis).
    c = np.asarray(centre) / np.linalg.norm(centre)
    cone, step = np.deg2rad(3.0), np.deg2rad(1.0)
    grid = cone_grid(np.asarray(centre), cone, step)
    assert np.isfinite(grid).all()
    np.testing.assert_allclose(np.linalg.norm(grid, axis=1), 1.0)
    angles = np.arccos(np.clip(grid @ c, -1.0, 1.0))
    assert angles.max() <= np.arctan(np.sqrt(2) * np.tan(cone)) + 1e-12
    assert angles.min() < 1e-7  # the centre is in the grid
    # Gnomonic grid: (2 k + 1)^2 points with a^2 + b^2 <= cone^2, k = cone / step: 29 for k = 3.
    assert len(grid) == sum(1 for a in range(-3, 4) for b in range(-3, 4) if a * a + b * b <= 9)
