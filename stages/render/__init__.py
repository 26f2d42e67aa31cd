"""``fgs render``: PNG pictures of realized grasps (headless pybullet TinyRenderer)."""
