"""Datasets: the P3HAOI-style synthetic benchmark, its on-disk format and
readers for BEHAVE/CHORE-style captures and keypoint files."""

from .behave import find_behave_frames, load_behave_frame
from .format import Dataset, DatasetError, Sample, load, read_sample

__all__ = ["Dataset", "DatasetError", "Sample", "load", "read_sample", "load_behave_frame",
           "find_behave_frames"]
