"""Live and recorded Rerun dashboard of a rollerwalk run.

* :mod:`.core` — pure: decoded messages -> batched Rerun columns, by source:
  :mod:`.truth`, :mod:`.locomotion`, :mod:`.plan`, :mod:`.actuation`, :mod:`.health`
  (helpers in :mod:`.columns`, entity paths and colours in :mod:`.paths`, the mission
  panel's text in :mod:`.mission_text`).
* :mod:`.robot_meshes` — the robot's visual meshes (loaded once) and their FK poses.
* :mod:`.terrain` — the mission's terrain as static Rerun shapes.
* :mod:`.blueprint` — the layout sent with every recording.
* :mod:`.recording` — the recording stream (``.rrd`` file, optional live viewer).
* :mod:`.node` — the process shell ``run(ctx)`` (operator host).
* :mod:`.screenshot` — PNGs of the dashboard without a display: the recording served
  (:mod:`.serve`) to Rerun's web viewer in headless Chromium; :mod:`.panels` — where each
  view lands in a screenshot and whether it shows data.
"""
