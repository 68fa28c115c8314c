"""The online tuple engine (docs/tuples.md): plans, the camera manifold's use, resampling, online
covisibility and repair, optics, buckets, the stream and its sampling log.

Importable without torch: only the stream's batches (``lenscope.train.batch``) and the torch
resampler (``resample.gpu``) need it, and they import it when they run.
"""
