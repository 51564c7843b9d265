"""The humanoid: the SMPL-X skeleton, the MJCF builder, cameras and PD gains
(docs/humanoid.md)."""
