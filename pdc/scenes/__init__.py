"""Scenes: procedural kitchens (scene_synthesizer -> URDF -> repaired MuJoCo), the tabletop scene,
spawn and placement sampling, USD export. See docs/kitchens.md."""
