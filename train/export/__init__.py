"""``lenscope export``: a scene folder or a shard as other tools' datasets.

Three formats, each read back by its own tool's code in the tests (docs/exports.md):
``wai`` (MapAnything's WAI scene folders), ``nerfstudio`` (``transforms.json``, one per camera kind)
and ``colmap`` (a text model: ``cameras.txt``, ``images.txt``, ``points3D.txt``). The frames are the
scene's direct views (generation 1), its panoramas (nerfstudio) and N seeded manifold views resampled
from the panoramas by the tuple engine's draws (:mod:`lenscope.train.export.source`).
"""
