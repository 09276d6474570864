"""Dataset I/O: crash-safe episode recording and validated loading (safetensors + JSON, no pickles)."""

from skillweave.data.recorder import DatasetReport, EpisodeRecorder, load_episodes, save_episodes

__all__ = ["DatasetReport", "EpisodeRecorder", "load_episodes", "save_episodes"]
