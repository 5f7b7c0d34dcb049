"""Videos: offscreen replay of a run, decoded back with mediapy."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.outputs.video import (
    END_HOLD_S,
    RenderSettings,
    Replay,
    auto_speed,
    configure_mediapy,
    frame_times,
    overlay_info,
    render_frames,
    render_video,
)
from pe_mujoco.spec.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
NO_TRAILS = RenderSettings(trails=False, overlay=False, floor_grid=False)


@pytest.fixture(scope="module")
def run():
    """pursuit-case1 cut to 2 s on the MuJoCo robots."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco

    scenario = get_scenario("pursuit-case1", {"t_final": 2.0})
    return scenario, simulate_mujoco(scenario)


def _blue(img: np.ndarray) -> np.ndarray:
    """Mask of the pursuer's paint (0, 0.32, 0.7) as lit in the scene."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (b > 120) & (r < 90) & (b - g > 50)


def _red(img: np.ndarray) -> np.ndarray:
    """Mask of the evader's paint (0.7, 0.1, 0.16)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 120) & (g < 90) & (r - b > 50)


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def test_frame_times():
    tr = simulate(get_scenario("pursuit-case1", {"t_final": 1.0}))
    t = frame_times(tr, 30)
    assert len(t) == 31 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    assert len(frame_times(tr, 7)) == 8  # 0, 1/7, ..., 1
    with pytest.raises(ValueError, match="fps"):
        frame_times(tr, 0)


def test_speed_and_default_playback():
    tr = simulate(get_scenario("pursuit-case1", {"t_final": 3.0}))
    t = frame_times(tr, 10, speed=5.0)
    np.testing.assert_allclose(t, np.arange(7) * 0.5)
    t = frame_times(tr, 7, speed=2.0)  # 0, 2/7, ..., 20/7, then the end itself
    assert t[-1] == pytest.approx(3.0) and np.diff(t)[:-1] == pytest.approx(2.0 / 7.0)
    with pytest.raises(ValueError, match="speed"):
        frame_times(tr, 10, speed=0)
    assert auto_speed(17.7) == 1.0 and auto_speed(29.5) == 2.0 and auto_speed(150.0) == 10.0
    assert 150.0 / auto_speed(150.0) <= 20.0


def test_overlay_fonts_and_nice_lengths():
    from pe_mujoco.outputs import overlay as ov

    assert [ov.nice_length(x) for x in (0.7, 1.0, 3.0, 7.0, 160 / 3.0)] == [0.5, 1, 2, 5, 50]
    assert [ov.nice_at_least(x) for x in (0.7, 1.0, 3.0, 7.0, 13.0)] == [1, 1, 5, 10, 20]
    font = ov.font_for_height(480)
    a, b = font.render("t = 1.00 s"), font.render("\u03c1 = 9.99 m")
    assert a.shape == b.shape and a.max() > 0.9 and not np.array_equal(a, b)


def _bright(img: np.ndarray) -> np.ndarray:
    return img.min(axis=2) >= 235


@pytest.mark.rendering
def test_frame_has_overlay_scale_bar_and_grid(run):
    """Read the pixels where the overlay must be: the dark text box top left with white text,
    its status line changing at capture, the white scale bar bottom left, grid lines."""
    from pe_mujoco.outputs import overlay as ov

    scenario, tr = run
    tr.status, tr.captured, tr.capture_time = "captured", True, float(tr.t[-1])  # for the test
    info = overlay_info(scenario, tr, "MuJoCo", 1.0)
    times = np.array([0.0, tr.t[-1]])
    plain, end = (f.copy() for f in render_frames(scenario, tr, times, 640, 480, "top", info=info))
    bare = next(render_frames(scenario, tr, times[:1], 640, 480, "top",
                              RenderSettings(overlay=False), info)).copy()  # fmt: skip
    font = ov.font_for_height(480)
    box = plain[6 : 6 + 6 * font.height + 8, 6:200]
    assert box.mean() < 0.6 * bare[6 : 6 + 6 * font.height + 8, 6:200].mean()  # darkened
    rows = [box[4 + k * font.height : 4 + (k + 1) * font.height] for k in range(6)]
    assert all(_bright(r).sum() > 20 or k >= 4 for k, r in enumerate(rows))  # white text
    status_end = end[6 + 4 + 3 * font.height : 6 + 4 + 4 * font.height, 6:200]
    assert not np.array_equal(_bright(rows[3]), _bright(status_end))  # running -> captured

    def lightblue(img):
        return (img[..., 2].astype(int) > 180) & (img[..., 0].astype(int) < 160)

    label_end = end[6 + 4 + 4 * font.height : 6 + 4 + 5 * font.height, 6:200]
    assert lightblue(rows[4]).sum() > 10  # "pursuer (blue)" in the pursuer's colour
    same = (lightblue(rows[4]) & lightblue(label_end)).sum()
    assert same >= 0.9 * lightblue(rows[4]).sum()  # the same label throughout
    # scale bar: a white run of a nice length in pixels near the bottom left
    bar_rows = [np.flatnonzero(plain[r, :200].min(axis=1) >= 235) for r in range(440, 474)]
    longest = max(len(c) for c in bar_rows)
    assert longest >= 40
    # floor grid: light lines, not the checker texture; none over the text box
    grid = np.all(np.abs(plain.astype(int) - ov.GRID_RGB) < 12, axis=2)
    assert 0.002 < grid.mean() < 0.1


