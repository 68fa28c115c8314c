"""Lenscope generator: seeded indoor scenes (spec, layout, furniture, meshes), poses, ground truth, rendering.

Deliberately imports nothing, so ``import lenscope.generator`` stays cheap. The public entry points:

- ``lenscope.generator.config.SceneConfig``  (dataclass, ``SceneConfig.from_file("scene.toml")``)
- ``lenscope.generator.spec.generate_spec(seed, config) -> SceneSpec``  (canonical JSON per seed)
- ``lenscope.generator.meshes.build_meshes(spec) -> SceneMesh``  (``SceneMesh.save/load`` mesh.npz)
- ``lenscope.generator.plan_picture.draw_plan(spec, ax=None, poses=None)`` / ``save_plan(spec, path)``
- ``lenscope.generator.seeding.stage_rng(seed, stage)``

See docs/generator.md.
"""
