import numpy as np

from skillweave.data.video import read_video
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.interventions import Strategy
from skillweave.interact.lfii import run_lfii
from skillweave.tasks.navigation2d import MAPS, lfii_config
from skillweave.tasks.navigation2d.evaluation import demonstration_record, make_demonstrator
from skillweave.tasks.navigation2d.figures import demonstration_frames, demonstration_videos
from skillweave.tasks.navigation2d.render import PUSH


def test_demonstration_video_highlights_the_robots_pushes(tmp_path):
    from dataclasses import replace

    task = NavigationTask()
    cfg = replace(lfii_config(n_demos=3), strategy=Strategy.CONDITIONAL_LFII)
    res = run_lfii(Navigation2DEnv(task), make_demonstrator("keyboard", task), MAPS, cfg, np.random.default_rng(0))
    rec = demonstration_record(res.demos[2])
    pushed = np.asarray(rec["intervened"])
    assert pushed.any() and not pushed.all()
    frames = demonstration_frames(rec, task, width=192)
    assert frames.shape[0] == len(pushed) + 1 and frames.dtype == np.uint8
    orange = (np.abs(frames.astype(int) - np.array(PUSH)).sum(-1) < 30).sum((1, 2))
    assert np.all(orange[:-1][pushed] > 0) and np.all(orange[:-1][~pushed] == 0)  # the push is drawn, only then
    names = demonstration_videos({"kb": rec}, tmp_path, "demo", strip_of=["kb"])
    assert names == ["demo_kb.mp4", "demo_kb.png"]
    video = read_video(tmp_path / "demo_kb.mp4")
    assert video.shape[0] == len(pushed) + 1 and video.shape[2] == 2 * 384  # captions drawn at 2x
