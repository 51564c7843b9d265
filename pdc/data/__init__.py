"""Data: AMASS and GRAB readers, rotations, the motion library, the mini data set
(docs/data.md)."""
