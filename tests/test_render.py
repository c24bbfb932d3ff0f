"""Headless rendering (issue 6): a non-blank PNG with both species' colours and the box."""

import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest

from dem.render import LARGE_COLOR, SMALL_COLOR, render_snapshot


def _scene(n_small=60, n_large=12, seed=0):
    """Small particles in the lower half of a 12 x 4 x 6 box, large ones above, a fixed base."""
    rng = np.random.default_rng(seed)
    lx, ly = 12.0, 4.0
    base = np.c_[rng.uniform(0, lx, 30), rng.uniform(0, ly, 30), np.zeros(30)]
    small = np.c_[rng.uniform(0, lx, n_small), rng.uniform(0, ly, n_small), rng.uniform(1, 3, n_small)]
    large = np.c_[rng.uniform(0, lx, n_large), rng.uniform(0, ly, n_large), rng.uniform(3.5, 5, n_large)]
    positions = np.r_[base, small, large]
    diameters = np.r_[np.ones(30 + n_small), np.full(n_large, 2.0)]
    is_small = np.r_[np.ones(30 + n_small, bool), np.zeros(n_large, bool)]
    fixed = np.r_[np.ones(30, bool), np.zeros(n_small + n_large, bool)]
    return positions, diameters, is_small, (lx, ly, 6.0), fixed


def _share_near(image, rgb, tol=0.16):
    """Share of pixels whose hue is near the colour: normalised RGB within tol (shading-proof)."""
    img = image[..., :3].astype(float)
    norm = img / np.maximum(img.sum(axis=-1, keepdims=True), 1.0)
    target = np.asarray(rgb) / np.sum(rgb)
    lit = img.max(axis=-1) > 40  # not the black outline
    close = np.linalg.norm(norm - target, axis=-1) < tol
    return float(np.mean(close & lit & (img.min(axis=-1) < 200)))  # not the white background


@pytest.mark.parametrize("style", ["spheres", "points"])
def test_headless_png_shows_both_species_and_the_box(tmp_path, style):
    positions, diameters, small, box, fixed = _scene()
    out = tmp_path / "sub" / "snap.png"
    image = render_snapshot(positions, diameters, small, box, 25.0, fixed=fixed, out=out,
                            window_size=(400, 300), style=style, title="t = 5")
    assert image.shape == (300, 400, 3) and image.dtype == np.uint8
    assert out.exists()
    png = (matplotlib.image.imread(out)[..., :3] * 255).round().astype(np.uint8)
    assert png.shape == image.shape
    assert png.std() > 20  # not blank
    assert _share_near(png, LARGE_COLOR) > 0.01, "no orange (large) pixels"
    assert _share_near(png, SMALL_COLOR) > 0.01, "no blue (small) pixels"
    assert np.mean(png.max(axis=-1) < 40) > 0.001, "no dark outline pixels"


def test_large_on_top_in_the_picture(tmp_path):
    """Large particles above the small ones in the box frame are drawn above them."""
    positions, diameters, small, box, fixed = _scene(seed=1)
    image = render_snapshot(positions, diameters, small, box, 0.0, fixed=fixed,
                            window_size=(400, 300), style="points")
    rows = np.arange(image.shape[0])[:, None] * np.ones(image.shape[1])
    img = image.astype(float)
    orange = (img[..., 0] > img[..., 2] + 80)
    blue = (img[..., 2] > img[..., 0] + 80)
    assert rows[orange].mean() < rows[blue].mean()  # image rows count downwards


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"positions": np.zeros((3, 2))}, "positions"),
        ({"diameters": -1.0}, "diameters"),
        ({"small": np.ones(3)}, "small"),
        ({"box": (1.0, 0.0)}, "box"),
        ({"inclination": 95.0}, "inclination"),
        ({"style": "voxels"}, "style"),
        ({"resolution": 2}, "resolution"),
        ({"fixed": np.ones(2, bool)}, "fixed"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(positions=np.zeros((3, 3)), diameters=1.0, small=np.ones(3, bool), box=(5.0, 5.0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        render_snapshot(**args)


def test_import_dem_does_not_import_pyvista():
    code = "import sys, dem, dem.render; print('pyvista' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"