def test_replay_interpolates_poses_and_integrates_wheels(run):
    _, tr = run
    rp = Replay(tr)
    mid = 0.5 * (tr.t[10] + tr.t[11])
    st = rp.at(np.array([tr.t[10], mid]))
    np.testing.assert_allclose(st["pursuer"]["pose"][0], tr.pursuer_pose[10])
    np.testing.assert_allclose(
        st["pursuer"]["pose"][1], 0.5 * (tr.pursuer_pose[10] + tr.pursuer_pose[11])
    )
    q = st["evader"]["quat"]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    # wheel angle = integral of the wheel speed: mean speed over the run times the duration
    ws = tr.extra["pursuer_wheel_speed_rad_s"]
    end = rp.at(np.array([tr.t[-1]]))["pursuer"]["wheels"][0]
    np.testing.assert_allclose(end, np.trapezoid(ws, tr.t, axis=0), rtol=1e-9)


def test_bad_size_is_rejected(run, tmp_path):
    scenario, tr = run
    with pytest.raises(ValueError, match="even"):
        render_video(scenario, tr, tmp_path / "v.mp4", width=321)


@pytest.mark.rendering
def test_video_decodes_with_expected_frames_and_moving_robots(run, tmp_path):
    import mediapy
    from PIL import Image

    from pe_mujoco.outputs.video import poster_path

    scenario, tr = run
    path = render_video(scenario, tr, tmp_path / "v.mp4", fps=10, width=320, height=240,
                        poster=True)  # fmt: skip
    configure_mediapy()
    video = mediapy.read_video(path)
    n = len(frame_times(tr, 10)) + round(END_HOLD_S * 10)  # the end state is held 1 s
    assert video.shape == (n, 240, 320, 3)
    assert video.metadata.fps == pytest.approx(10.0)
    diff = np.abs(video[-1].astype(int) - video[0].astype(int)).mean()
    assert diff > 0.5  # the scene changes between the first and the last frame
    # +faststart: the index (moov) precedes the frames (mdat), so a page shows it at once
    data = path.read_bytes()
    assert 0 <= data.find(b"moov") < data.find(b"mdat")
    # the poster is the end state: the last frame, up to JPEG and H.264 losses
    poster = np.asarray(Image.open(poster_path(path)).convert("RGB")).astype(int)
    assert poster_path(path) == tmp_path / "v.jpg" and poster.shape == (240, 320, 3)
    err = np.abs(poster - video[-1].astype(int)).mean()
    assert err < 4.0 and err < np.abs(poster - video[0].astype(int)).mean()


@pytest.mark.rendering
@pytest.mark.parametrize("camera", ["top", "chase"])
def test_both_robots_stay_in_view_and_move(run, camera):
    scenario, tr = run
    times = np.linspace(0.0, tr.t[-1], 5)
    frames = [f.copy() for f in render_frames(scenario, tr, times, 320, 240, camera, NO_TRAILS)]
    for f in frames:
        assert _blue(f).sum() >= 4 and _red(f).sum() >= 4
    # the pursuer moves in the image (the camera follows the midpoint, not the pursuer)
    assert np.hypot(*(_centroid(_blue(frames[-1])) - _centroid(_blue(frames[0])))) > 3.0


@pytest.mark.rendering
def test_top_view_projection_matches_the_rendered_robot(run):
    from pe_mujoco.outputs.video import OffscreenRenderer, _scene_physics
    from pe_mujoco.spec import constants as C

    scenario, tr = run
    _, sp = _scene_physics(scenario)
    sp.set_planar_state(C.PURSUER, (2.0, 1.0, 0.0))
    sp.set_planar_state(C.EVADER, (6.0, -1.0, 1.0))
    sp.forward()
    with OffscreenRenderer(sp.model, sp.data, 320, 240, NO_TRAILS, "top") as r:
        r.set_free_camera((4.0, 0.0, 0.0), 10.0, 90.0, -90.0)
        img = r.render().copy()
        uv = r.project(np.array([[2.0, 1.0, 0.1], [6.0, -1.0, 0.1]]))
    np.testing.assert_allclose(_centroid(_blue(img)), uv[0], atol=3.0)
    np.testing.assert_allclose(_centroid(_red(img)), uv[1], atol=3.0)
    # top view: x to the right, y up
    assert uv[1, 0] > uv[0, 0] and uv[1, 1] > uv[0, 1]


@pytest.mark.rendering
def test_kinematic_trajectory_replays_too(tmp_path):
    import mediapy

    scenario = get_scenario("evasion-case1", {"t_final": 0.5})
    tr = simulate(scenario)
    path = render_video(scenario, tr, tmp_path / "k.mp4", fps=10, width=160, height=120)
    configure_mediapy()
    assert mediapy.read_video(path).shape == (6 + 10, 120, 160, 3)


@pytest.mark.rendering
def test_overhead_experiment_smoke(capsys):
    spec = importlib.util.spec_from_file_location(
        "pe_overhead", ROOT / "experiments" / "overhead.py"
    )
    overhead = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(overhead)
    out = overhead.run(["--smoke"])
    assert out["video_render_fps"] > 0 and out["video_end_to_end_fps"] > 0
    assert out["rerun_overhead_ratio"] > 0
    assert "frames/s" in capsys.readouterr().out


@pytest.mark.rendering
def test_unknown_camera_is_rejected_and_leaves_no_file(tmp_path):
    scenario = get_scenario("pursuit-case1", {"t_final": 0.2})
    path = tmp_path / "v.mp4"
    with pytest.raises(ValueError, match="overview"):
        render_video(scenario, simulate(scenario), path, camera="nope")
    assert not path.exists()
