"""``fgs export``: realized grasps as robot-usable poses, joints and contacts (JSON / npz)."""
