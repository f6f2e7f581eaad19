"""Every library scene compiles with the humanoid, and every anchor can be walked up to."""

import numpy as np
import pytest
from scipy import ndimage

from hsi_sim.scene import load_scene
from hsi_sim.scene.loader import library_manifest

#: how far (m) the pelvis may stand from an anchor to use it (the sit/lie anchors lie over the
#: seat or bed, so the last step is an approach from the free floor beside it)
REACH = {"sit": 0.9, "lie": 1.3, "grasp": 0.9, "place": 0.75}
NAMES = [e["name"] for e in library_manifest()]


def test_library_is_there():
    assert len(NAMES) >= 12


@pytest.mark.parametrize("name", NAMES)
def test_scene_compiles_with_humanoid_and_anchors_are_reachable(name):
    scene = load_scene(name)
    assert scene.model.nq >= scene.humanoid.nq
    assert len(scene.welds) == 2 * len(scene.index.dynamic_objects)
    nav = scene.walkable()
    labels, count = ndimage.label(nav.walkable, structure=np.ones((3, 3)))
    assert count >= 1
    main = np.argmax(np.bincount(labels.ravel())[1:]) + 1
    free = np.argwhere(labels == main)
    free_xy = nav.to_xy(free)
    unreachable = []
    for anchor in scene.index.anchors:
        xy = anchor.pos[:2]
        if anchor.kind == "place":  # distance to the surface rectangle
            d = np.abs(free_xy - xy) - anchor.size[:2].max()
            dist = np.linalg.norm(np.maximum(d, 0.0), axis=1).min()
        else:
            dist = np.linalg.norm(free_xy - xy, axis=1).min()
        if dist > REACH[anchor.kind]:
            unreachable.append(f"{anchor.name} ({dist:.2f} m)")
    assert not unreachable, f"{name}: anchors out of reach: {unreachable}"
