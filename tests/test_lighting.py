"""The committed models render well in any tool: shadows on (MuJoCo's default elsewhere) or off
(the project's videos), the top camera shows the table's checker, not a white sheet."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[1] / "models"


def table_pixels(model: mujoco.MjModel, shadows: bool, width: int = 480, height: int = 360) -> np.ndarray:
    """RGB of the pixels where the top camera sees the table, at the ``home`` keyframe."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera="top")
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        image = renderer.render()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera="top")
        seg = renderer.render()
    mask = (seg[..., 0] == model.geom("table").id) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
    assert mask.mean() > 0.3, "the top camera must see the table"
    return image[mask].astype(float)


def saturated_fraction(pixels: np.ndarray) -> float:
    return float(np.mean(np.all(pixels >= 254, axis=-1)))


@pytest.mark.parametrize("name", ["cable3.xml", "cable5.xml"])
def test_top_camera_is_not_blown_out_with_shadows(name):
    model = mujoco.MjModel.from_xml_path(str(MODELS / name))
    lit, unlit = table_pixels(model, shadows=True), table_pixels(model, shadows=False)
    assert saturated_fraction(lit) <= 0.01 and saturated_fraction(unlit) <= 0.01
    # the checker stays visible (two shades, not one) and shadows change the picture only a little
    # (a light off the vertical would show shadow-map acne on the flat table)
    assert 150 < lit.mean() < 240 and np.std(lit.mean(axis=1)) > 3
    assert np.mean(np.abs(lit - unlit)) < 8
