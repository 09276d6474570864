"""Dataset I/O: crash-safe episode recording and validated loading (safetensors + JSON, no pickles),
LeRobotDataset v3.0 and robomimic HDF5 import/export, and MP4 videos of runs.

The format modules import their optional packages (``pip install 'skillweave[data]'``) only when called.
"""

from skillweave.data.convert import export_dataset, import_dataset, inspect_dataset, load_dataset
from skillweave.data.lerobot import read_lerobot, write_lerobot
from skillweave.data.recorder import DatasetReport, EpisodeRecorder, load_episodes, save_episodes
from skillweave.data.robomimic import read_robomimic, write_robomimic
from skillweave.data.video import caption_frames, frame_strip, read_video, write_video

__all__ = [
    "DatasetReport",
    "EpisodeRecorder",
    "caption_frames",
    "export_dataset",
    "frame_strip",
    "import_dataset",
    "inspect_dataset",
    "load_dataset",
    "load_episodes",
    "read_lerobot",
    "read_robomimic",
    "read_video",
    "save_episodes",
    "write_lerobot",
    "write_robomimic",
    "write_video",
]
