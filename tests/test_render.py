import numpy as np
import pytest

from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.sampling import random_motion
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4, write_png
from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid


@pytest.fixture(scope="module")
def scene(humanoid):
    model, _ = room_with_humanoid()
    qpos = np.repeat(model.qpos0[None], 12, axis=0)
    qpos[:, scene_qpos_index(model, humanoid, HUMANOID_PREFIX)] = random_motion(humanoid, 12, seed=4)
    return model, qpos


def test_frame_is_not_blank_and_shows_the_humanoid(scene):
    import mujoco

    from hsi_sim.humanoid.mjcf import GEOM_GROUP

    model, qpos = scene
    with TrajectoryRenderer(model, 160, 120, track_body=HUMANOID_PREFIX + "pelvis") as r:
        img = r.frame(qpos[0], snap=True)
        assert img.shape == (120, 160, 3) and img.dtype == np.uint8
        assert img.std() > 10.0, "frame is blank"
        r.renderer.enable_segmentation_rendering()
        r.renderer.update_scene(r.data, camera=r.camera)
        seg = r.renderer.render()
    geoms = seg[..., 0][seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM]
    body_pixels = np.count_nonzero(model.geom_group[geoms] == GEOM_GROUP)
    assert body_pixels > 0.03 * seg.shape[0] * seg.shape[1], "the humanoid fills a visible part of the frame"


def test_shadows_change_the_picture(scene):
    model, qpos = scene
    with TrajectoryRenderer(model, 160, 120, shadows=False) as a, TrajectoryRenderer(model, 160, 120, shadows=True) as b:
        assert np.abs(a.frame(qpos[0]).astype(int) - b.frame(qpos[0]).astype(int)).sum() > 0


def test_camera_stays_inside_walls(scene):
    model, qpos = scene
    cam = FollowCamera(distance=20.0)  # would be far outside the 6 x 5 m room
    with TrajectoryRenderer(model, 64, 48, camera=cam, track_body=HUMANOID_PREFIX + "pelvis") as r:
        r.frame(qpos[0], snap=True)
        assert r.camera.distance < 5.0


def test_png_and_mp4_written(tmp_path, scene):
    import imageio.v3 as iio

    model, qpos = scene
    with TrajectoryRenderer(model, 160, 120) as r:
        png = write_png(r.frame(qpos[0]), tmp_path / "f.png")
        mp4, n = write_mp4(r.frames(qpos), tmp_path / "v.mp4", fps=30)
    assert iio.imread(png).shape == (120, 160, 3)
    video = iio.imread(mp4)
    assert n == 12 and video.shape[0] == 12 and video.shape[1:3] == (120, 160)
    assert not list(tmp_path.glob(".*partial*")), "temporary files are renamed away"


def test_interrupted_video_keeps_frames(tmp_path, scene):
    model, qpos = scene

    def frames():
        with TrajectoryRenderer(model, 64, 48) as r:
            for i, f in enumerate(r.frames(qpos)):
                if i == 5:
                    raise KeyboardInterrupt
                yield f

    with pytest.raises(KeyboardInterrupt):
        write_mp4(frames(), tmp_path / "cut.mp4")
    import imageio.v3 as iio
    assert iio.imread(tmp_path / "cut.mp4").shape[0] == 5


def test_renders_after_vtk_terminated_the_egl_display():
    """pyvista's off-screen EGL window (hsi-sim inspect) terminates the process's EGL display when
    it closes; MuJoCo renderers made after it still work and draw the same picture."""
    import mujoco
    import pyvista as pv

    import hsi_sim.render.inspect  # noqa: F401  (VTK's window class from MUJOCO_GL, as hsi-sim inspect sets it)
    from hsi_sim.render.video import open_renderer

    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><light pos="0 0 3"/>'
                                       '<geom type="box" size=".4 .3 .2" rgba="1 0 0 1"/></worldbody></mujoco>')
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)

    def picture():
        r = open_renderer(m, 64, 64)
        cam = mujoco.MjvCamera()
        cam.lookat[:], cam.distance, cam.elevation = (0, 0, 0), 2.0, -30
        r.update_scene(d, cam)
        img = r.render().copy()
        r.close()
        return img

    before = picture()
    plotter = pv.Plotter(off_screen=True, window_size=(64, 64))
    plotter.add_mesh(pv.Sphere())
    plotter.screenshot()
    plotter.close()
    after = picture()
    assert before.std() > 0 and np.array_equal(before, after)
