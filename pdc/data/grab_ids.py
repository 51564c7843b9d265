"""GRAB's contact part ids (GRAB's ``tools/utils.py``: ``contact_ids``).

``contact['object'][t, v]`` and ``contact['body'][t, v]`` of a GRAB sequence hold the id of the
SMPL-X body part touching vertex ``v`` in frame ``t``; 0 means no contact. The hand parts are
``L_Hand`` / ``R_Hand`` (the palms; our ``L_Wrist`` / ``R_Wrist``) and the finger segments, whose
names are our finger body names.
"""

from __future__ import annotations

GRAB_CONTACT_IDS: dict[str, int] = {name: i + 1 for i, name in enumerate((
    "Body", "L_Thigh", "R_Thigh", "Spine", "L_Calf", "R_Calf", "Spine1", "L_Foot", "R_Foot",
    "Spine2", "L_Toes", "R_Toes", "Neck", "L_Shoulder", "R_Shoulder", "Head", "L_UpperArm",
    "R_UpperArm", "L_ForeArm", "R_ForeArm", "L_Hand", "R_Hand", "Jaw", "L_Eye", "R_Eye",
    "L_Index1", "L_Index2", "L_Index3", "L_Middle1", "L_Middle2", "L_Middle3",
    "L_Pinky1", "L_Pinky2", "L_Pinky3", "L_Ring1", "L_Ring2", "L_Ring3",
    "L_Thumb1", "L_Thumb2", "L_Thumb3", "R_Index1", "R_Index2", "R_Index3",
    "R_Middle1", "R_Middle2", "R_Middle3", "R_Pinky1", "R_Pinky2", "R_Pinky3",
    "R_Ring1", "R_Ring2", "R_Ring3", "R_Thumb1", "R_Thumb2", "R_Thumb3"))}
LEFT_HAND_IDS = tuple(range(GRAB_CONTACT_IDS["L_Index1"], GRAB_CONTACT_IDS["L_Thumb3"] + 1)
                      ) + (GRAB_CONTACT_IDS["L_Hand"],)  # 26-40 fingers, 21 palm
RIGHT_HAND_IDS = tuple(range(GRAB_CONTACT_IDS["R_Index1"], GRAB_CONTACT_IDS["R_Thumb3"] + 1)
                       ) + (GRAB_CONTACT_IDS["R_Hand"],)  # 41-55 fingers, 22 palm
HAND_IDS = {"L": LEFT_HAND_IDS, "R": RIGHT_HAND_IDS}
