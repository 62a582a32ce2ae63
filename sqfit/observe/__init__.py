"""What an image gives: readers of images, masks and keypoint files
(:mod:`~sqfit.observe.readers`) and the image evidence the fit looks up
(:mod:`~sqfit.observe.maps`)."""
