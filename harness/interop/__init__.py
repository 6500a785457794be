"""Other people's formats: export sequences and runs, read estimates and truth back.

Every format here maps to proxbench's one convention, ``T_cam_target`` in the left camera's OpenCV
frame (x right, y down, z forward), metres:

- TUM (evo, TUM RGB-D): ``timestamp tx ty tz qx qy qz qw``; pose = T_cam_target (the camera is
  the trajectory's world, the target its body). ``tum.py``.
- BOP (bop_toolkit): ``cam_R_m2c`` row-major, ``cam_t_m2c`` in mm; model = the target, camera =
  each eye; models in mm. Results as BOP19 CSV. ``bop.py``.
- SPEED+ / Kelvins: ``q_vbs2tango`` (scalar first) is the quaternion of R_cam_target and
  ``r_Vo2To_vbs`` is t_cam_target in metres, the VBS frame being the OpenCV camera frame.
  ``speedplus.py``.
- proxbench CSV: ``frame, qw, qx, qy, qz, tx_m, ty_m, tz_m`` and optionally ``status, reason,
  confidence, latency_ms, mode, stage_ms`` (JSON ``{stage: ms}``). ``estimates_io.py``.
- rosbag2 (``rosbags``): images, camera infos, truth poses and tf. ``rosbag.py``.
- The external-estimator protocol (JSON lines over pipes): ``protocol.py``.
"""
