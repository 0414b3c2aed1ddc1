"""The lab's screens (Lab, Skills, Runs, Settings) and its modal dialogs; thin: widgets plus bindings."""
