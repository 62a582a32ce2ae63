"""Datasets: the P3HAOI-style synthetic benchmark, its on-disk format and
readers for BEHAVE/CHORE-style captures and keypoint files.

:func:`load` opens a dataset folder lazily: indexing a split gives a
:class:`Sample` (image, masks, keypoints, camera and, for a benchmark, the
ground truth).

Examples
--------
>>> from sqfit.datasets.sample import sample_path
>>> test = load(sample_path(), "test")
>>> len(test), test.ids[0]
(36, 'door_0001')
>>> s = test[0]
>>> s.image.shape, s.masks["human"].dtype, s.keypoints.shape
((128, 128, 3), dtype('bool'), (17, 3))
"""

from .behave import find_behave_frames, load_behave_frame
from .format import Dataset, DatasetError, Sample, load, read_sample

__all__ = ["Dataset", "DatasetError", "Sample", "load", "read_sample", "load_behave_frame",
           "find_behave_frames"]
