"""The lab: the Textual app that `rvlab` opens with no subcommand (the only package importing textual/rich).

`app.py` (LabApp, cmd_lab) wires the loop to the screens; `bridge.py` is the person as approval policy and
the event pump; `render.py` draws camera frames with half blocks; `screens/` and `widgets/` are small views.
"""
